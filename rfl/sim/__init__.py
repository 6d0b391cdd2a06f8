"""The simulated world: composer entities, the peg-in-hole task, and :func:`build_env`."""

from __future__ import annotations

from dm_control import composer
from omegaconf import DictConfig

from rfl.config import validate
from rfl.sim.task import PegInHoleTask


def build_env(
    cfg: DictConfig,
    pos_std_m: float | None = None,
    ori_std_rad: float | None = None,
) -> composer.Environment:
    """Build the peg-in-hole ``composer.Environment`` from a config composed from ``conf/``.

    Args:
        cfg: the root config (see :func:`rfl.config.compose_config`); ``cfg.seed`` seeds the
            environment's ``random_state``.
        pos_std_m, ori_std_rad: hole-pose stds; default: the uncertainty group's ``eval``.

    Raises:
        rfl.errors.ConfigError: a bad value, naming its key, before anything is built.
    """
    validate(cfg)
    unc = cfg.uncertainty.eval
    task = PegInHoleTask(
        cfg.world,
        pos_std_m=unc.pos if pos_std_m is None else pos_std_m,
        ori_std_rad=unc.ori if ori_std_rad is None else ori_std_rad,
    )
    return composer.Environment(
        task,
        time_limit=cfg.world.time_limit_s,
        random_state=int(cfg.seed),
        strip_singleton_obs_buffer_dim=True,
        raise_exception_on_physics_error=False,
    )


__all__ = ["PegInHoleTask", "build_env"]
