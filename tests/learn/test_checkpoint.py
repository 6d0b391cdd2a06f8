"""Checkpoints: weights-only loading, two generations, corrupt files, a full disk."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from rfl.config import compose_config
from rfl.errors import ConfigError
from rfl.learn.checkpoint import (
    CheckpointError,
    load_checkpoint,
    previous_path,
    save_checkpoint,
)
from rfl.learn.rollout import EpisodeData, EpisodeJob, episode_from_state, episode_to_state


class _Exploit:
    """A pickle that runs a shell command when loaded by an unrestricted unpickler."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _malicious(path: Path, marker: Path) -> None:
    torch.save({"config_hash": "x", "model": _Exploit(marker)}, path)


def test_a_malicious_checkpoint_runs_nothing_and_says_why(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "checkpoint.pt"
    _malicious(path, marker)
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt"):
        load_checkpoint(path)
    assert not marker.exists()


@pytest.mark.slow
def test_a_malicious_policy_file_is_refused_by_policy_checkpoint(tmp_path):
    from rfl.policies import CheckpointPolicy
    from rfl.sim import build_env

    marker = tmp_path / "pwned"
    run = tmp_path / "run"
    run.mkdir()
    _malicious(run / "policy.pt", marker)
    cfg = compose_config(["residual=hybrid"])
    env = build_env(cfg)
    with pytest.raises(ConfigError, match=r"policy\.path"):
        CheckpointPolicy(cfg, str(run), env)
    assert not marker.exists()


def test_the_previous_generation_is_kept_and_used_when_the_latest_is_corrupt(tmp_path, capsys):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint({"step": torch.tensor(1)}, path)
    save_checkpoint({"step": torch.tensor(2)}, path)
    assert int(load_checkpoint(path)["step"]) == 2
    assert int(torch.load(previous_path(path), weights_only=True)["step"]) == 1
    path.write_bytes(path.read_bytes()[:50])  # truncated
    assert int(load_checkpoint(path)["step"]) == 1
    assert "warning: unreadable checkpoint" in capsys.readouterr().err
    path.write_bytes(b"")  # zero bytes
    assert int(load_checkpoint(path)["step"]) == 1


def test_no_usable_checkpoint_is_one_line_naming_the_files(tmp_path):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(b"")
    previous_path(path).write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError) as raised:
        load_checkpoint(path)
    message = str(raised.value)
    assert "\n" not in message and "checkpoint.pt" in message and "checkpoint.prev.pt" in message
    assert "start the run again" in message
    assert load_checkpoint(tmp_path / "none.pt") is None


def test_a_checkpoint_without_the_keys_a_resume_needs_is_not_used(tmp_path):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint({"model": {}}, path)
    with pytest.raises(CheckpointError, match="lacks counters"):
        load_checkpoint(path, required=("model", "counters"))


@pytest.mark.parametrize(
    "error",
    [
        OSError(errno.ENOSPC, "No space left on device"),
        RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 64 vs 0"),
    ],
    ids=["ENOSPC", "torch-zip-writer"],
)
def test_a_full_disk_says_so_and_keeps_the_checkpoints_there(tmp_path, monkeypatch, error):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint({"step": torch.tensor(1)}, path)

    def full(obj, f, *args, **kwargs):
        Path(f).write_bytes(b"partial")
        raise error

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(CheckpointError, match="disk full"):
        save_checkpoint({"step": torch.tensor(2)}, path)
    monkeypatch.undo()
    assert int(load_checkpoint(path)["step"]) == 1
    assert not list(tmp_path.glob(".*.tmp"))


def test_episode_data_round_trips_through_a_weights_only_checkpoint(tmp_path):
    episode = EpisodeData(
        job=EpisodeJob("train", 3, 7, 0.01, 0.05, inject="nan_action"),
        obs=np.arange(24, dtype=np.float32).reshape(2, 12),
        pixels=None,
        actions=np.ones((2, 7), np.float32),
        log_probs=np.array([-1.0, -2.0], np.float32),
        values=np.array([0.5, 0.25], np.float32),
        rewards=np.array([0.0, 10.0], np.float32),
        final_value=0.0,
        terminated=True,
        truncated=False,
        success=True,
        fault="",
        policy_steps=2,
        physics_steps=6000,
    )
    path = tmp_path / "c.pt"
    save_checkpoint({"pending": [episode_to_state(episode)]}, path)
    back = episode_from_state(load_checkpoint(path)["pending"][0])
    assert back.job == episode.job
    for name in ("obs", "actions", "log_probs", "values", "rewards"):
        np.testing.assert_array_equal(getattr(back, name), getattr(episode, name))
        assert getattr(back, name).dtype == getattr(episode, name).dtype
    assert (back.success, back.policy_steps, back.physics_steps) == (True, 2, 6000)


@pytest.mark.slow
def test_rfl_run_with_no_usable_checkpoint_exits_1_with_one_line(tmp_path):
    import subprocess
    import sys

    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"")  # e.g. a disk that filled as it was written
    done = subprocess.run(
        [sys.executable, "-m", "rfl.run", "residual=hybrid", f"hydra.run.dir={run}"],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "egl"},
        timeout=300,
    )
    assert done.returncode == 1, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "checkpoint.pt" in errors[0] and "start the run again" in errors[0]


@pytest.mark.slow
def test_a_bare_policy_file_of_another_mode_is_a_config_error_naming_the_path(tmp_path):
    from rfl.learn.rollout import make_model
    from rfl.policies import CheckpointPolicy
    from rfl.sim import build_env

    run = tmp_path / "bare"  # no config.yaml beside it: the evaluation's config is assumed
    run.mkdir()
    effort = make_model(compose_config(["residual=effort"]), 7)
    save_checkpoint({"model": effort.state_dict()}, run / "policy.pt", keep_previous=False)
    cfg = compose_config(["residual=hybrid"])
    with pytest.raises(ConfigError, match="another model than this config builds"):
        CheckpointPolicy(cfg, str(run), build_env(cfg))


@pytest.mark.slow
def test_progress_lines_name_the_episodes_of_metrics_csv(tmp_path, capsys):
    import re

    from rfl.run import train

    metrics = train(compose_config(["residual=hybrid"]), tmp_path / "r", progress=True)
    printed = [int(n) for n in re.findall(r"eval after (\d+)/\d+", capsys.readouterr().err)]
    assert printed == list(metrics.query("split == 'eval'")["episode"])
