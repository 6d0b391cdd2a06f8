"""Provenance: the config hash that identifies a run's condition, and what a run records."""

from __future__ import annotations

import json

import pytest
import torch
from omegaconf import OmegaConf

from rfl.config import compose_config
from rfl.cores import TORCH_THREADS
from rfl.learn.provenance import (
    NEUTRAL_ADDED_KEYS,
    config_hash,
    provenance,
    with_earlier_starts,
)


def _without(cfg, group: str, key: str):
    container = OmegaConf.to_container(cfg, resolve=True)
    del container[group][key]
    return OmegaConf.create(container)


def test_a_key_added_at_its_neutral_value_keeps_the_hash_of_configs_recorded_before_it():
    # The neutral values: the code before each key existed (some are no longer the default).
    neutral = [f"{group}.{key}={value}" for (group, key), value in NEUTRAL_ADDED_KEYS.items()]
    cfg = compose_config(["residual=hybrid", *neutral])
    for group, key in NEUTRAL_ADDED_KEYS:
        assert cfg[group][key] == NEUTRAL_ADDED_KEYS[(group, key)]
        assert config_hash(cfg) == config_hash(_without(cfg, group, key))


@pytest.mark.parametrize(
    "override",
    [
        "observation.pos_scale_m=0.01",
        "model.privileged_critic=true",
        "algo.lr_schedule=constant",
        "model.noise_hold_steps=10",
        "algo.normalize_observations=false",
        "algo.normalize_returns=false",
        "algo.clip_value_loss=false",
    ],
)
def test_a_key_added_at_another_value_changes_the_hash(override):
    plain = compose_config(["residual=hybrid"])  # defaults: linear, normalisation on
    changed = compose_config(["residual=hybrid", override])
    assert config_hash(plain) != config_hash(changed)


def test_the_seed_does_not_change_the_hash_and_a_learning_value_does():
    base = config_hash(compose_config(["seed=0"]))
    assert config_hash(compose_config(["seed=7"])) == base
    assert config_hash(compose_config(["seed=0", "algo.lr=0.001"])) != base


def test_changed_paths_reads_porcelain_z_output_with_renames_and_spaces():
    from rfl.learn.provenance import changed_paths

    porcelain = " M results/a b.csv\0M  rfl/x.py\0R  new.py\0old.py\0?? ignored\0"
    assert changed_paths(porcelain) == ["results/a b.csv", "rfl/x.py", "new.py", "ignored"]
    assert changed_paths("") == []


@pytest.mark.parametrize(
    ("porcelain", "dirty"),
    [
        # Hydra rewrites a committed sweep's multirun.yaml as the sweep starts.
        (" M results/sweeps/quick/fig5_contact/multirun.yaml\0", False),
        (" M results/sweeps/quick/fig5_contact/multirun.yaml\0 M rfl/learn/ppo.py\0", True),
        (" M experiments/quick_learning.py\0", True),
        ("", False),
    ],
)
def test_only_changes_outside_the_outputs_make_a_run_dirty(monkeypatch, porcelain, dirty):
    import rfl.learn.provenance as prov

    real_git = prov._git
    monkeypatch.setattr(
        prov,
        "_git",
        lambda *args, strip=True: porcelain if args[0] == "status" else real_git(*args),
    )
    record = prov.provenance(compose_config(["seed=3"]))
    assert record["git_dirty"] is dirty
    assert record["git_changed_paths"] == prov.changed_paths(porcelain)


def test_provenance_records_the_runs_torch_threads_not_the_launchers():
    launcher = torch.get_num_threads()
    torch.set_num_threads(TORCH_THREADS + 1)
    try:
        record = provenance(compose_config(["residual=hybrid"]))
    finally:
        torch.set_num_threads(launcher)
    assert record["threads"]["torch"] == TORCH_THREADS


def test_a_resumed_run_keeps_every_earlier_start_oldest_first(tmp_path):
    path = tmp_path / "provenance.json"
    assert with_earlier_starts({"git_commit": "a"}, path) == {"git_commit": "a"}
    path.write_text(json.dumps({"git_commit": "a"}))
    second = with_earlier_starts({"git_commit": "b"}, path)
    path.write_text(json.dumps(second))
    third = with_earlier_starts({"git_commit": "c"}, path)
    assert third["git_commit"] == "c"
    assert third["earlier_starts"] == [{"git_commit": "a"}, {"git_commit": "b"}]


def test_an_unreadable_earlier_record_is_listed_as_such(tmp_path):
    path = tmp_path / "provenance.json"
    path.write_text('{"git_commit": "a"')  # cut short
    (entry,) = with_earlier_starts({"git_commit": "b"}, path)["earlier_starts"]
    assert set(entry) == {"unreadable"}
