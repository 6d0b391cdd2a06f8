"""python -m rfl.run at scale=smoke: determinism, resume after SIGKILL, faults, records."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import torch

from rfl.config import compose_config
from rfl.learn.trainer import METRICS_COLUMNS
from rfl.run import train

REPO = Path(__file__).resolve().parents[2]
DETERMINISTIC = [c for c in METRICS_COLUMNS if c != "wall_s"]  # all but the wall clock


def _metrics(path: Path) -> pd.DataFrame:
    return pd.read_csv(path / "metrics.csv")[DETERMINISTIC]


def _learner(path: Path) -> pd.DataFrame:
    return pd.read_csv(path / "learner.csv")


def _cfg(*overrides):
    return compose_config(["residual=hybrid", "uncertainty=both", "scale=smoke", *overrides])


@pytest.mark.slow
def test_same_seed_same_metrics_other_seed_differs(tmp_path):
    train(_cfg("seed=1"), tmp_path / "a", progress=False)
    train(_cfg("seed=1"), tmp_path / "b", progress=False)
    train(_cfg("seed=2"), tmp_path / "c", progress=False)
    a, b, c = (_metrics(tmp_path / x) for x in "abc")
    pd.testing.assert_frame_equal(a, b)  # every column but wall_s
    pd.testing.assert_frame_equal(_learner(tmp_path / "a"), _learner(tmp_path / "b"))
    assert not a.drop(columns=["seed", "run_id"]).equals(c.drop(columns=["seed", "run_id"]))
    # The records of a run.
    run = tmp_path / "a"
    for name in (
        "config.yaml",
        "provenance.json",
        "metrics.csv",
        "curriculum.csv",
        "learner.csv",
        "checkpoint.pt",
        "policy.pt",
        "DONE",
    ):
        assert (run / name).exists(), name
    learner = _learner(run)
    assert list(learner["update"]) == list(range(1, len(learner) + 1)) and len(learner) >= 2
    assert learner["actor_frozen"].iloc[0] and not learner["actor_frozen"].iloc[-1]
    assert learner[["approx_kl", "clip_fraction", "std"]].notna().all().all()
    lr = learner["lr"]  # algo.lr_schedule=linear, the default
    assert lr.iloc[0] == pytest.approx(3e-4) and lr.is_monotonic_decreasing
    provenance = json.loads((run / "provenance.json").read_text())
    assert provenance["seed"] == 1 and "torch" in provenance["packages"]
    assert set(provenance) >= {"git_commit", "git_dirty", "threads", "platform", "cpu"}
    # The first evaluation point is the controller alone at training episode 0.
    first = a[a["split"] == "eval"].iloc[0]
    assert first["episode"] == 0 and first["learning_steps"] == 0


@pytest.mark.slow
def test_a_finished_run_is_skipped(tmp_path):
    train(_cfg(), tmp_path / "r", progress=False)
    stamp = (tmp_path / "r" / "metrics.csv").stat().st_mtime_ns
    train(_cfg(), tmp_path / "r", progress=False)
    assert (tmp_path / "r" / "metrics.csv").stat().st_mtime_ns == stamp


@pytest.mark.slow
def test_the_completion_marker_comes_last_so_a_run_stopped_before_it_is_finished_on_relaunch(
    tmp_path, monkeypatch
):
    import rfl.run

    def stopped_while_drawing(run_dir, title):
        raise KeyboardInterrupt("SIGTERM while drawing the learning curve")

    run = tmp_path / "r"
    monkeypatch.setattr(rfl.run, "plot_run", stopped_while_drawing)
    with pytest.raises(KeyboardInterrupt):
        train(_cfg(), run, progress=False)
    assert (run / "checkpoint.pt").exists() and not (run / "DONE").exists()
    before, learner = _metrics(run), _learner(run)
    monkeypatch.undo()
    train(_cfg(), run, progress=False)  # resumes from the final checkpoint: nothing to train
    assert (run / "DONE").exists() and (run / "learning_curve.png").exists()
    pd.testing.assert_frame_equal(_metrics(run), before)
    pd.testing.assert_frame_equal(_learner(run), learner)


@pytest.mark.slow
def test_a_run_killed_after_its_first_checkpoint_resumes_to_the_same_metrics(tmp_path):
    # With the linear schedule, whose learning rate the resumed run must derive from its
    # counters.
    reference = tmp_path / "reference"
    train(_cfg("scale.train_episodes=12", "algo.lr_schedule=linear"), reference, progress=False)
    killed = tmp_path / "killed"
    command = [
        sys.executable,
        "-m",
        "rfl.run",
        "residual=hybrid",
        "uncertainty=both",
        "scale=smoke",
        "scale.train_episodes=12",
        "algo.lr_schedule=linear",
        f"hydra.run.dir={killed}",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        command,
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    checkpoint, metrics = killed / "checkpoint.pt", killed / "metrics.csv"
    # Wait for the checkpoint after the first training evaluation (the second one). The
    # checkpoint is written first and the tables after it, so metrics.csv can lag a moment.
    while time.time() < deadline and proc.poll() is None:
        if checkpoint.exists() and metrics.exists() and len(pd.read_csv(metrics)) >= 3:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / "DONE").exists()
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "resuming" in done.stderr
    provenance = json.loads((killed / "provenance.json").read_text())
    assert [start["seed"] for start in provenance["earlier_starts"]] == [0]
    assert "earlier_starts" not in provenance["earlier_starts"][0]
    pd.testing.assert_frame_equal(_metrics(killed), _metrics(reference))
    pd.testing.assert_frame_equal(_learner(killed), _learner(reference))
    pd.testing.assert_frame_equal(
        pd.read_csv(killed / "curriculum.csv"), pd.read_csv(reference / "curriculum.csv")
    )
    # The normalisation statistics (observations in the model, returns in the trainer)
    # resumed bit for bit, and the final policy file holds the same weights.
    resumed, straight = (
        torch.load(d / "checkpoint.pt", weights_only=True) for d in (killed, reference)
    )
    for key, value in straight["model"].items():
        assert torch.equal(resumed["model"][key], value), key
    for key, value in straight["return_norm"].items():
        assert torch.equal(resumed["return_norm"][key], value), key
    assert float(straight["model"]["obs_norm.count"]) > 1.0
    policy = torch.load(killed / "policy.pt", weights_only=True)["model"]
    assert all(torch.equal(policy[k], v) for k, v in straight["model"].items())
    lr = _learner(reference)["lr"]
    assert lr.iloc[0] == pytest.approx(3e-4) and lr.is_monotonic_decreasing and lr.iloc[-1] < 3e-4
    episodes = _metrics(killed).query("split == 'eval'")["episode"]
    assert episodes.is_unique  # no evaluation point lost or duplicated


@pytest.mark.slow
def test_injected_faults_end_their_episode_as_failures_and_training_goes_on(tmp_path):
    cfg = _cfg(
        "inject_faults.nan_action_episodes=[0]",
        "inject_faults.divergence_episodes=[3]",
        "uncertainty=none",
    )
    metrics = train(cfg, tmp_path / "f", progress=False)
    train_rows = metrics[metrics["split"] == "train"]
    assert train_rows["faults"].sum() == 2
    assert metrics["episode"].max() == 8  # it went on to the end
    first = train_rows.iloc[0]
    assert first["success_rate"] < 1.0  # the faulted episode counts as a failure


def test_residual_none_cannot_be_trained(tmp_path):
    from rfl.errors import ConfigError

    with pytest.raises(ConfigError, match="residual"):
        train(compose_config(["residual=none"]), tmp_path / "n", progress=False)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("scale.train_episodes=0", "scale.train_episodes"),
        ("algo.gamma=1.5", "algo.gamma"),
        ("observation.name=lidar", "observation.name"),
        ("observation.pos_scale_m=0", "observation.pos_scale_m"),
        ("model.hidden=0", "model.hidden"),
    ],
)
def test_bad_learning_config_names_the_key(override, key):
    from rfl.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        compose_config([override])
    assert info.value.key == key


@pytest.mark.slow
def test_two_worker_processes_give_the_same_metrics_as_one(tmp_path):
    train(_cfg("scale.workers=1"), tmp_path / "one", progress=False)
    train(_cfg("scale.workers=2"), tmp_path / "two", progress=False)
    # Identical, config hash included: the number of workers is not part of it.
    pd.testing.assert_frame_equal(_metrics(tmp_path / "one"), _metrics(tmp_path / "two"))


def test_checkpoints_come_every_checkpoint_every_episodes_besides_evaluations():
    from rfl.learn.trainer import CHECKPOINT_EVERY, Trainer

    due = [Trainer._checkpoint_due(e, e + 4) for e in range(0, 3 * CHECKPOINT_EVERY, 4)]
    assert sum(due) == 3  # one per CHECKPOINT_EVERY training episodes, 4 per round
    assert not Trainer._checkpoint_due(4, 8)
