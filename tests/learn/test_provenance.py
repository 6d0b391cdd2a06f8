"""The config hash: what identifies a run's condition across seeds and code changes."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from rfl.config import compose_config
from rfl.learn.provenance import NEUTRAL_ADDED_KEYS, config_hash


def _without(cfg, group: str, key: str):
    container = OmegaConf.to_container(cfg, resolve=True)
    del container[group][key]
    return OmegaConf.create(container)


def test_a_key_added_at_its_neutral_value_keeps_the_hash_of_configs_recorded_before_it():
    cfg = compose_config(["residual=hybrid"])
    for group, key in NEUTRAL_ADDED_KEYS:
        assert cfg[group][key] == NEUTRAL_ADDED_KEYS[(group, key)]
        assert config_hash(cfg) == config_hash(_without(cfg, group, key))


@pytest.mark.parametrize(
    "override",
    ["observation.pos_scale_m=0.01", "model.privileged_critic=true", "algo.lr_schedule=linear"],
)
def test_a_key_added_at_another_value_changes_the_hash(override):
    plain = compose_config(["residual=hybrid"])
    changed = compose_config(["residual=hybrid", override])
    assert config_hash(plain) != config_hash(changed)


def test_the_seed_does_not_change_the_hash_and_a_learning_value_does():
    base = config_hash(compose_config(["seed=0"]))
    assert config_hash(compose_config(["seed=7"])) == base
    assert config_hash(compose_config(["seed=0", "algo.lr=0.001"])) != base
