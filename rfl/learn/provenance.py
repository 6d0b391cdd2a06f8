"""What a run records about where it came from: code, packages, machine, seed."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from rfl.cores import TORCH_THREADS
from rfl.numerics import cpu_model, portable_numerics

PACKAGES = (
    "rfl",
    "mujoco",
    "dm-control",
    "numpy",
    "numba",
    "torch",
    "torchrl",
    "tensordict",
    "hydra-core",
    "omegaconf",
    "pandas",
)
REPO_ROOT = Path(__file__).resolve().parents[2]

NEUTRAL_ADDED_KEYS: dict[tuple[str, str], object] = {
    ("observation", "pos_scale_m"): 1.0,
    ("model", "privileged_critic"): False,
    ("algo", "lr_schedule"): "constant",
    ("model", "noise_hold_steps"): 1,
    ("algo", "normalize_observations"): False,
    ("algo", "normalize_returns"): False,
    ("algo", "clip_value_loss"): False,
    ("fsm", "anchor"): "nominal",
}
"""Keys added after results were recorded, with the value that reproduces the code before
them bit for bit. At that value a key is left out of the config hash, so that adding it does
not mark every recorded run as changed; any other value changes the hash."""


def _git(*args: str, strip: bool = True) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if strip else out.stdout


def config_hash(cfg: DictConfig) -> str:
    """A short stable hash of the resolved config without ``seed`` (12 hex digits).

    Two runs of one condition with different seeds share the hash; changing any other value
    changes it, except those that do not change a run's results: ``scale.workers`` (tested),
    the labels ``variant`` and ``experiment`` (the preset that swept it) and the test hook
    ``inject_faults.crash_seeds`` (a run it touches never finishes), and the keys of
    :data:`NEUTRAL_ADDED_KEYS` at their neutral value. A preset that only renders
    (``experiment.train`` false: ``table1``) hashes apart from every training run, so its
    marker never passes for a finished training run in the same directory. A run's
    identity is this hash and the seed (:mod:`rfl.sweep.supersede`).
    """
    text = json.dumps(hashed_values(cfg), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def hashed_values(cfg: DictConfig) -> dict[str, Any]:
    """The resolved config as :func:`config_hash` hashes it (the keys it leaves out, out)."""
    container = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(container, dict)
    experiment = container.get("experiment")
    container = {
        k: v for k, v in container.items() if k not in ("seed", "variant", "experiment", "hydra")
    }
    if isinstance(experiment, dict) and experiment.get("train") is False:
        container["render_only"] = experiment.get("figure")  # not a training run's hash
    if isinstance(container.get("scale"), dict):
        container["scale"] = {k: v for k, v in container["scale"].items() if k != "workers"}
    if isinstance(container.get("inject_faults"), dict):
        container["inject_faults"] = {
            k: v for k, v in container["inject_faults"].items() if k != "crash_seeds"
        }
    for (group, key), neutral in NEUTRAL_ADDED_KEYS.items():
        node = container.get(group)
        if isinstance(node, dict) and key in node and node[key] == neutral:
            container[group] = {k: v for k, v in node.items() if k != key}
    return container


OUTPUT_DIRS = ("results/",)
"""Tracked folders of outputs (tables, figures, the sweep configs Hydra rewrites as a sweep
starts): a change there does not change what a run computes, so it does not make the tree
dirty (it is still listed in ``git_changed_paths``)."""


def changed_paths(porcelain: str) -> list[str]:
    """The paths in ``git status --porcelain -z`` output: ``XY path`` entries separated by
    NUL, a rename's entry followed by its old path (left out)."""
    paths, entries = [], iter(porcelain.split("\0"))
    for entry in entries:
        if len(entry) < 4:
            continue
        paths.append(entry[3:])
        if entry[0] in "RC":
            next(entries, None)  # the rename's or copy's source
    return paths


def code_changed(paths: list[str]) -> bool:
    """Whether any changed tracked path lies outside :data:`OUTPUT_DIRS`."""
    return any(not path.startswith(OUTPUT_DIRS) for path in paths)


def provenance(cfg: DictConfig) -> dict[str, Any]:
    """Commit and dirty flag, package versions, seed, thread counts, platform and CPU.

    ``threads.torch`` is the learner's and each episode worker's torch thread count
    (:data:`rfl.cores.TORCH_THREADS`), not the launching process's.

    ``cpu`` is the CPU's model name and ``portable_numerics`` whether the run had
    :data:`rfl.numerics.PORTABLE_NUMERICS_ENV` (results then do not depend on the CPU).

    ``git_dirty`` is true when a tracked file outside :data:`OUTPUT_DIRS` has uncommitted
    changes; ``git_changed_paths`` lists every changed tracked file (at most 50).
    """
    status = _git("status", "--porcelain", "-z", "--untracked-files=no", strip=False)
    paths = changed_paths(status) if status is not None else []
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": code_changed(paths) if status is not None else None,
        "git_changed_paths": paths[:50],
        "packages": versions,
        "python": sys.version.split()[0],
        "seed": int(cfg.seed),
        "config_hash": config_hash(cfg),
        "threads": {
            "torch": TORCH_THREADS,
            "cpus": os.cpu_count(),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS"),
        },
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "portable_numerics": portable_numerics(),
    }


def with_earlier_starts(record: dict[str, Any], previous: Path) -> dict[str, Any]:
    """``record`` with ``earlier_starts``: the provenance of every earlier start of the run.

    ``previous`` is the run's ``provenance.json`` as an earlier start wrote it (absent for a
    new run). A resumed run's top-level fields are its latest start's; the starts before it
    (their commit, packages, CPU) stay listed, oldest first. An unreadable file is listed as
    ``{"unreadable": <reason>}``.
    """
    if not previous.is_file():
        return record
    try:
        earlier = json.loads(previous.read_text())
        if not isinstance(earlier, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as error:
        earlier = {"unreadable": str(error)}
    starts = list(earlier.pop("earlier_starts", []))
    return {**record, "earlier_starts": [*starts, earlier]}


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a reader sees the old or the new file, never half."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
