"""Moving a run aside when its directory is reused for a changed config.

A sweep's run directories are named by their overrides, not their full config, so editing
a default (a YAML value, a scale) sends the relaunched job to a directory that holds a run of
the old config. That run is neither resumed (its checkpoint would mix two configs) nor
deleted: it is moved to ``<parent>/.superseded/<name>-<old hash>/``, which ``rfl.collect``
does not read (it skips hidden folders).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

DONE = "DONE"
PROVENANCE = "provenance.json"
# Written for the current launch before the run starts: they stay.
# (run.log is Hydra's job log, open by then; .lock is held by the run: rfl.learn.runlock.)
KEEP = frozenset({".hydra", "job.log", "run.log", "overrides.yaml", ".lock"})
SUPERSEDED = ".superseded"


def recorded_hash(run_dir: Path) -> str | None:
    """The config hash of the run in ``run_dir`` (its marker's, else its provenance's)."""
    marker = run_dir / DONE
    if marker.is_file():
        return marker.read_text().strip() or None
    provenance = run_dir / PROVENANCE
    if provenance.is_file():
        try:
            return json.loads(provenance.read_text()).get("config_hash")
        except (json.JSONDecodeError, OSError):
            return None
    return None


def supersede_stale_run(run_dir: Path, config_hash: str) -> Path | None:
    """Move a run of another config out of ``run_dir``; returns where it went, or None.

    Args:
        run_dir: the run directory about to be (re)used.
        config_hash: the hash of the config about to run there.
    """
    old = recorded_hash(run_dir)
    if old is None or old == config_hash:
        return None
    target = run_dir.parent / SUPERSEDED / f"{run_dir.name}-{old}"
    suffix = 1
    while target.exists():
        suffix += 1
        target = run_dir.parent / SUPERSEDED / f"{run_dir.name}-{old}-{suffix}"
    target.mkdir(parents=True)
    for entry in sorted(run_dir.iterdir()):
        if entry.name not in KEEP:
            shutil.move(str(entry), str(target / entry.name))
    return target
