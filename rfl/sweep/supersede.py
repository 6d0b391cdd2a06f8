"""A run directory's identity, its completion marker, and moving a stale run aside.

A run's identity is its config hash (:func:`rfl.learn.provenance.config_hash`: every value
that changes its results except the seed) and its seed. The ``DONE`` marker holds both
(``<hash>`` then ``seed <n>``; a marker of one line, written before the seed was added,
takes the seed from ``provenance.json``).

A directory of another seed of the same config is refused (:func:`check_same_seed`): the
user pointed a run at another seed's directory. A sweep's run directories are named by
their overrides, not their full config, so editing a default (a YAML value, a scale) sends
the relaunched job to a directory that holds a run of the old config. That run is neither
resumed (its checkpoint would mix two configs) nor deleted: it is moved to
``<parent>/.superseded/<name>-<old hash>/``, which ``rfl.collect`` does not read (it skips
hidden folders); the message names the keys that changed.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from rfl.errors import ConfigError

DONE = "DONE"
PROVENANCE = "provenance.json"
METRICS = "metrics.csv"
CONFIG = "config.yaml"
# The launcher's log of this launch (appended before the run starts) and the lock the run
# holds (rfl.learn.runlock) stay; everything else belongs to the old run.
KEEP = frozenset({"job.log", ".lock"})
SUPERSEDED = ".superseded"


def write_marker(
    run_dir: Path, config_hash: str, seed: int, write: Callable[[Path, str], None]
) -> None:
    """Write ``run_dir/DONE`` for the run ``(config_hash, seed)`` with ``write(path, text)``."""
    write(Path(run_dir) / DONE, f"{config_hash}\nseed {seed}\n")


def read_marker(path: Path) -> tuple[str, int | None] | None:
    """``(hash, seed)`` of a ``DONE`` marker (seed None in a one-line marker); None if absent
    or empty."""
    try:
        lines = Path(path).read_text().split()
    except OSError:
        return None
    if not lines:
        return None
    seed = int(lines[2]) if len(lines) >= 3 and lines[1] == "seed" else None
    return lines[0], seed


def _provenance(run_dir: Path) -> dict[str, Any]:
    try:
        value = json.loads((run_dir / PROVENANCE).read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return value if isinstance(value, dict) else {}


def _metrics_seed(run_dir: Path) -> int | None:
    import pandas as pd

    try:
        seeds = pd.read_csv(run_dir / METRICS, usecols=["seed"])["seed"].unique()
    except (OSError, ValueError, pd.errors.EmptyDataError, pd.errors.ParserError):
        return None
    return int(seeds[0]) if len(seeds) == 1 else None


def recorded_identity(run_dir: Path) -> tuple[str | None, int | None]:
    """``(config hash, seed)`` of the run in ``run_dir``: from its marker, else its
    provenance, else (the seed) its metrics; ``(None, None)`` for an empty directory."""
    run_dir = Path(run_dir)
    marker = read_marker(run_dir / DONE)
    provenance = _provenance(run_dir)
    digest = marker[0] if marker else provenance.get("config_hash")
    seed = marker[1] if marker and marker[1] is not None else provenance.get("seed")
    if seed is None:
        seed = _metrics_seed(run_dir)
    return digest, (int(seed) if seed is not None else None)


def check_same_seed(run_dir: Path, config_hash: str, seed: int) -> None:
    """Refuse a directory that holds another seed of the same config.

    Raises:
        ConfigError: (key ``seed``) naming both seeds.
    """
    old_hash, old_seed = recorded_identity(run_dir)
    if old_seed is not None and old_seed != seed and old_hash in (None, config_hash):
        raise ConfigError(
            "seed",
            f"{run_dir} holds the run of seed {old_seed}, not seed {seed}: give each seed "
            f"its own hydra.run.dir (the default ends in seed<n>/)",
        )


def finished_metrics(run_dir: Path, config_hash: str, seed: int):
    """The metrics table of the finished run ``(config_hash, seed)`` in ``run_dir``, or None
    (no marker, a marker of another run, or no readable ``metrics.csv``)."""
    import pandas as pd

    run_dir = Path(run_dir)
    marker = read_marker(run_dir / DONE)
    if marker is None or marker[0] != config_hash:
        return None
    if recorded_identity(run_dir)[1] not in (None, seed):
        return None
    try:
        metrics = pd.read_csv(run_dir / METRICS)
    except (OSError, pd.errors.EmptyDataError, pd.errors.ParserError):
        return None
    if metrics.empty or "seed" not in metrics or set(metrics["seed"]) != {seed}:
        return None
    return metrics


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(node, dict):
        out: dict[str, Any] = {}
        for key, value in node.items():
            out.update(_flat(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: node}


def config_changes(run_dir: Path, cfg: DictConfig | None, limit: int = 4) -> str:
    """The hashed keys (:func:`rfl.learn.provenance.hashed_values`) whose values differ
    between the run's ``config.yaml`` and ``cfg``, e.g. ``algo.lr 0.0003 -> 0.001``;
    ``"another config hash"`` when the old config is unknown."""
    from rfl.learn.provenance import hashed_values

    path = Path(run_dir) / CONFIG
    if cfg is None or not path.is_file():
        return "another config hash"
    try:
        old = _flat(hashed_values(OmegaConf.load(path)))
    except Exception:  # an unreadable old record only loses the detail
        return "another config hash"
    new = _flat(hashed_values(cfg))
    keys = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
    if not keys:
        return "another config hash"
    shown = [f"{k} {old.get(k, '(absent)')} -> {new.get(k, '(absent)')}" for k in keys[:limit]]
    more = f", and {len(keys) - limit} more" if len(keys) > limit else ""
    return ", ".join(shown) + more


def supersede_stale_run(
    run_dir: Path, config_hash: str, cfg: DictConfig | None = None
) -> tuple[Path | None, str]:
    """Move a run of another config out of ``run_dir``.

    Args:
        run_dir: the run directory about to be (re)used.
        config_hash: the hash of the config about to run there.
        cfg: that config, to name the keys that changed.

    Returns:
        ``(where it went, the changed keys)``, or ``(None, "")`` when nothing was moved.
    """
    old, old_seed = recorded_identity(run_dir)
    if old is None or old == config_hash:
        return None, ""
    changes = config_changes(run_dir, cfg)
    if cfg is not None and old_seed is not None and old_seed != cfg.seed:
        changes = f"seed {old_seed} -> {cfg.seed}, {changes}"
    target = run_dir.parent / SUPERSEDED / f"{run_dir.name}-{old}"
    suffix = 1
    while target.exists():
        suffix += 1
        target = run_dir.parent / SUPERSEDED / f"{run_dir.name}-{old}-{suffix}"
    target.mkdir(parents=True)
    for entry in sorted(run_dir.iterdir()):
        if entry.name not in KEEP:
            shutil.move(str(entry), str(target / entry.name))
    return target, changes
