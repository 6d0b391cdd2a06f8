"""``python -m rfl.run`` as a new user meets it: config errors, the help page, a run's
identity (seed included), the lock before any write, read-only directories, presets that
only render, and what a relaunch says."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from rfl.config import compose_config
from rfl.errors import ConfigError, RunDirError
from rfl.learn.provenance import config_hash
from rfl.learn.runlock import RunDirReadOnlyError, RunInUseError, run_lock
from rfl.run import train
from rfl.sweep.supersede import supersede_stale_run

REPO = Path(__file__).resolve().parents[2]
# A run of a few seconds: one training episode, one evaluation episode a point.
TINY = [
    "residual=hybrid",
    "scale=smoke",
    "scale.train_episodes=2",
    "scale.eval_interval=2",
    "scale.eval_episodes=1",
    "scale.zero_shot_episodes=1",
    "scale.final_eval_episodes=1",
    "scale.n_train_envs=1",
    "scale.n_eval_envs=1",
    "scale.critic_warmup_episodes=0",
    "scale.episodes_per_update=1",
]
RECORDS = ("overrides.yaml", ".hydra", "config.yaml", "provenance.json", "metrics.csv", "run.log")


def rfl(*args: str, cwd: Path = REPO, module: str = "rfl.run") -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(REPO)}
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished seed-0 run of TINY (read it; copy it to change it)."""
    run = tmp_path_factory.mktemp("finished") / "seed0"
    train(compose_config(TINY), run, progress=False, overrides=TINY)
    return run


def copy_run(run: Path, to: Path) -> Path:
    shutil.copytree(run, to)
    return to


def snapshot(run: Path) -> dict[str, bytes]:
    """Every file of ``run`` but the lock (which names its last holder)."""
    return {
        str(p.relative_to(run)): p.read_bytes()
        for p in sorted(run.rglob("*"))
        if p.is_file() and p.name != ".lock"
    }


# ---- config errors: exit 2, one line naming the key, no traceback ------------------------


@pytest.mark.parametrize(
    ("module", "override", "line"),
    [
        (
            "rfl.run",
            "residual=hybird",
            "error: config key 'residual': no option 'hybird'; options: effort, "
            "effort_preinsert, hybrid, joint_feedback, joint_feedback_preinsert, none, "
            "pose_feedback, scratch, wrench",
        ),
        (
            "rfl.run",
            "residual=residual_schema",
            "error: config key 'residual': 'residual_schema' is the group's schema, not an "
            "option; options: effort, effort_preinsert, hybrid, joint_feedback, "
            "joint_feedback_preinsert, none, pose_feedback, scratch, wrench",
        ),
        ("rfl.run", "seed=-1", "error: config key 'seed': must be in [0, 4294967295], got -1"),
        (
            "rfl.run",
            "residual.states=[]",
            "error: config key 'residual.states': the policy must act in at least one state",
        ),
        ("rfl.run", "seed=abc", "error: config key 'seed': Value 'abc' of type 'str' could"),
        ("rfl.run", "residual.scales=[1]", "error: config key 'residual.scales': Key 'scales'"),
        ("rfl.run", "scale.n_train_envs=3", "error: config key 'scale.n_train_envs': must divide"),
        ("rfl.run", "residual=none", "error: config key 'residual': residual=none is the"),
        (
            "rfl.evaluate",
            "residual=hybird",
            "error: config key 'residual': no option 'hybird'; options: effort, effort_preinsert,",
        ),
        ("rfl.evaluate", "episodes=0", "error: config key 'episodes': must be >= 1, got 0"),
        (
            "rfl.evaluate",
            "video_episodes=0",
            "error: config key 'video_episodes': must be in [1, episodes=50], got 0",
        ),
        ("rfl.evaluate", "policy=policy_schema", "error: config key 'policy': 'policy_schema'"),
    ],
)
def test_a_config_error_exits_2_with_one_line_naming_the_key(tmp_path, module, override, line):
    run = tmp_path / "run"
    extra = ["video=true"] if "video" in override else []
    done = rfl(override, *extra, f"hydra.run.dir={run}", module=module)
    output = done.stdout + done.stderr
    assert done.returncode == 2, output
    assert "Traceback" not in output
    lines = [text for text in done.stderr.splitlines() if text.strip()]
    assert len(lines) == 1 and lines[0].startswith(line), output
    # Failed before any record (and any simulation); rfl.evaluate's folder is its own.
    for name in RECORDS if module == "rfl.run" else ("config.yaml", "episodes.csv"):
        assert not (run / name).exists(), name


def test_help_starts_with_the_projects_page_then_hydras():
    done = rfl("--help")
    assert done.returncode == 0, done.stderr
    page, _, hydra_part = done.stdout.partition("-------- Hydra's help --------")
    first = page.splitlines()[0]
    assert first.startswith("python -m rfl.run: train a residual policy")
    for text in (" -m ", "experiment=", "experiment=table1", "results/runs/", "results/sweeps/"):
        assert text in page, text
    for group in ("residual", "uncertainty", "scale", "controller", "experiment", "variant"):
        assert f"\n  {group} " in page, group
    assert "hybrid*" in page and "fig5_contact" in page and "smoke*" in page
    assert "== Config ==" in hydra_part and "seed: 0" in hydra_part
    assert "_schema" not in done.stdout  # schemas are not offered as options


# ---- a run's identity: the config hash and the seed ----------------------------------------


def test_a_directory_of_another_seed_is_refused_naming_both_seeds(finished, tmp_path):
    run = copy_run(finished, tmp_path / "copy")
    before = snapshot(run)
    with pytest.raises(ConfigError) as info:
        train(compose_config([*TINY, "seed=1"]), run, progress=False)
    assert info.value.key == "seed"
    assert "holds the run of seed 0, not seed 1" in str(info.value)
    assert snapshot(run) == before  # nothing read as seed 1's, nothing mixed
    # Half finished (no DONE, a checkpoint of seed 0): refused too, not resumed.
    (run / "DONE").unlink()
    before = snapshot(run)
    with pytest.raises(ConfigError, match="seed 0, not seed 1"):
        train(compose_config([*TINY, "seed=1"]), run, progress=False)
    assert snapshot(run) == before
    # A marker written before the seed was part of it: the provenance names the seed.
    (run / "DONE").write_text(config_hash(compose_config(TINY)) + "\n")
    with pytest.raises(ConfigError, match="seed 0, not seed 1"):
        train(compose_config([*TINY, "seed=1"]), run, progress=False)
    assert not train(compose_config(TINY), run, progress=False).empty  # seed 0 still skips


def test_a_seed_1_run_from_the_command_line_in_a_seed_0_directory_exits_2(finished, tmp_path):
    run = copy_run(finished, tmp_path / "copy")
    done = rfl(*TINY, "seed=1", f"hydra.run.dir={run}")
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().startswith("error: config key 'seed': ")
    assert "holds the run of seed 0, not seed 1" in done.stderr
    assert set(pd.read_csv(run / "metrics.csv")["seed"]) == {0}


def test_a_relaunched_finished_run_says_it_skipped_and_writes_nothing(finished, tmp_path):
    run = copy_run(finished, tmp_path / "copy")
    before = snapshot(run)
    done = rfl(*TINY, f"hydra.run.dir={run}")
    assert done.returncode == 0, done.stderr
    assert "wrote" not in done.stdout + done.stderr
    assert f"{run} is complete; skipping" in done.stderr
    assert "metrics.csv unchanged" in done.stderr
    assert snapshot(run) == before


def test_a_changed_config_moves_the_old_run_aside_naming_the_changed_key(finished, tmp_path):
    run = copy_run(finished, tmp_path / "runs" / "seed0")
    old_hash = config_hash(compose_config(TINY))
    moved, changes = supersede_stale_run(run, "another", compose_config([*TINY, "algo.lr=0.001"]))
    assert moved == run.parent / ".superseded" / f"seed0-{old_hash}"
    assert changes == "algo.lr 0.0003 -> 0.001"
    assert (moved / "metrics.csv").is_file() and (moved / ".hydra").is_dir()
    assert sorted(p.name for p in run.iterdir()) == [".lock"]


# ---- the lock before any write -------------------------------------------------------------


def test_a_second_process_is_refused_before_it_writes_anything(finished, tmp_path):
    run = copy_run(finished, tmp_path / "copy")
    (run / "DONE").unlink()  # the first process is still running
    before = snapshot(run)
    with run_lock(run):
        done = rfl(*TINY, "residual=effort", f"hydra.run.dir={run}")
    assert done.returncode == 1, done.stderr
    assert "is in use by another process" in done.stderr and "Traceback" not in done.stderr
    assert snapshot(run) == before  # overrides.yaml and .hydra/ still describe the running command
    assert "residual=hybrid" in (run / "overrides.yaml").read_text()
    assert not (run / "run.log").exists()


def test_the_records_are_written_once_the_lock_is_held(finished):
    overrides = (finished / "overrides.yaml").read_text()
    assert overrides == (finished / ".hydra" / "overrides.yaml").read_text()
    assert "scale.train_episodes=2" in overrides
    assert (finished / ".hydra" / "config.yaml").is_file()


# ---- read-only run directories ---------------------------------------------------------------


def _read_only_open(real_open):
    def fake(path, flags, *args):
        if str(path).endswith("/.lock"):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *args)

    return fake


def test_a_read_only_finished_run_is_skipped_and_an_unfinished_one_named(
    finished, tmp_path, monkeypatch
):
    import rfl.learn.runlock as runlock

    monkeypatch.setattr(runlock.os, "open", _read_only_open(os.open))
    metrics = train(compose_config(TINY), finished, progress=False)
    assert metrics.attrs["skipped"] and set(metrics["seed"]) == {0}
    run = copy_run(finished, tmp_path / "copy")
    (run / "DONE").unlink()
    with pytest.raises(RunDirReadOnlyError) as info:
        train(compose_config(TINY), run, progress=False)
    assert isinstance(info.value, RunDirError)
    assert f"cannot write in {run} (Read-only file system" in str(info.value)
    assert "choose another hydra.run.dir" in str(info.value)


@contextlib.contextmanager
def read_only(directory: Path) -> Iterator[None]:
    """Make ``directory`` read-only for this process: permissions, or (as root, whom
    permissions do not stop) a read-only bind mount; skips the test where neither works."""
    if os.geteuid() != 0:
        modes = {p: p.stat().st_mode for p in [directory, *directory.rglob("*")]}
        for path in modes:
            path.chmod(0o555 if path.is_dir() else 0o444)
        try:
            yield
        finally:
            for path, mode in modes.items():
                path.chmod(mode)
        return
    mount = shutil.which("mount")
    bind = [mount, "--bind", str(directory), str(directory)] if mount else None
    if bind is None or subprocess.run(bind, capture_output=True).returncode != 0:
        pytest.skip("cannot make a read-only directory here (root without mount)")
    try:
        remount = subprocess.run(
            [mount, "-o", "remount,ro,bind", str(directory)], capture_output=True
        )
        if remount.returncode != 0:
            pytest.skip("cannot remount read-only here")
        yield
    finally:
        subprocess.run(["umount", str(directory)], capture_output=True)


def test_rfl_run_in_a_read_only_directory(finished, tmp_path):
    run = copy_run(finished, tmp_path / "copy")
    with read_only(run):
        done = rfl(*TINY, f"hydra.run.dir={run}")
        assert done.returncode == 0, done.stderr
        assert "is complete (read-only); skipping" in done.stderr
    (run / "DONE").unlink()
    with read_only(run):
        done = rfl(*TINY, f"hydra.run.dir={run}")
    assert done.returncode == 1, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: cannot write in {run} ("), lines
    assert lines[0].endswith("make it writable or choose another hydra.run.dir")
    assert "Traceback" not in done.stderr


def test_a_run_lock_in_use_is_a_run_dir_error(tmp_path):
    with run_lock(tmp_path), pytest.raises(RunInUseError) as info, run_lock(tmp_path):
        pass
    assert isinstance(info.value, RunDirError)


# ---- presets that only render: experiment=table1 -----------------------------------------


def test_experiment_table1_leaves_the_main_command_working(tmp_path):
    """The README offers `python -m rfl.run experiment=table1`, then `python -m rfl.run
    residual=hybrid`; both in their default directories (under the current one)."""
    table1 = rfl("experiment=table1", cwd=tmp_path)
    assert table1.returncode == 0, table1.stderr
    assert (tmp_path / "results" / "runs" / "table1" / "table1.png").is_file()
    assert (tmp_path / "results" / "runs" / "table1" / "DONE").is_file()
    assert not (tmp_path / "results" / "runs" / "smoke").exists()
    main = rfl(*TINY, cwd=tmp_path)
    assert main.returncode == 0, main.stderr
    run = tmp_path / "results" / "runs" / "smoke" / "hybrid-adaptive-both-proprio" / "seed0"
    assert (run / "metrics.csv").is_file() and (run / "DONE").is_file()
    assert "wrote" in main.stdout
    # Rendered into a training run's directory, then trained there: not mixed either.
    shared = tmp_path / "shared"
    assert rfl("experiment=table1", f"hydra.run.dir={shared}").returncode == 0
    trained = rfl(*TINY, f"hydra.run.dir={shared}")
    assert trained.returncode == 0, trained.stderr
    assert "moved the old run" in trained.stderr
    assert (shared / "metrics.csv").is_file() and not (shared / "table1.png").exists()
    assert list((tmp_path / ".superseded").glob("shared-*/table1.png"))


def test_a_render_only_preset_hashes_apart_from_training_runs():
    plain = compose_config(TINY)
    table1 = compose_config([*TINY, "experiment=table1"])
    fig5 = compose_config([*TINY, "experiment=fig5_contact"])
    assert config_hash(table1) != config_hash(plain) == config_hash(fig5)


# ---- rfl.evaluate: where its results and videos went ---------------------------------------


def test_evaluate_prints_its_folder_and_records_several_episodes(tmp_path):
    out = tmp_path / "eval"
    done = rfl(
        "uncertainty=position",
        "episodes=2",
        "video=true",
        "video_episodes=2",
        f"hydra.run.dir={out}",
        module="rfl.evaluate",
    )
    assert done.returncode == 0, done.stderr
    assert f"output directory    {out}" in done.stdout
    for name in ("episodes.csv", "summary.json", "video.mp4", "video_ep1.mp4"):
        assert f"wrote {out / name}" in done.stdout, name
        assert (out / name).stat().st_size > 0, name
    # Two episodes of different hole poses: two different videos.
    assert (out / "video.mp4").read_bytes() != (out / "video_ep1.mp4").read_bytes()
