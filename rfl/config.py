"""Typed configuration: dataclass schemas registered in Hydra's ConfigStore, and validation.

The YAML values live in ``conf/``; these schemas give every key its type, so a typo or an
unknown key fails when Hydra composes the config. :func:`validate` then checks ranges and
geometry and raises :class:`rfl.errors.ConfigError` naming the key, before any simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from rfl.control.adaptive import AdaptiveParams
from rfl.control.fsm import FsmConfig
from rfl.curriculum.config import CurriculumConfig
from rfl.curriculum.config import register as register_curriculum
from rfl.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The ``conf/`` folder of a source checkout (an editable install keeps it next to rfl/)."""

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
MAX_STIFFNESS = [1.0e4] * 3 + [1.0e3] * 3
"""Largest Cartesian stiffness, N/m and Nm/rad: libfranka's default is 3000 N/m and
300 Nm/rad; at 1e4 N/m Table I's 1.5 cm error already asks for 150 N, about what the
87 Nm joints give at the tcp, and at 1e3 Nm/rad a 0.012 rad tilt asks for the 12 Nm of the
wrist joints: a stiffer law only saturates the torque limits."""
MAX_RESIDUAL_FORCE_N = 150.0
"""Largest residual force scale: what the 87 Nm shoulder joints give at the tcp (~0.6 m)."""
MAX_RESIDUAL_ANGLE_RAD = 0.5
"""Largest residual angle scale (joint offset or tcp rotation): 0.5 rad of a shoulder joint
moves the tcp ~0.3 m, off the 0.2 m plate."""


@dataclass
class StdPair:
    """Standard deviations of the hole pose.

    Attributes:
        pos: of the horizontal position offset (x and y each), in m.
        ori: of the tilt (rotation vector x and y each), in rad.
    """

    pos: float = 0.0
    ori: float = 0.0


@dataclass
class UncertaintyConfig:
    """One column of the paper's Table I: curriculum start, evaluation level, increment.

    Attributes:
        name: the option (none, position, orientation, both, hardware).
        initial: the curriculum's starting stds.
        eval: the fixed difficulty of the evaluation environments.
        increment: the curriculum's step.
    """

    name: str = "none"
    initial: StdPair = field(default_factory=StdPair)
    eval: StdPair = field(default_factory=StdPair)
    increment: StdPair = field(default_factory=StdPair)


@dataclass
class WorldConfig:
    """Geometry and timing of the peg-in-hole world. Lengths in m, times in s, angles in rad."""

    peg_diameter_m: float = 0.025
    peg_length_m: float = 0.070
    peg_mass_kg: float = 0.05
    hole_diameter_m: float = 0.0258
    hole_depth_m: float = 0.040
    bore_sectors: int = 24
    fixture_half_width_m: float = 0.10
    fixture_base_thickness_m: float = 0.010
    # Centre of the fixture's upper face (the orientation pivot), world frame.
    hole_nominal_pos_m: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.10])
    physics_timestep_s: float = 0.001
    control_timestep_s: float = 0.025
    time_limit_s: float = 10.0
    camera_size_px: int = 84


@dataclass
class ControllerConfig:
    """The ``controller`` group: Cartesian impedance gains (see rfl/control/impedance.py).

    Stiffness and damping vectors are (x, y, z, rx, ry, rz): N/m, Nm/rad, N s/m, Nm s/rad.

    Attributes:
        name: impedance or adaptive.
        stiffness: Cartesian stiffness (x, y, z in N/m; rx, ry, rz in Nm/rad).
        damping_ratio: damping as a fraction of critical, per axis.
        apparent_mass: per axis mass (kg) and inertia (kg m^2) the damping is computed for.
        min_damping: lower bound of the damping (N s/m, Nm s/rad).
        filter_time_constant_s: first-order filter of the set-point, in s.
        null_stiffness: joint-space posture stiffness in the null space, in Nm/rad.
        pinv_damping: damping of the Jacobian pseudo-inverse (dimensionless).
        adaptive: adapt feed-forward wrench and stiffness (Johannsmeier et al.).
        adaptation: the adaptation law's rates and bounds (rfl/control/adaptive.py).
    """

    name: str = "impedance"
    stiffness: list[float] = field(default_factory=lambda: [1500.0] * 3 + [60.0] * 3)
    damping_ratio: float = 1.0
    apparent_mass: list[float] = field(default_factory=lambda: [2.0] * 3 + [0.05] * 3)
    min_damping: list[float] = field(default_factory=lambda: [20.0] * 3 + [1.0] * 3)
    filter_time_constant_s: float = 0.02
    null_stiffness: float = 10.0
    pinv_damping: float = 1e-4
    adaptive: bool = False
    adaptation: AdaptiveParams = field(default_factory=AdaptiveParams)


@dataclass
class ResidualConfig:
    """The ``residual`` group (rfl/residual): the mode, its action scale, where it acts.

    Attributes:
        name: none, effort, wrench, joint_feedback, pose_feedback, hybrid or scratch.
        scale: per action dimension, in the mode's units (Nm, N, rad, m).
        states: state-machine states in which the policy acts.
        buffer_steps: physics steps (1 ms) of controller alone at the end of
            move_to_preinsert, before its goal check (paper §V-B).
    """

    name: str = "none"
    scale: list[float] = field(default_factory=list)
    states: list[str] = field(default_factory=lambda: ["search_hole", "insertion"])
    buffer_steps: int = 0


@dataclass
class PolicyConfig:
    """``rfl.evaluate``'s policy: zero, random, constant (``value``) or checkpoint (``path``)."""

    name: str = "zero"
    value: Any = 0.0
    path: str | None = None


@dataclass
class ObservationConfig:
    """The ``observation`` group: ``proprio`` (LSTM) or ``vision`` (CNN).

    Attributes:
        pos_scale_m: the tcp position entries are divided by this (m), then clipped to
            +-10. 1.0 (metres) is what every recorded result used; 0.01 makes the search's
            centimetres O(1) inputs like the scaled wrench.
    """

    name: str = "proprio"
    pos_scale_m: float = 1.0


@dataclass
class ModelConfig:
    """Actor-critic sizes (rfl/learn/models.py).

    Attributes:
        privileged_critic: the critic head also reads the hidden hole pose and the elapsed
            time (rfl/learn/observations.py, PRIVILEGED_DIM); the actor never does. Off:
            the paper's shared actor-critic.
        noise_hold_steps: training episodes' exploration noise is drawn every this many
            policy steps and held between (rfl/learn/models.py, HeldNoise); 1: a fresh draw
            every step, the usual PPO.
    """

    hidden: int = 64
    lstm_hidden: int = 64
    latent: int = 64
    vision_hidden: int = 256
    init_log_std: float = -1.6
    privileged_critic: bool = False
    noise_hold_steps: int = 1


@dataclass
class AlgoConfig:
    """The ``algo`` group: PPO (see :class:`rfl.learn.ppo.PPOConfig` for the reasons)."""

    name: str = "ppo"
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    lr: float = 3e-4
    lr_schedule: str = "linear"
    adam_eps: float = 1e-5
    max_grad_norm: float = 0.5
    epochs: int = 10
    num_minibatches: int = 32
    normalize_advantages: bool = True
    target_kl: float | None = None
    normalize_observations: bool = True
    normalize_returns: bool = True
    clip_value_loss: bool = True


@dataclass
class ScaleConfig:
    """The ``scale`` group: the budget of a run (smoke: tests, quick: 2-core machine, paper)."""

    name: str = "smoke"
    train_episodes: int = 8
    eval_interval: int = 4
    eval_episodes: int = 4
    zero_shot_episodes: int = 4
    final_eval_episodes: int = 4
    critic_warmup_episodes: int = 4
    n_train_envs: int = 2
    n_eval_envs: int = 2
    workers: int | None = 1  # None: one per core this process may use (rfl.cores)
    episodes_per_update: int = 2


@dataclass
class FaultInjectionConfig:
    """Testing hooks.

    Attributes:
        nan_action_episodes: training episodes (global indices) whose third policy step
            gets a NaN action.
        divergence_episodes: training episodes whose physics diverges at the third policy
            step (joint velocities of 1e10).
        crash_seeds: seeds whose run raises RuntimeError before any simulation (tests of
            sweep failures).
    """

    nan_action_episodes: list[int] = field(default_factory=list)
    divergence_episodes: list[int] = field(default_factory=list)
    crash_seeds: list[int] = field(default_factory=list)


@dataclass
class VariantConfig:
    """The ``variant`` group: one curve of a figure, a named combination of other groups.

    A variant file (``conf/variant/<name>.yaml``, package ``_global_``) overrides groups and
    keys, e.g. ``hybrid_fixed`` = ``residual=hybrid curriculum=fixed``; sweeping ``variant``
    sweeps combinations that are not a cartesian product of groups.

    Attributes:
        name: the curve's label in metrics.csv and figures; empty: derived from the residual
            mode and the curriculum (``hybrid``, ``hybrid_fixed``).
    """

    name: str = ""


@dataclass
class ExperimentConfig:
    """The ``experiment`` group: one preset per paper figure or table (``conf/experiment``).

    Attributes:
        name: the preset (``none`` when training a single configuration).
        figure: the ``python -m rfl.plot`` figure its results make (``fig5`` ...).
        sweeps: by scale name, the sweep of ``-m`` (Hydra sweeper params: key -> comma
            list or ``range(a,b)``); the command line's own sweep values replace these.
        sweep_dir: folder of the sweep's runs, under ``results/sweeps/<scale>/``.
        sweep_subdir: a job's folder in it (``hydra.sweep.subdir``); empty: the job's
            overrides (without seed, scale, experiment), then ``seed<n>``.
        train: false for a preset that only renders (``table1``): ``rfl.run`` draws its
            figure into the run directory instead of training.
    """

    name: str = "none"
    figure: str = ""
    sweeps: dict[str, dict[str, str]] = field(default_factory=dict)
    sweep_dir: str = "adhoc"
    sweep_subdir: str = ""
    train: bool = True


@dataclass
class RflConfig:
    """The root config."""

    seed: int = 0
    world: WorldConfig = field(default_factory=WorldConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    fsm: FsmConfig = field(default_factory=FsmConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    inject_faults: FaultInjectionConfig = field(default_factory=FaultInjectionConfig)
    variant: VariantConfig = field(default_factory=VariantConfig)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)


@dataclass
class EvaluateConfig(RflConfig):
    """``python -m rfl.evaluate``: the root config plus the evaluation's own keys."""

    episodes: int = 50
    trace: bool = False
    video: bool = False
    video_episodes: int = 1
    policy: PolicyConfig = field(default_factory=PolicyConfig)


def run_dirname(override_dirname: str, limit: int = 80) -> str:
    """A sweep job's folder name from its overrides (``hydra.job.override_dirname``).

    ``""`` (only the seed swept) -> ``default``; longer than ``limit`` characters -> the first
    ``limit`` characters, ``-``, and 8 hex digits of the whole, so names stay unique.
    """
    import hashlib
    import re

    name = re.sub(r"[/\\\[\]'\" ]", "_", override_dirname) or "default"
    if len(name) <= limit:
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:8]
    return f"{name[:limit]}-{digest}"


def sweep_subdir(preset: str, override_dirname: str, seed: int) -> str:
    """``hydra.sweep.subdir``: the preset's ``experiment.sweep_subdir``, else
    ``<run_dirname(override_dirname)>/seed<seed>``."""
    return preset or f"{run_dirname(override_dirname)}/seed{seed}"


def default_run_dir(train: bool, figure: str, training_dir: str) -> str:
    """``hydra.run.dir``'s default: ``training_dir`` for a training run, and
    ``results/runs/<figure>`` for a preset that only renders (``experiment=table1``), so
    that it never writes into a training run's directory."""
    return training_dir if train else f"results/runs/{figure}"


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore and rfl's resolvers (idempotent)."""
    if not OmegaConf.has_resolver("rfl_subdir"):
        OmegaConf.register_new_resolver("rfl_subdir", sweep_subdir)
    if not OmegaConf.has_resolver("rfl_run_dir"):
        OmegaConf.register_new_resolver("rfl_run_dir", default_run_dir)
    cs = ConfigStore.instance()
    cs.store(name="rfl_schema", node=RflConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(group="uncertainty", name="uncertainty_schema", node=UncertaintyConfig)
    cs.store(group="controller", name="controller_schema", node=ControllerConfig)
    cs.store(group="world", name="world_schema", node=WorldConfig)
    cs.store(group="fsm", name="fsm_schema", node=FsmConfig)
    cs.store(group="residual", name="residual_schema", node=ResidualConfig)
    cs.store(group="policy", name="policy_schema", node=PolicyConfig)
    cs.store(group="observation", name="observation_schema", node=ObservationConfig)
    cs.store(group="algo", name="algo_schema", node=AlgoConfig)
    cs.store(group="scale", name="scale_schema", node=ScaleConfig)
    cs.store(group="variant", name="variant_schema", node=VariantConfig)
    cs.store(group="experiment", name="experiment_schema", node=ExperimentConfig)
    register_curriculum(cs)


def compose_config(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with Hydra overrides, outside a Hydra app.

    Args:
        overrides: Hydra override strings, e.g. ``["uncertainty=position", "seed=3"]``.
        config_name: the primary config file in ``conf/``.

    Returns:
        The composed config, validated with :func:`validate`.
    """
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=list(overrides or []))
    validate(cfg)
    return cfg


def group_options(group: str) -> list[str]:
    """The options of config group ``group``: its files ``conf/<group>/<option>.yaml``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def reject_schema_choices(choices: Any) -> None:
    """Raise :class:`ConfigError` for a group set to its schema (``residual=residual_schema``).

    The schemas are stored in their groups so that the option files can extend them, which
    makes Hydra accept them as options; they hold only the schema's defaults.

    Args:
        choices: ``hydra.runtime.choices``, group -> chosen option.
    """
    for group, option in dict(choices or {}).items():
        if isinstance(option, str) and option.endswith("_schema") and "/" not in str(group):
            raise ConfigError(
                str(group),
                f"'{option}' is the group's schema, not an option; options: "
                f"{', '.join(group_options(str(group)))}",
            )


def check_trainable(cfg: DictConfig) -> None:
    """A config ``rfl.run`` can train: it has a policy (``residual`` other than none)."""
    if cfg.residual.name == "none":
        modes = ", ".join(o for o in group_options("residual") if o != "none")
        raise ConfigError(
            "residual",
            f"residual=none is the controller alone: it has no policy to train "
            f"(python -m rfl.evaluate runs it); choose one of {modes}",
        )


def _positive(cfg: Any, key: str) -> float:
    value = OmegaConf.select(cfg, key)
    if value is None or not math.isfinite(value) or value <= 0:
        raise ConfigError(key, f"must be a positive finite number, got {value!r}")
    return float(value)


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
        _positive(cfg, key)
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
    _validate_controller(cfg)
    _validate_fsm(cfg)
    _validate_residual(cfg)
    _validate_learning(cfg)
    if w.camera_size_px < 16:
        raise ConfigError("world.camera_size_px", f"must be >= 16, got {w.camera_size_px}")


def _validate_vector(cfg: Any, key: str, size: int, minimum: float = 0.0) -> None:
    value = OmegaConf.select(cfg, key)
    if value is None or len(value) != size:
        raise ConfigError(key, f"must be a list of {size} numbers, got {value!r}")
    for item in value:
        if not math.isfinite(item) or item < minimum:
            raise ConfigError(key, f"every entry must be a finite number >= {minimum}, got {item}")


def _validate_controller(cfg: DictConfig) -> None:
    if cfg.controller.name not in ("impedance", "adaptive"):
        raise ConfigError("controller.name", f"unknown controller '{cfg.controller.name}'")
    for key in ("stiffness", "apparent_mass", "min_damping"):
        _validate_vector(cfg, f"controller.{key}", 6)
    for key in ("damping_ratio", "null_stiffness", "pinv_damping"):
        _positive(cfg, f"controller.{key}")
    if cfg.controller.filter_time_constant_s < 0:
        raise ConfigError("controller.filter_time_constant_s", "must be >= 0")
    for key in AdaptiveParams.__dataclass_fields__:
        _validate_vector(cfg, f"controller.adaptation.{key}", 6)
    for key in ("controller.stiffness", "controller.adaptation.k_max", "fsm.stiffness_free"):
        _validate_stiffness(cfg, key, OmegaConf.select(cfg, key))
    for key, axis in (("stiffness_search_xy", 0), ("stiffness_insert_xy", 0)):
        _validate_stiffness(cfg, f"fsm.{key}", [cfg.fsm[key]], axis)
    _validate_stiffness(cfg, "fsm.stiffness_insert_rot", [cfg.fsm.stiffness_insert_rot], 3)


def _validate_stiffness(cfg: Any, key: str, values: Any, first_axis: int = 0) -> None:
    """Entries of a Cartesian stiffness (axes from ``first_axis``) within :data:`MAX_STIFFNESS`."""
    for i, value in enumerate(list(values)[: 6 - first_axis]):
        bound = MAX_STIFFNESS[first_axis + i]
        if not value <= bound:
            unit = "N/m" if first_axis + i < 3 else "Nm/rad"
            raise ConfigError(
                key,
                f"entry {first_axis + i} is {value:g} {unit}: must be <= {bound:g} {unit} "
                "(stiffer only saturates the robot's torque limits)",
            )


def _validate_fsm(cfg: DictConfig) -> None:
    from rfl.control.fsm import ACTIVE_STATES

    f = cfg.fsm
    for key in (
        "approach_speed_m_s",
        "contact_speed_m_s",
        "contact_force_n",
        "contact_travel_m",
        "search_speed_m_s",
        "spiral_pitch_m",
        "pose_tol_m",
        "pose_tol_rad",
        "align_tol_rad",
        "insert_goal_tol_m",
        "hole_detect_depth_m",
    ):
        _positive(cfg, f"fsm.{key}")
    for key in (
        "spiral_radius_m",
        "search_force_n",
        "align_force_n",
        "insert_force_n",
        "wiggle_torque_nm",
        "wiggle_hz",
        "settle_s",
        "align_duration_s",
        "preinsert_height_m",
    ):
        value = OmegaConf.select(cfg, f"fsm.{key}")
        if not math.isfinite(value) or value < 0:
            raise ConfigError(f"fsm.{key}", f"must be a finite number >= 0, got {value}")
    labels = {s.label for s in ACTIVE_STATES}
    for name, value in f.timeouts_s.items():
        if name not in labels:
            raise ConfigError(f"fsm.timeouts_s.{name}", f"unknown state; states: {sorted(labels)}")
        if not math.isfinite(value) or value <= 0:
            raise ConfigError(f"fsm.timeouts_s.{name}", f"must be > 0 s, got {value}")
    missing = labels - set(f.timeouts_s)
    if missing:
        raise ConfigError("fsm.timeouts_s", f"missing a timeout for {sorted(missing)}")
    _validate_vector(cfg, "fsm.stiffness_free", 6)


def _validate_residual(cfg: DictConfig) -> None:
    from rfl.control.fsm import ACTIVE_STATES
    from rfl.residual import MODES

    r = cfg.residual
    if r.name not in MODES:
        raise ConfigError("residual.name", f"unknown mode '{r.name}'; modes: {sorted(MODES)}")
    dim = MODES[r.name].__new__(MODES[r.name]).dim
    _validate_vector(cfg, "residual.scale", dim)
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
    from rfl.residual import MODES
    from rfl.sim.panda import TORQUE_LIMITS_NM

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
    _positive(cfg, "observation.pos_scale_m")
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
    from rfl.learn.ppo import PPOConfig

    values = {k: v for k, v in OmegaConf.to_container(cfg.algo).items() if k != "name"}
    PPOConfig(**values)  # raises ConfigError("algo.<key>", ...)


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


def _attribute_docs(schema: type) -> dict[str, str]:
    """``name: text`` of the ``Attributes:`` section of a dataclass's docstring."""
    import inspect
    import re

    doc = inspect.getdoc(schema) or ""
    if "Attributes:" not in doc:
        return {}
    notes: dict[str, str] = {}
    current = None
    for line in doc.split("Attributes:", 1)[1].splitlines():
        match = re.match(r"^    (\w+): (.*)$", line)
        if match:
            current = match.group(1)
            notes[current] = match.group(2).strip()
        elif current and line.startswith("        "):
            notes[current] += " " + line.strip()
        elif line.strip():
            current = None
    return notes


def _schema_attribute_notes(cfg: DictConfig, prefix: str = "") -> dict[str, str]:
    """Notes for every key of a structured config, from its schemas' docstrings."""
    import dataclasses

    notes: dict[str, str] = {}
    schema = OmegaConf.get_type(cfg)
    if schema is None or not dataclasses.is_dataclass(schema):
        return notes
    for name, text in _attribute_docs(schema).items():
        notes[f"{prefix}{name}"] = text
    for key in cfg:
        node = cfg._get_node(key)
        if isinstance(node, DictConfig) and not node._is_none():
            notes.update(_schema_attribute_notes(node, f"{prefix}{key}."))
    return notes


def reference_markdown() -> str:
    """A Markdown reference of every config key: group, key, default, and its comment.

    The values are the defaults of ``conf/config.yaml`` (with each group's default option);
    the units and reasons are the comments next to each key in the YAML files.
    """
    import re

    cfg = compose_config([])
    lines = [
        "# Configuration reference",
        "",
        "Generated by `python -m rfl.config > docs/config.md` from `conf/` (the defaults of",
        "`conf/config.yaml`). Units are in the key names (`_m`, `_s`, `_rad`, `_n`, `_nm`) or",
        "in the comment. Options of each group are the files in `conf/<group>/`.",
        "",
    ]
    comments: dict[str, str] = {}
    for path in sorted(CONF_DIR.rglob("*.yaml")):
        group = path.parent.name if path.parent != CONF_DIR else ""
        text = path.read_text()
        if text.startswith("# @package _global_"):
            continue  # presets and variants: their keys are not relative to their group
        for line in text.splitlines():
            match = re.match(r"^\s*([A-Za-z_][\w]*):\s*[^#]*#\s*(.+)$", line)
            if match:
                key = f"{group}.{match.group(1)}" if group else match.group(1)
                comments.setdefault(key, match.group(2).strip())
    options = {
        p.name: sorted(f.stem for f in p.glob("*.yaml"))
        for p in sorted(CONF_DIR.iterdir())
        if p.is_dir()
    }
    container = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(container, dict)

    def walk(prefix: str, node: Any) -> list[tuple[str, Any]]:
        if isinstance(node, dict) and node:
            out = []
            for key, value in node.items():
                out += walk(f"{prefix}.{key}" if prefix else key, value)
            return out
        return [(prefix, node)]

    attribute_notes = _schema_attribute_notes(cfg)
    lines += ["| key | default | notes |", "|---|---|---|"]
    for key, value in walk("", container):
        if key.startswith("hydra"):
            continue
        note = comments.get(key) or attribute_notes.get(key, "")
        lines.append(f"| `{key}` | `{value}` | {note} |")
    lines += ["", "## Groups and options", ""]
    for group, names in options.items():
        lines.append(f"- `{group}`: {', '.join(f'`{n}`' for n in names)}")
    lines += [
        "",
        "## `hydra/launcher=rfl_local` (the default of `rfl.run -m`)",
        "",
        "| key | default | notes |",
        "|---|---|---|",
    ]
    from rfl.sweep.local import RflLocalLauncherConf

    launcher_notes = _attribute_docs(RflLocalLauncherConf)
    for name, value in vars(RflLocalLauncherConf()).items():
        if not name.startswith("_"):
            note = launcher_notes.get(name, "")
            lines.append(f"| `hydra.launcher.{name}` | `{value}` | {note} |")
    lines += [
        "",
        "The Slurm launcher's keys (`hydra/launcher=rfl_submitit_slurm`) are in",
        "[cluster.md](cluster.md).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(reference_markdown(), end="")
