"""The adaptive curriculum (paper §V-C, Table I): rule, bounds, independence, checkpoints."""

from __future__ import annotations

import json

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from rfl.config import CONF_DIR, UncertaintyConfig, register_configs
from rfl.curriculum import (
    HISTORY_COLUMNS,
    AdaptiveCurriculum,
    Curriculum,
    CurriculumConfig,
    FixedCurriculum,
    make_curriculum,
    register,
)
from rfl.errors import ConfigError

BOTH = {"initial": (0.007, 0.05), "increment": (0.001, 0.01)}  # Table I, "Both Unc. types"


def feed(cur: Curriculum, successes: int, failures: int) -> None:
    """One window's worth of outcomes: ``successes`` then ``failures`` episodes."""
    for outcome in [True] * successes + [False] * failures:
        cur.update(outcome)


def both(**kwargs) -> AdaptiveCurriculum:
    return AdaptiveCurriculum(BOTH["initial"], BOTH["increment"], **kwargs)


def test_starts_at_initial_and_waits_for_a_full_window():
    cur = both(window=10)
    assert cur.current() == (0.007, 0.05)
    feed(cur, 9, 0)  # 9 of 10: the window is not finished yet
    assert cur.current() == (0.007, 0.05)
    assert cur.history == []
    cur.update(True)
    assert cur.current() == (0.008, 0.06)


@pytest.mark.parametrize(
    ("successes", "change", "expected"),
    [
        (0, -1, (0.006, 0.04)),
        (5, -1, (0.006, 0.04)),  # 0.5 < 0.6
        (6, 0, (0.007, 0.05)),  # exactly 0.6 holds ("below 0.6" decreases)
        (7, 0, (0.007, 0.05)),  # exactly 0.7 holds ("above 0.7" increases)
        (8, 1, (0.008, 0.06)),  # 0.8 > 0.7
        (10, 1, (0.008, 0.06)),
    ],
)
def test_one_window_decreases_holds_or_increases(successes, change, expected):
    cur = both(window=10)
    feed(cur, successes, 10 - successes)
    assert cur.current() == pytest.approx(expected, abs=1e-15)
    (record,) = cur.history
    assert record.change == change
    assert record.success_rate == successes / 10
    assert (record.pos_std, record.ori_std) == cur.current()


def test_boundaries_hold_with_the_hardware_window_of_15():
    # 9/15 = 0.6 and 10/15 = 0.667 hold; 8/15 decreases; 11/15 = 0.733 increases.
    changes = []
    for successes in (8, 9, 10, 11):
        cur = both(window=15)
        feed(cur, successes, 15 - successes)
        changes.append(cur.history[0].change)
    assert changes == [-1, 0, 0, 1]


def test_stds_stay_on_the_grid_without_drift():
    cur = both(window=1)
    for _ in range(50):
        cur.update(True)
    assert cur.current() == (0.057, 0.55)  # 0.007 + 50 * 0.001, 0.05 + 50 * 0.01, as typed
    for _ in range(50):
        cur.update(False)
    assert cur.current() == (0.007, 0.05)


def test_never_below_zero_and_one_step_up_leaves_zero():
    cur = AdaptiveCurriculum((0.005, 0.015), (0.002, 0.01), window=1)
    for _ in range(20):
        cur.update(False)
    assert cur.current() == (0.0, 0.0)
    assert [r.pos_std for r in cur.history[:4]] == pytest.approx([0.003, 0.001, 0.0, 0.0])
    assert all(r.pos_std >= 0 and r.ori_std >= 0 for r in cur.history)
    assert cur.history[-1].change == -1  # the decision is recorded even when blocked
    cur.update(True)  # 20 failures at zero do not have to be undone one by one
    assert cur.current() == pytest.approx((0.001, 0.005), abs=1e-15)


def test_maximum_is_respected_per_axis_and_unbounded_when_none():
    cur = both(window=1, max_pos=0.0095, max_ori=None)
    for _ in range(10):
        cur.update(True)
    pos, ori = cur.current()
    assert pos == 0.0095  # capped between grid points, at the cap itself
    assert ori == pytest.approx(0.15)  # unbounded axis kept going
    cur.update(False)  # one step down leaves the cap
    assert cur.current() == pytest.approx((0.009, 0.14))


def test_hardware_protocol_adapts_orientation_only():
    # Paper §V-D: start 5 mm and 0.015 rad, only the tilt adapts, 0.0025 rad per 15 episodes.
    cur = AdaptiveCurriculum((0.005, 0.015), (0.001, 0.0025), window=15, adapt=["ori"])
    feed(cur, 15, 0)
    assert cur.current() == (0.005, 0.0175)
    feed(cur, 12, 3)  # 0.8
    assert cur.current() == (0.005, 0.02)
    feed(cur, 0, 15)
    assert cur.current() == (0.005, 0.0175)
    assert [r.episode for r in cur.history] == [15, 30, 45]


def test_an_axis_with_zero_increment_never_moves():
    # uncertainty=position: Table I gives no orientation uncertainty and no increment.
    cur = AdaptiveCurriculum((0.007, 0.0), (0.001, 0.0), window=2)
    feed(cur, 2, 0)
    feed(cur, 2, 0)
    assert cur.current() == (0.009, 0.0)


def test_each_environment_adapts_on_its_own():
    good, bad = both(env_id=0, window=10), both(env_id=1, window=10)
    for _ in range(3):
        feed(good, 10, 0)
        feed(bad, 0, 10)
    assert good.current() == pytest.approx((0.010, 0.08))
    assert bad.current() == pytest.approx((0.004, 0.02))
    assert {r.env_id for r in good.history} == {0}
    assert {r.env_id for r in bad.history} == {1}


def test_windows_do_not_overlap():
    cur = both(window=10)
    feed(cur, 10, 0)  # window 1: 1.0 -> harder
    feed(cur, 5, 5)  # window 2 alone: 0.5 -> easier (a sliding window over 20 would be 0.75)
    assert [r.change for r in cur.history] == [1, -1]
    assert [r.episode for r in cur.history] == [10, 20]


def test_state_dict_round_trip_mid_window():
    original = both(env_id=3, window=10, adapt=["pos", "ori"], max_ori=0.2)
    outcomes = [i % 3 != 0 for i in range(37)]  # 3 windows and 7 episodes into the 4th
    for o in outcomes:
        original.update(o)
    saved = json.loads(json.dumps(original.state_dict()))  # plain values, as a checkpoint has
    restored = both(env_id=3, window=10, max_ori=0.2)
    restored.load_state_dict(saved)
    assert restored.current() == original.current()
    assert restored.history == original.history
    # Three more successes finish the open window in both; 7/10 only if the counts carried over.
    more = [True, True, True] + [True] * 20 + [False] * 30
    for o in more:
        original.update(o)
        restored.update(o)
        assert restored.current() == original.current()
    assert restored.history_rows() == original.history_rows()
    assert restored.state_dict() == original.state_dict()
    assert original.history[3].episode == 40


def test_state_dict_is_not_shared_with_the_instance():
    cur = both(window=1)
    cur.update(True)
    d = cur.state_dict()
    d["history"][0]["pos_std"] = 99.0
    d["levels"][0] = 99
    assert cur.history[0].pos_std == 0.008
    assert cur.current() == (0.008, 0.06)


def test_load_state_dict_rejects_other_settings_kind_or_env():
    cur = both(env_id=0, window=10)
    cur.update(True)
    with pytest.raises(ConfigError) as info:
        both(env_id=0, window=15).load_state_dict(cur.state_dict())
    assert info.value.key == "curriculum.window"
    with pytest.raises(ValueError, match="env_id"):
        both(env_id=1, window=10).load_state_dict(cur.state_dict())
    with pytest.raises(ValueError, match="adaptive"):
        FixedCurriculum(0.015, 0.1, window=10).load_state_dict(cur.state_dict())


def test_history_rows_are_a_table():
    cur = both(env_id=2, window=4)
    feed(cur, 4, 0)
    feed(cur, 3, 1)  # 0.75 > 0.7
    feed(cur, 1, 3)
    rows = cur.history_rows()
    assert [tuple(r) for r in rows] == [HISTORY_COLUMNS] * 3
    assert rows[0] == {
        "env_id": 2,
        "episode": 4,
        "success_rate": 1.0,
        "pos_std": 0.008,
        "ori_std": 0.06,
        "change": 1,
    }
    assert [(r["episode"], r["success_rate"], r["change"]) for r in rows[1:]] == [
        (8, 0.75, 1),
        (12, 0.25, -1),
    ]
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame(rows)
    assert list(frame.columns) == list(HISTORY_COLUMNS)
    assert frame["pos_std"].tolist() == pytest.approx([0.008, 0.009, 0.008])


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"window": 0}, "curriculum.window"),
        ({"window": 2.5}, "curriculum.window"),
        ({"lower": -0.1}, "curriculum.lower"),
        ({"upper": 1.5}, "curriculum.upper"),
        ({"lower": 0.7, "upper": 0.6}, "curriculum.lower"),
        ({"lower": 0.6, "upper": 0.6}, "curriculum.lower"),
        ({"adapt": ["pos", "tilt"]}, "curriculum.adapt"),
        ({"adapt": ["ori", "ori"]}, "curriculum.adapt"),
        ({"adapt": "ori"}, "curriculum.adapt"),
        ({"max_pos": -0.01}, "curriculum.max_pos"),
        ({"max_ori": 0.01}, "curriculum.max_ori"),  # below the initial 0.05 rad
        ({"max_ori": float("nan")}, "curriculum.max_ori"),
        ({"initial": (-0.001, 0.05)}, "uncertainty.initial.pos"),
        ({"increment": (0.001, float("inf"))}, "uncertainty.increment.ori"),
    ],
)
def test_bad_arguments_fail_naming_the_config_key(kwargs, key):
    args = {**BOTH, **kwargs}
    with pytest.raises(ConfigError) as info:
        AdaptiveCurriculum(**args)
    assert info.value.key == key
    assert key in str(info.value)


def test_fixed_curriculum_never_changes():
    cur = FixedCurriculum(0.015, 0.1, env_id=5, window=10)
    for i in range(100):
        cur.update(i % 2 == 0)
        assert cur.current() == (0.015, 0.1)
    feed(cur, 0, 10)
    feed(cur, 10, 0)
    assert [r.change for r in cur.history] == [0] * 12
    assert cur.history[-2].success_rate == 0.0
    assert all((r.pos_std, r.ori_std) == (0.015, 0.1) for r in cur.history)
    restored = FixedCurriculum(0.015, 0.1, env_id=5, window=10)
    restored.load_state_dict(cur.state_dict())
    assert restored.history == cur.history
    with pytest.raises(ConfigError) as info:
        FixedCurriculum(-1.0, 0.1, key="uncertainty.initial")
    assert info.value.key == "uncertainty.initial.pos"


# --- config --------------------------------------------------------------------------------


def _yaml(name: str):
    node = OmegaConf.load(CONF_DIR / "curriculum" / f"{name}.yaml")
    assert list(node.pop("defaults")) == ["curriculum_schema"]
    return OmegaConf.merge(OmegaConf.structured(CurriculumConfig), node)


def test_yaml_files_match_the_schema():
    adaptive, fixed = _yaml("adaptive"), _yaml("fixed")
    assert OmegaConf.to_container(adaptive) == {
        "name": "adaptive",
        "window": 10,
        "lower": 0.6,
        "upper": 0.7,
        "adapt": ["pos", "ori"],
        "max_pos": None,
        "max_ori": None,
        "level": "eval",
    }
    assert (fixed.name, fixed.level) == ("fixed", "eval")


def test_schema_rejects_unknown_keys_and_bad_types():
    with pytest.raises(Exception, match="windwo"):
        OmegaConf.merge(OmegaConf.structured(CurriculumConfig), {"windwo": 3})
    with pytest.raises(Exception, match="window"):
        OmegaConf.merge(OmegaConf.structured(CurriculumConfig), {"window": "ten"})


def _uncertainty(name: str):
    node = OmegaConf.load(CONF_DIR / "uncertainty" / f"{name}.yaml")
    node.pop("defaults")
    return OmegaConf.merge(OmegaConf.structured(UncertaintyConfig), node)


def test_make_curriculum_from_config_groups():
    both_u = _uncertainty("both")
    cur = make_curriculum(_yaml("adaptive"), both_u, env_id=4)
    assert isinstance(cur, AdaptiveCurriculum)
    assert (cur.env_id, cur.window, cur.current()) == (4, 10, (0.007, 0.05))
    feed(cur, 10, 0)
    assert cur.current() == (0.008, 0.06)
    fixed = make_curriculum(_yaml("fixed"), both_u, env_id=4)
    assert isinstance(fixed, FixedCurriculum)
    assert fixed.current() == (0.015, 0.1)  # Table I, "Both Unc. types", evaluation
    orientation = make_curriculum(_yaml("fixed"), _uncertainty("orientation"), env_id=0)
    assert orientation.current() == (0.0, 0.15)
    # Plain dataclasses work too.
    plain = make_curriculum(CurriculumConfig(adapt=["ori"]), UncertaintyConfig(), env_id=0)
    assert plain.current() == (0.0, 0.0)


def test_make_curriculum_names_bad_keys():
    u = _uncertainty("both")
    cfg = _yaml("adaptive")
    cfg.name = "linear"
    with pytest.raises(ConfigError, match=r"curriculum\.name"):
        make_curriculum(cfg, u, env_id=0)
    cfg = _yaml("fixed")
    cfg.level = "hard"
    with pytest.raises(ConfigError, match=r"curriculum\.level"):
        make_curriculum(cfg, u, env_id=0)
    cfg = _yaml("adaptive")
    cfg.adapt = ["pos", "yaw"]
    with pytest.raises(ConfigError, match=r"curriculum\.adapt"):
        make_curriculum(cfg, u, env_id=0)


@pytest.mark.parametrize("name", ["adaptive", "fixed"])
def test_the_group_composes_with_hydra(name):
    register(ConfigStore.instance())
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(overrides=[f"+curriculum={name}", "+uncertainty=both"])
        with pytest.raises(ConfigCompositionException, match="windwo"):
            compose(overrides=[f"+curriculum={name}", "curriculum.windwo=3"])
    assert cfg.curriculum.name == name
    cur = make_curriculum(cfg.curriculum, cfg.uncertainty, env_id=1)
    assert cur.current() == {"adaptive": (0.007, 0.05), "fixed": (0.015, 0.1)}[name]
