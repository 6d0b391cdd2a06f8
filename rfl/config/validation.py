"""Validation of a composed config: :func:`validate` checks ranges and geometry and raises
:class:`rfl.errors.ConfigError` naming the first bad key, before any simulation.

Each range is checked once. The schemas that are also runtime parameter objects check their
own fields when they are built (``__post_init__``): the controller's
(:class:`rfl.control.impedance.ControllerConfig` with ``controller.adaptation``), the state
machine's (:class:`rfl.control.fsm.FsmConfig`) and PPO's
(:class:`rfl.config.schemas.PPOConfig`); :func:`validate` builds them from the config
(:func:`rfl.config.schemas.to_schema`) and checks the other groups and what spans groups
here, with the helpers of :mod:`rfl.checks`.
"""

from __future__ import annotations

import math

from omegaconf import DictConfig, OmegaConf

from rfl.checks import check_positive, check_vector
from rfl.config.schemas import ControllerConfig, FsmConfig, PPOConfig, to_schema
from rfl.errors import ConfigError

MAX_SEED = 2**32 - 1
"""numpy's ``RandomState`` (the environment's) takes seeds in [0, 2**32)."""
MAX_TILT_STD_RAD = 0.25
"""Largest hole tilt std: 3 std = 0.75 rad (43 deg); a steeper hole meets the peg side-on
(Table I's largest is 0.15 rad)."""
UNCERTAINTY_BOUND = {
    "pos": "m (world.fixture_half_width_m / 3: 3 std of the offset keep the hole within the "
    "plate's half width of the nominal position, where the peg comes down)",
    "ori": "rad (3 std = 0.75 rad; Table I's largest std is 0.15 rad)",
}
MAX_RESIDUAL_FORCE_N = 150.0
"""Largest residual force scale: what the 87 Nm shoulder joints give at the tcp (~0.6 m)."""
MAX_RESIDUAL_ANGLE_RAD = 0.5
"""Largest residual angle scale (joint offset or tcp rotation): 0.5 rad of a shoulder joint
moves the tcp ~0.3 m, off the 0.2 m plate."""


def reject_added_keys(cfg: DictConfig, prefix: str = "") -> None:
    """Raise :class:`ConfigError` for a key the schemas do not define.

    A typo fails at composition (the schemas are structured), but Hydra's ``+key=value``
    adds a key to a structured config without a word; this finds such keys.
    """
    import dataclasses

    schema = OmegaConf.get_type(cfg)
    if schema is None or not dataclasses.is_dataclass(schema):
        return  # a plain dict node (e.g. fsm.timeouts_s): its keys are checked by validate
    known = {f.name for f in dataclasses.fields(schema)}
    for key in cfg:
        path = f"{prefix}{key}"
        if key not in known:
            raise ConfigError(
                path,
                f"is not a config key of {schema.__name__} (added with '+'?); "
                f"known keys: {sorted(known)}",
            )
        node = cfg._get_node(key)
        if isinstance(node, DictConfig) and not node._is_missing() and not node._is_none():
            reject_added_keys(node, prefix=f"{path}.")


def validate(cfg: DictConfig) -> None:
    """Check ranges and geometry; raise :class:`ConfigError` naming the first bad key."""
    reject_added_keys(cfg)
    if not 0 <= cfg.seed <= MAX_SEED:
        raise ConfigError("seed", f"must be in [0, {MAX_SEED}], got {cfg.seed}")
    plate_m = OmegaConf.select(cfg, "world.fixture_half_width_m")
    limits = {"pos": plate_m / 3 if plate_m else math.inf, "ori": MAX_TILT_STD_RAD}
    for group in ("initial", "eval", "increment"):
        for axis in ("pos", "ori"):
            key = f"uncertainty.{group}.{axis}"
            value = OmegaConf.select(cfg, key)
            if value is None or not math.isfinite(value) or value < 0:
                raise ConfigError(key, f"a standard deviation must be >= 0, got {value!r}")
            if value > limits[axis]:
                raise ConfigError(key, f"must be <= {limits[axis]:.4g} {UNCERTAINTY_BOUND[axis]}")
    for key in (
        "world.peg_diameter_m",
        "world.peg_length_m",
        "world.peg_mass_kg",
        "world.hole_diameter_m",
        "world.hole_depth_m",
        "world.fixture_half_width_m",
        "world.fixture_base_thickness_m",
        "world.physics_timestep_s",
        "world.control_timestep_s",
        "world.time_limit_s",
    ):
        check_positive(key, OmegaConf.select(cfg, key))
    w = cfg.world
    if w.hole_diameter_m <= w.peg_diameter_m:
        raise ConfigError(
            "world.hole_diameter_m",
            f"the hole ({w.hole_diameter_m} m) must be wider than the peg ({w.peg_diameter_m} m)",
        )
    if w.hole_depth_m >= w.peg_length_m:
        raise ConfigError(
            "world.hole_depth_m",
            f"the hole ({w.hole_depth_m} m) must be shallower than the peg is long "
            f"({w.peg_length_m} m), or the flange would hit the fixture",
        )
    if w.fixture_half_width_m <= w.hole_diameter_m:
        raise ConfigError("world.fixture_half_width_m", "the fixture must be wider than its hole")
    if w.bore_sectors < 8:
        raise ConfigError("world.bore_sectors", f"needs at least 8 sectors, got {w.bore_sectors}")
    if w.bore_sectors % 4:
        raise ConfigError("world.bore_sectors", f"must be a multiple of 4, got {w.bore_sectors}")
    if len(w.hole_nominal_pos_m) != 3:
        raise ConfigError("world.hole_nominal_pos_m", "must be [x, y, z] in m")
    from rfl.sim.contact import SOLREF

    if w.physics_timestep_s > SOLREF[0] / 2:
        raise ConfigError(
            "world.physics_timestep_s",
            f"must be <= {SOLREF[0] / 2} s: the contacts' {SOLREF[0]} s time constant "
            f"(rfl/sim/contact.py) needs 2 steps to be stable, got {w.physics_timestep_s}",
        )
    ratio = w.control_timestep_s / w.physics_timestep_s
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 2:
        raise ConfigError(
            "world.control_timestep_s",
            f"must be a whole multiple (2 or more) of world.physics_timestep_s "
            f"({w.physics_timestep_s} s), got ratio {ratio:.4g}",
        )
    to_schema(ControllerConfig, cfg.controller)  # with controller.adaptation
    to_schema(FsmConfig, cfg.fsm)
    _validate_residual(cfg)
    _validate_learning(cfg)
    if w.camera_size_px < 16:
        raise ConfigError("world.camera_size_px", f"must be >= 16, got {w.camera_size_px}")


def _validate_residual(cfg: DictConfig) -> None:
    from rfl.control.fsm import ACTIVE_STATES
    from rfl.residual import MODES

    r = cfg.residual
    if r.name not in MODES:
        raise ConfigError("residual.name", f"unknown mode '{r.name}'; modes: {sorted(MODES)}")
    dim = MODES[r.name].__new__(MODES[r.name]).dim
    check_vector("residual.scale", OmegaConf.select(cfg, "residual.scale"), dim)
    for i, (value, (bound, why)) in enumerate(
        zip(r.scale, residual_scale_bounds(r.name, cfg.world.fixture_half_width_m), strict=True)
    ):
        if value > bound:
            raise ConfigError("residual.scale", f"entry {i} is {value:g}: must be <= {why}")
    if r.name != "none" and len(r.states) == 0:
        raise ConfigError("residual.states", "the policy must act in at least one state")
    labels = {s.label for s in ACTIVE_STATES}
    for state in r.states:
        if state not in labels:
            raise ConfigError(
                "residual.states", f"unknown state '{state}'; states: {sorted(labels)}"
            )
    if r.buffer_steps < 0:
        raise ConfigError("residual.buffer_steps", f"must be >= 0, got {r.buffer_steps}")


def residual_scale_bounds(mode: str, plate_half_width_m: float) -> list[tuple[float, str]]:
    """The largest scale of each action dimension of residual ``mode``, and why.

    Joint torques: the Franka's limits (87 Nm joints 1-4, 12 Nm joints 5-7); forces:
    :data:`MAX_RESIDUAL_FORCE_N`; moments about the tcp: the wrist's 12 Nm; angles:
    :data:`MAX_RESIDUAL_ANGLE_RAD`; tcp offsets: the plate's half width (m).
    """
    from rfl.panda_spec import TORQUE_LIMITS_NM
    from rfl.residual import MODES

    units = MODES[mode].__new__(MODES[mode]).units
    torques = units[:7] == ["Nm"] * 7
    bounds = []
    for i, unit in enumerate(units):
        if torques and i < 7:
            limit = float(TORQUE_LIMITS_NM[i])
            bounds.append((limit, f"{limit:g} Nm, joint {i + 1}'s torque limit"))
        elif unit == "Nm":
            bounds.append((float(TORQUE_LIMITS_NM[-1]), "12 Nm, the wrist joints' limit"))
        elif unit == "N":
            bounds.append((MAX_RESIDUAL_FORCE_N, f"{MAX_RESIDUAL_FORCE_N:g} N at the tcp"))
        elif unit == "rad":
            bounds.append((MAX_RESIDUAL_ANGLE_RAD, f"{MAX_RESIDUAL_ANGLE_RAD:g} rad"))
        else:  # m
            bounds.append((plate_half_width_m, f"{plate_half_width_m:g} m, half the plate"))
    return bounds


def _validate_learning(cfg: DictConfig) -> None:
    if cfg.observation.name not in ("proprio", "vision"):
        raise ConfigError("observation.name", f"unknown observation '{cfg.observation.name}'")
    check_positive("observation.pos_scale_m", OmegaConf.select(cfg, "observation.pos_scale_m"))
    sc = cfg.scale
    for key in (
        "train_episodes",
        "eval_interval",
        "eval_episodes",
        "zero_shot_episodes",
        "final_eval_episodes",
        "n_train_envs",
        "n_eval_envs",
        "episodes_per_update",
    ):
        if OmegaConf.select(cfg, f"scale.{key}") < 1:
            raise ConfigError(f"scale.{key}", f"must be >= 1, got {sc[key]}")
    for key in ("critic_warmup_episodes", "workers"):
        if key == "workers" and OmegaConf.select(cfg, "scale.workers") is None:
            continue  # one per available core
        if OmegaConf.select(cfg, f"scale.{key}") < 0:
            raise ConfigError(f"scale.{key}", f"must be >= 0, got {sc[key]}")
    _validate_budget(sc)
    for key in ("hidden", "lstm_hidden", "latent", "vision_hidden", "noise_hold_steps"):
        if OmegaConf.select(cfg, f"model.{key}") < 1:
            raise ConfigError(f"model.{key}", "must be >= 1")
    to_schema(PPOConfig, cfg.algo)  # raises ConfigError("algo.<key>", ...)


def _validate_budget(sc: DictConfig) -> None:
    """The training budget splits into whole rounds of ``n_train_envs`` episodes (one per
    training env, rfl/learn/trainer.py): 3 envs on 8 episodes would train 9 ("episode 9/8");
    an update needs at most the whole budget; evaluation envs each get an episode."""
    if sc.n_train_envs > sc.train_episodes or sc.train_episodes % sc.n_train_envs:
        raise ConfigError(
            "scale.n_train_envs",
            f"must divide scale.train_episodes ({sc.train_episodes}): each round trains one "
            f"episode per env, got {sc.n_train_envs}",
        )
    if sc.episodes_per_update > sc.train_episodes:
        raise ConfigError(
            "scale.episodes_per_update",
            f"must be <= scale.train_episodes ({sc.train_episodes}), or the policy never "
            f"learns; got {sc.episodes_per_update}",
        )
    most = max(sc.eval_episodes, sc.zero_shot_episodes, sc.final_eval_episodes)
    if sc.n_eval_envs > most:
        raise ConfigError(
            "scale.n_eval_envs",
            f"must be <= the largest evaluation ({most} episodes), got {sc.n_eval_envs}",
        )
