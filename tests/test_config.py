"""Bad config fails before any simulation, with a message naming the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException

from rfl.config import CONF_DIR, compose_config
from rfl.errors import ConfigError
from rfl.sim import build_env


@pytest.mark.parametrize("name", ["none", "position", "orientation", "both"])
def test_every_uncertainty_option_composes_with_table_I_values(make_cfg, name):
    cfg = make_cfg(f"uncertainty={name}")
    table_1 = {
        "none": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        "position": (0.007, 0.016, 0.001, 0.0, 0.0, 0.0),
        "orientation": (0.0, 0.0, 0.0, 0.05, 0.15, 0.01),
        "both": (0.007, 0.015, 0.001, 0.05, 0.1, 0.01),
    }[name]
    u = cfg.uncertainty
    got = (u.initial.pos, u.eval.pos, u.increment.pos, u.initial.ori, u.eval.ori, u.increment.ori)
    assert got == pytest.approx(table_1)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("uncertainty.eval.pos=-0.01", "uncertainty.eval.pos"),
        ("uncertainty.initial.ori=-1", "uncertainty.initial.ori"),
        ("world.hole_diameter_m=0.025", "world.hole_diameter_m"),
        ("world.hole_depth_m=0.08", "world.hole_depth_m"),
        ("world.physics_timestep_s=0", "world.physics_timestep_s"),
        ("world.control_timestep_s=0.0255", "world.control_timestep_s"),
        ("world.bore_sectors=10", "world.bore_sectors"),
        ("scale.train_episodes=0", "scale.train_episodes"),
        ("scale.n_eval_envs=0", "scale.n_eval_envs"),
        ("scale.workers=-1", "scale.workers"),
        ("uncertainty.eval.pos=-1", "uncertainty.eval.pos"),
        ("uncertainty.increment.ori=nan", "uncertainty.increment.ori"),
        ("residual.buffer_steps=-1", "residual.buffer_steps"),
        ("residual.scale=[1.0]", "residual.scale"),
        ("controller.stiffness=[1,2,3]", "controller.stiffness"),
    ],
)
def test_bad_values_fail_naming_the_key(make_cfg, override, key):
    with pytest.raises(ConfigError) as info:
        make_cfg(override)
    assert info.value.key == key
    assert key in str(info.value)


def test_unknown_key_fails_at_composition(make_cfg):
    with pytest.raises(ConfigCompositionException, match=r"world\.hole_depht_m"):
        make_cfg("world.hole_depht_m=0.03")


def test_build_env_validates_a_config_mutated_after_composition(make_cfg):
    cfg = make_cfg()
    cfg.uncertainty.eval.ori = -0.1
    with pytest.raises(ConfigError, match=r"uncertainty\.eval\.ori"):
        build_env(cfg)


def test_the_config_reference_in_docs_is_up_to_date():
    from pathlib import Path

    from rfl.config.docs import reference_markdown

    committed = (Path(__file__).resolve().parents[1] / "docs" / "config.md").read_text()
    assert committed == reference_markdown(), "regenerate: python -m rfl.config > docs/config.md"


# ---- keys added with '+', typos, ranges; every option of every group ---------------------

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("+foo=1", "foo"),
        ("+scale.foo=1", "scale.foo"),
        ("+uncertainty.eval.bar=0.1", "uncertainty.eval.bar"),
        ("+inject_faults.crash=[1]", "inject_faults.crash"),
    ],
)
def test_a_key_added_with_plus_fails_naming_it(make_cfg, override, key):
    with pytest.raises(ConfigError) as info:
        make_cfg(override)
    assert info.value.key == key
    assert f"'{key}'" in str(info.value)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("scale.train_episode=3", "scale.train_episode"),
        ("seeed=1", "seeed"),
        ("residual.scael=[1.0]", "residual.scael"),
    ],
)
def test_a_typo_fails_at_composition_naming_the_key(make_cfg, override, key):
    with pytest.raises(ConfigCompositionException) as info:
        make_cfg(override)
    assert key in str(info.value)


def test_rfl_run_with_an_added_key_exits_2_naming_it_before_any_simulation(tmp_path):
    run_dir = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "rfl.run", "+foo=1", f"hydra.run.dir={run_dir}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "error: config key 'foo'" in done.stderr
    # Failed in validate: no run records, no simulation.
    for name in ("provenance.json", "config.yaml", "metrics.csv", "checkpoint.pt"):
        assert not (run_dir / name).exists(), name


def _options() -> list[tuple[str, str]]:
    """(group, option) of every file conf/<group>/<option>.yaml (schemas excluded)."""
    return [
        (group.name, path.stem)
        for group in sorted(p for p in CONF_DIR.iterdir() if p.is_dir())
        for path in sorted(group.glob("*.yaml"))
        if not path.stem.endswith("_schema")
    ]


OPTIONS = _options()


def _compose_option(group: str, option: str):
    # The policy group is rfl.evaluate's (conf/evaluate.yaml); the others the root config's.
    config_name = "evaluate" if group == "policy" else "config"
    return compose_config([f"{group}={option}"], config_name=config_name)


def test_the_groups_have_the_options_the_docs_name():
    groups = {group for group, _ in OPTIONS}
    assert groups >= {
        "algo",
        "controller",
        "curriculum",
        "experiment",
        "fsm",
        "model",
        "observation",
        "policy",
        "residual",
        "scale",
        "uncertainty",
        "variant",
        "world",
    }
    assert ("experiment", "fig5_contact") in OPTIONS and ("variant", "hybrid_fixed") in OPTIONS


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_option_of_every_group_composes(group, option):
    cfg = _compose_option(group, option)
    if group in ("algo", "controller", "curriculum", "observation", "policy"):
        assert cfg[group].name == option  # each option names itself
    if group == "residual":  # its mode, or the mode and what it is for (effort_preinsert)
        assert option == cfg.residual.name or option.startswith(f"{cfg.residual.name}_")
    if group in ("scale", "uncertainty", "experiment"):
        assert cfg[group].name == option


def _instantiate(cfg) -> None:
    """Build the objects a run builds from ``cfg``, short of the environment."""
    from rfl.curriculum import AdaptiveCurriculum, FixedCurriculum, make_curriculum
    from rfl.learn.models import RecurrentActorCritic, VisionActorCritic
    from rfl.learn.observations import ObservationBuilder
    from rfl.learn.rollout import make_model
    from rfl.residual import MODES, make_residual
    from rfl.sim.insertion import make_controller

    residual = make_residual(cfg.residual.name, list(cfg.residual.scale))
    assert isinstance(residual, MODES[cfg.residual.name])
    assert residual.dim == len(cfg.residual.scale)
    controller = make_controller(cfg)
    assert (controller.adaptive_params is not None) == bool(cfg.controller.adaptive)
    curriculum = make_curriculum(cfg.curriculum, cfg.uncertainty, 0)
    u = cfg.uncertainty
    if cfg.curriculum.name == "adaptive":
        assert isinstance(curriculum, AdaptiveCurriculum)
        assert curriculum.current() == pytest.approx((u.initial.pos, u.initial.ori))
    else:
        assert isinstance(curriculum, FixedCurriculum)
        level = u[cfg.curriculum.level]
        assert curriculum.current() == pytest.approx((level.pos, level.ori))
    builder = ObservationBuilder(cfg, cfg.observation.name)
    vision = cfg.observation.name == "vision"
    assert ("pixels" in builder.specs) == vision
    if residual.dim:  # residual=none has no policy
        model = make_model(cfg, residual.dim)
        assert isinstance(model, VisionActorCritic if vision else RecurrentActorCritic)


BUILT_GROUPS = ("residual", "controller", "curriculum", "uncertainty", "observation", "world")
BUILT = [(g, o) for g, o in OPTIONS if g in BUILT_GROUPS]


@pytest.mark.parametrize(("group", "option"), BUILT, ids=[f"{g}={o}" for g, o in BUILT])
def test_every_option_builds_its_objects(group, option):
    _instantiate(_compose_option(group, option))


@pytest.mark.parametrize(
    "overrides",
    [
        ["world=default"],
        ["residual=none", "uncertainty=none"],
        ["residual=effort", "controller=adaptive", "uncertainty=position"],
        ["residual=pose_feedback", "observation=vision", "uncertainty=orientation"],
    ],
    ids=lambda overrides: " ".join(overrides),
)
def test_a_few_options_build_their_environment(overrides):
    from rfl.residual import MODES

    cfg = compose_config(overrides)
    env = build_env(cfg)
    mode = MODES[cfg.residual.name]
    assert env.action_spec().shape == (mode.__new__(mode).dim,)
    assert env.task.residual.name == cfg.residual.name
    assert (env.task.controller.adaptive_params is not None) == bool(cfg.controller.adaptive)
    assert env.task.uncertainty == pytest.approx(
        (cfg.uncertainty.eval.pos, cfg.uncertainty.eval.ori)
    )


@pytest.mark.parametrize("group", ["algo", "model", "fsm"])
def test_a_default_option_holds_its_schemas_defaults(make_cfg, group):
    """The default option's YAML repeats its schema's defaults, which a config composed
    without the group gets (``rfl.evaluate``'s ``algo``); keep them equal."""
    from omegaconf import OmegaConf

    from rfl.config import GROUP_SCHEMAS

    schema = OmegaConf.to_container(OmegaConf.structured(GROUP_SCHEMAS[group]))
    assert OmegaConf.to_container(make_cfg()[group]) == schema
    evaluate = compose_config([], config_name="evaluate")
    assert OmegaConf.to_container(evaluate[group]) == schema


def test_the_runtime_parameter_objects_are_the_config_schemas(make_cfg):
    """The controller and PPO take the schema objects, built from the composed values."""
    from omegaconf import OmegaConf

    from rfl.config import PPOConfig, to_schema
    from rfl.control.impedance import ControllerConfig
    from rfl.learn import ppo
    from rfl.sim.insertion import make_controller

    cfg = make_cfg()
    controller = make_controller(cfg)
    assert type(controller.params) is ControllerConfig
    assert OmegaConf.to_container(OmegaConf.structured(controller.params)) == (
        OmegaConf.to_container(cfg.controller)
    )
    assert controller.adaptive_params is controller.params.adaptation  # controller=adaptive
    assert controller.tcp_offset_m == cfg.world.peg_length_m
    assert ppo.PPOConfig is PPOConfig
    algo = to_schema(PPOConfig, cfg.algo)
    assert OmegaConf.to_container(OmegaConf.structured(algo)) == OmegaConf.to_container(cfg.algo)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("controller.stiffness", [1500.0] * 5 + [2000.0]),
        ("controller.adaptation.kappa", [1.0] * 5 + [-1.0]),
        ("fsm.contact_force_n", 0.0),
        ("algo.gamma", 1.5),
    ],
)
def test_a_plain_config_is_checked_like_a_composed_one(make_cfg, key, value):
    """Episode workers validate a plain copy of the config (read back from YAML): the checks
    of the schemas that are runtime objects run on it too."""
    from omegaconf import OmegaConf

    from rfl.config import validate

    plain = OmegaConf.create(OmegaConf.to_container(make_cfg(), resolve=True))
    OmegaConf.update(plain, key, value)
    with pytest.raises(ConfigError) as info:
        validate(plain)
    assert info.value.key == key


def test_the_model_schemas_initial_log_std_is_the_models_default():
    import inspect

    from rfl.config import ModelConfig
    from rfl.learn.models import RecurrentActorCritic, VisionActorCritic

    for cls in (RecurrentActorCritic, VisionActorCritic):
        default = inspect.signature(cls).parameters["init_log_std"].default
        assert default == ModelConfig().init_log_std


# ---- physical bounds and budgets (issue: absurd values passed silently) -----------------

HYBRID_1E9 = "residual.scale=[" + ",".join(["1e9"] * 14) + "]"


@pytest.mark.parametrize(
    ("overrides", "key", "says"),
    [
        (["seed=-1"], "seed", "[0, 4294967295]"),
        (["seed=4294967296"], "seed", "[0, 4294967295]"),
        (["residual.states=[]"], "residual.states", "at least one state"),
        (["scale.final_eval_episodes=0"], "scale.final_eval_episodes", ">= 1"),
        (["scale.episodes_per_update=0"], "scale.episodes_per_update", ">= 1"),
        (["scale.episodes_per_update=9"], "scale.episodes_per_update", "never learns"),
        (["scale.n_train_envs=100000"], "scale.n_train_envs", "must divide"),
        (["scale.n_train_envs=3"], "scale.n_train_envs", "must divide"),
        (["scale.n_eval_envs=5"], "scale.n_eval_envs", "largest evaluation"),
        (["uncertainty.eval.pos=10"], "uncertainty.eval.pos", "fixture_half_width_m / 3"),
        (["uncertainty.initial.pos=0.034"], "uncertainty.initial.pos", "0.03333 m"),
        (["uncertainty.eval.ori=0.3"], "uncertainty.eval.ori", "0.25 rad"),
        ([HYBRID_1E9], "residual.scale", "87 Nm, joint 1's torque limit"),
        (
            ["residual=effort", "residual.scale=[15,15,15,15,13,3,3]"],
            "residual.scale",
            "entry 4 is 13: must be <= 12 Nm",
        ),
        (["residual=wrench", "residual.scale=[1e30,30,30,10,10,10]"], "residual.scale", "150 N"),
        (["residual=wrench", "residual.scale=[30,30,30,13,10,10]"], "residual.scale", "12 Nm"),
        (
            ["residual=joint_feedback", "residual.scale=[0.6,0.05,0.05,0.05,0.15,0.15,0.15]"],
            "residual.scale",
            "0.5 rad",
        ),
        (
            ["residual=pose_feedback", "residual.scale=[0.2,0.03,0.03,0.15,0.15,0.15]"],
            "residual.scale",
            "0.1 m, half the plate",
        ),
        (
            ["controller.stiffness=[1e12,1e12,1e12,60,60,60]"],
            "controller.stiffness",
            "<= 10000 N/m",
        ),
        (["controller.stiffness=[1500,1500,1500,60,60,2000]"], "controller.stiffness", "Nm/rad"),
        (
            ["controller.adaptation.k_max=[2e4,3000,3000,150,150,150]"],
            "controller.adaptation.k_max",
            "N/m",
        ),
        (["fsm.stiffness_search_xy=1e6"], "fsm.stiffness_search_xy", "N/m"),
        (["world.physics_timestep_s=0.025"], "world.physics_timestep_s", "0.002 s"),
        (
            ["world.physics_timestep_s=0.002", "world.control_timestep_s=0.002"],
            "world.control_timestep_s",
            "2 or more",
        ),
    ],
)
def test_absurd_values_are_bounded_by_physical_limits_naming_the_key(overrides, key, says):
    with pytest.raises(ConfigError) as info:
        compose_config(overrides)
    assert info.value.key == key
    assert says in str(info.value), str(info.value)


def test_every_shipped_option_lies_within_the_bounds():
    # The bounds leave every shipped group option and preset valid (composed above too).
    for residual in ("effort", "wrench", "joint_feedback", "pose_feedback", "hybrid", "scratch"):
        compose_config([f"residual={residual}"])
    for scale in ("smoke", "quick", "paper"):
        for experiment in ("fig3_vision", "fig5_contact", "fig7_protocol"):
            compose_config([f"scale={scale}", f"experiment={experiment}"])


def test_the_residual_scale_bounds_follow_the_robots_torque_limits():
    from rfl.config import residual_scale_bounds
    from rfl.sim.panda import TORQUE_LIMITS_NM

    bounds = [b for b, _ in residual_scale_bounds("hybrid", 0.1)]
    assert bounds[:7] == list(TORQUE_LIMITS_NM) == [87.0] * 4 + [12.0] * 3
    assert bounds[7:] == [0.5] * 7


def test_a_schema_is_not_an_option():
    from rfl.config import reject_schema_choices

    reject_schema_choices({"residual": "hybrid", "hydra/launcher": "rfl_local"})
    with pytest.raises(ConfigError) as info:
        reject_schema_choices({"residual": "residual_schema"})
    assert info.value.key == "residual" and "hybrid" in str(info.value)
