"""Bad config fails before any simulation, with a message naming the key."""

from __future__ import annotations

import pytest
from hydra.errors import ConfigCompositionException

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

    from rfl.config import reference_markdown

    committed = (Path(__file__).resolve().parents[1] / "docs" / "config.md").read_text()
    assert committed == reference_markdown(), "regenerate: python -m rfl.config > docs/config.md"
