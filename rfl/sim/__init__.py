"""The simulated world: composer entities, the peg-in-hole task, and :func:`build_env`."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dm_control import composer
    from omegaconf import DictConfig


def build_env(
    cfg: DictConfig,
    pos_std_m: float | None = None,
    ori_std_rad: float | None = None,
    raw_torque: bool = False,
) -> composer.Environment:
    """Build the peg-in-hole ``composer.Environment`` from a config composed from ``conf/``.

    Args:
        cfg: the root config (see :func:`rfl.config.compose_config`); ``cfg.seed`` seeds the
            environment's ``random_state``.
        pos_std_m, ori_std_rad: hole-pose stds; default: the uncertainty group's ``eval``.
        raw_torque: the bare world, whose actions are joint torques (Nm, shape (7,)) held
            for a control step, with no controller. Otherwise (default) the controlled
            insertion: the impedance controller and the state machine of the config run the
            1 kHz loop, and actions are the residual policy's.

    Raises:
        rfl.errors.ConfigError: a bad value, naming its key, before anything is built.
    """
    from dm_control import composer

    from rfl.config import validate
    from rfl.sim.task import PegInHoleTask

    validate(cfg)
    unc = cfg.uncertainty.eval
    pos_std = unc.pos if pos_std_m is None else pos_std_m
    ori_std = unc.ori if ori_std_rad is None else ori_std_rad
    if raw_torque:
        task = PegInHoleTask(cfg.world, pos_std_m=pos_std, ori_std_rad=ori_std)
        env_class = composer.Environment
    else:
        from rfl.sim.insertion import InsertionEnvironment, InsertionTask

        task = InsertionTask(cfg, pos_std_m=pos_std, ori_std_rad=ori_std)
        env_class = InsertionEnvironment
    return env_class(
        task,
        time_limit=cfg.world.time_limit_s,
        random_state=int(cfg.seed),
        strip_singleton_obs_buffer_dim=True,
        raise_exception_on_physics_error=False,
        # Nothing per-episode lives in the MJCF (the hole pose goes through physics.bind):
        # rebuilding the physics at every reset cost 23 ms and, for vision, a GL context.
        recompile_mjcf_every_episode=False,
    )


__all__ = ["build_env"]
