"""Fixed policies for evaluating and tracing a residual mode without training.

``policy=zero`` (always 0: the plain controller), ``policy=random`` (uniform in [-1, 1]^d,
seeded from the run's seed), ``policy=constant`` (``policy.value``: a scalar for every
dimension or a list of d values) and ``policy=checkpoint`` (``policy.path``: a run directory
of ``rfl.run``; its mean action). Each is a callable ``timestep -> action (d,)``.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig, ListConfig

from rfl.errors import ConfigError
from rfl.learn.agent import ModelPolicy
from rfl.sim.episode import Policy


def make_policy(cfg: DictConfig, env) -> Policy:
    """``cfg.policy`` for ``env``: a fixed policy, or a trained one (``policy=checkpoint``)."""
    if cfg.policy.name == "checkpoint":
        if not cfg.policy.path:
            raise ConfigError("policy.path", "policy=checkpoint needs policy.path=RUN_DIR")
        return CheckpointPolicy(cfg, cfg.policy.path, env)
    return make_fixed_policy(cfg.policy, int(env.action_spec().shape[0]), int(cfg.seed))


def make_fixed_policy(policy_cfg: DictConfig, action_dim: int, seed: int) -> Policy:
    """The policy of ``policy_cfg`` for actions of size ``action_dim``.

    Raises:
        ConfigError: an unknown policy, or a ``policy.value`` of the wrong size or range.
    """
    name = policy_cfg.name
    if name == "zero":
        zero = np.zeros(action_dim)
        return lambda timestep: zero
    if name == "random":
        rng = np.random.default_rng(seed)
        return lambda timestep: rng.uniform(-1.0, 1.0, size=action_dim)
    if name == "constant":
        raw = policy_cfg.value
        values = list(raw) if isinstance(raw, ListConfig | list | tuple) else [raw]
        try:
            value = np.asarray(values, float)
        except (TypeError, ValueError):
            raise ConfigError("policy.value", f"must be numbers, got {raw!r}") from None
        if value.size == 1:
            value = np.full(action_dim, float(value[0]))
        if value.shape != (action_dim,):
            raise ConfigError(
                "policy.value",
                f"needs 1 or {action_dim} values for this residual, got {value.size}",
            )
        if not np.all(np.isfinite(value)) or np.any(np.abs(value) > 1.0):
            raise ConfigError("policy.value", f"actions are in [-1, 1], got {value.tolist()}")
        return lambda timestep: value
    if name == "checkpoint":
        raise ConfigError("policy.name", "policy=checkpoint is built by make_policy(cfg, env)")
    raise ConfigError("policy.name", f"unknown policy '{name}'; use zero, random or constant")


def _load_weights(model, weights: dict, path) -> None:
    """Load ``weights`` into ``model``; a file of another model is a ConfigError.

    Runs made before observation normalisation existed have no ``obs_norm.*`` statistics:
    their model is built without normalisation (their config lacks the key), so the missing
    statistics are the identity's and may stay at their initial values.
    """
    try:
        missing, unexpected = model.load_state_dict(weights, strict=False)
    except RuntimeError as error:  # a size mismatch: another residual mode or observation
        first = str(error).strip().splitlines()
        detail = first[1].strip() if len(first) > 1 else first[0]
        raise ConfigError(
            "policy.path",
            f"{path} holds another model than this config builds ({detail}); evaluate it with "
            "the residual, observation and model settings it was trained with",
        ) from None
    stats_only = all(k.startswith("obs_norm.") for k in missing)
    if unexpected or not stats_only or (missing and model.obs_norm.enabled):
        raise ConfigError(
            "policy.path",
            f"{path} does not match this model (missing {sorted(missing)[:3]}, unexpected "
            f"{sorted(unexpected)[:3]})",
        )


class CheckpointPolicy(ModelPolicy):
    """The mean action of a policy trained by ``rfl.run`` (``policy=checkpoint policy.path=``),
    asked by the episode loop as training's own policy is (:class:`rfl.learn.agent.ModelPolicy`).

    Args:
        cfg: the evaluation's config (observation kind, world).
        path: a run directory (its final ``policy.pt``, else its ``checkpoint.pt``) or one
            of those files. Both are read with ``weights_only=True``: no pickled code runs.
        env: the environment it acts in (the observations are built from it).
    """

    def __init__(self, cfg: DictConfig, path: str, env) -> None:
        from pathlib import Path

        from omegaconf import OmegaConf

        from rfl.learn.checkpoint import CheckpointError, load_checkpoint
        from rfl.learn.models import make_model
        from rfl.learn.observations import ObservationBuilder, position_scale_m, privileged_dim

        checkpoint = Path(path)
        if checkpoint.is_dir():
            final = checkpoint / "policy.pt"
            checkpoint = final if final.exists() else checkpoint / "checkpoint.pt"
        if not checkpoint.exists():
            raise ConfigError("policy.path", f"no policy.pt or checkpoint.pt at {checkpoint}")
        run_cfg_path = checkpoint.parent / "config.yaml"
        run_cfg = OmegaConf.load(run_cfg_path) if run_cfg_path.exists() else cfg
        if run_cfg.residual.name != cfg.residual.name:
            raise ConfigError(
                "residual.name",
                f"the checkpoint was trained with residual={run_cfg.residual.name}; "
                f"evaluate it with the same residual",
            )
        trained_scale = [float(v) for v in run_cfg.residual.scale]
        if trained_scale != [float(v) for v in cfg.residual.scale]:
            # An action of 1 would mean another joint offset, torque or wrench than in training.
            raise ConfigError(
                "residual.scale",
                f"the checkpoint was trained with residual.scale={trained_scale}; "
                f"evaluate it with the same scale, got {list(cfg.residual.scale)}",
            )
        try:
            state = load_checkpoint(checkpoint, required=("model",))
        except CheckpointError as error:
            raise ConfigError("policy.path", str(error)) from None
        assert state is not None  # the file exists
        model = make_model(run_cfg, int(env.action_spec().shape[0]))
        _load_weights(model, state["model"], checkpoint)
        model.eval()
        # The run's own observation: its scaling (1.0 for runs made before
        # observation.pos_scale_m existed) and, for a privileged critic, the critic-only
        # entries, which the actor does not read but the model's input width includes.
        builder = ObservationBuilder(
            cfg,
            run_cfg.observation.name,
            position_scale_m(run_cfg),
            privileged=bool(privileged_dim(run_cfg)),
        )
        super().__init__(model, builder, env)
