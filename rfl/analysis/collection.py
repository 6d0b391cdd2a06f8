"""Collect the run directories of a sweep into one checked table: ``python -m rfl.collect``.

:func:`collect` loads every run (:mod:`rfl.analysis.loading`), checks the whole with
:func:`rfl.analysis.checks.check_results` and writes ``results.csv`` (every metrics row plus
``run_dir`` and ``finished``), ``results_curriculum.csv``, ``results_provenance.json`` and
``results_runs.csv`` (one row per run, :mod:`rfl.analysis.runs`). It
refuses, raising :class:`rfl.analysis.schema.ResultsError` that names each problem, unless
the caller allows that kind of problem explicitly.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from rfl.analysis.checks import (
    ALLOW_FLAGS,
    Issue,
    check_results,
    describe,
    package_versions,
    resumed_across_commits,
    runs_per_group,
    starts,
)
from rfl.analysis.loading import (
    load_curriculum,
    load_metrics,
    load_plan,
    load_provenance,
    sibling,
)
from rfl.analysis.runs import run_table
from rfl.analysis.schema import DONE_FILE, ResultsError


@dataclass
class Collected:
    """What :func:`collect` gathered.

    Attributes:
        metrics: the results table (rows of :func:`load_metrics`).
        curriculum: the curriculum table (rows of :func:`load_curriculum`).
        provenance: the summary written to ``results_provenance.json``.
        issues: every problem found, allowed ones included.
        written: the files written (empty when collecting in memory).
    """

    metrics: pd.DataFrame
    curriculum: pd.DataFrame
    provenance: dict[str, Any]
    issues: list[Issue]
    written: list[Path] = field(default_factory=list)


def _normalize_allow(allow: Iterable[str]) -> set[str]:
    kinds = {a.removeprefix("--allow-").replace("-", "_") for a in allow}
    unknown = kinds - set(ALLOW_FLAGS)
    if unknown:
        raise ValueError(f"unknown problem kind(s) {sorted(unknown)}; known: {sorted(ALLOW_FLAGS)}")
    return kinds


def provenance_summary(
    sweep_dir: Path,
    metrics: pd.DataFrame,
    provenance: Mapping[str, Mapping[str, Any]],
    issues: Sequence[Issue],
) -> dict[str, Any]:
    """The content of ``results_provenance.json``: commits, versions, CPUs (runs per model),
    seeds, allowed issues."""
    run_dirs = list(dict.fromkeys(metrics["run_dir"]))
    present = [r for r in run_dirs if r in provenance]
    commits: dict[str, int] = {}
    for r in present:
        c = str(provenance[r].get("git_commit", "<unknown>"))
        commits[c] = commits.get(c, 0) + 1
    versions = package_versions(provenance, present)
    runs = runs_per_group(metrics)
    return {
        "sweep_dir": str(sweep_dir),
        "collected_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "n_runs": len(run_dirs),
        "git_commits": commits,
        "git_dirty_runs": [
            r for r in present if any(st.get("git_dirty", False) for st in starts(provenance[r]))
        ],
        "resumed_across_commits": resumed_across_commits(provenance, present),
        "packages": {
            n: (next(iter(v)) if len(v) == 1 else sorted(v)) for n, v in sorted(versions.items())
        },
        "platforms": sorted({str(provenance[r].get("platform", "")) for r in present}),
        "cpus": dict(Counter(str(provenance[r].get("cpu", "<not recorded>")) for r in present)),
        "seeds": {
            f"{v}/{u}": sorted(int(s) for s in g["seed"])
            for (v, u), g in runs.groupby(["variant", "uncertainty"])
        },
        "config_hashes": sorted({str(h) for h in metrics["config_hash"]}),
        "allowed_issues": [{"kind": i.kind, "message": i.message} for i in issues],
        "runs": {r: dict(provenance[r]) for r in present},
    }


def collect(
    sweep_dir: str | Path,
    out: str | Path | None = None,
    allow: Iterable[str] = (),
    *,
    write: bool = True,
    finished_only: bool = False,
) -> Collected:
    """Load, check and write the results of a sweep as one table.

    Args:
        sweep_dir: the directory holding the run directories.
        out: the results table to write; default ``<sweep_dir>/results.csv``. Beside it go
            ``<stem>_curriculum.csv``, ``<stem>_provenance.json`` and ``<stem>_runs.csv``
            (:mod:`rfl.analysis.runs`).
        allow: problem kinds to accept (keys of :data:`ALLOW_FLAGS`, or their flags such as
            ``"--allow-mixed-commits"``); accepted problems are recorded in the provenance.
        write: ``False`` collects in memory only.
        finished_only: leave out the runs without their ``DONE`` marker (a sweep still
            running or interrupted), before the checks; they are listed in the provenance
            as ``left_out_unfinished``.

    Returns:
        The tables, the provenance summary, the issues and the files written.

    Raises:
        ResultsError: naming every problem not allowed, before anything is written.
    """
    root = Path(sweep_dir)
    allowed = _normalize_allow(allow)
    metrics = load_metrics(root)
    left_out: list[str] = []
    if finished_only:
        left_out = sorted(set(metrics.loc[~metrics["finished"], "run_dir"]))
        metrics = metrics[metrics["finished"]].reset_index(drop=True)
        if metrics.empty:
            raise ResultsError(f"no finished run (with its {DONE_FILE}) under '{root}'")
    provenance = {k: v for k, v in load_provenance(root).items() if k not in left_out}
    planned = {k: v for k, v in load_plan(root).items() if k not in left_out}
    issues = check_results(metrics, provenance, planned)
    refused = [i for i in issues if i.kind not in allowed]
    if refused:
        raise ResultsError(f"refusing to collect '{root}'", refused, describe(metrics))
    curriculum = load_curriculum(root)
    if left_out:
        curriculum = curriculum[~curriculum["run_dir"].isin(left_out)].reset_index(drop=True)
    summary = provenance_summary(root, metrics, provenance, issues)
    if finished_only:
        summary["left_out_unfinished"] = left_out
    result = Collected(metrics, curriculum, summary, issues)
    if write:
        out_path = Path(out) if out is not None else root / "results.csv"
        out_path.parent.mkdir(parents=True, exist_ok=True)
        cur_path = sibling(out_path, "curriculum", ".csv")
        prov_path = sibling(out_path, "provenance", ".json")
        runs_path = sibling(out_path, "runs", ".csv")
        metrics.to_csv(out_path, index=False)
        curriculum.to_csv(cur_path, index=False)
        prov_path.write_text(json.dumps(summary, indent=2, sort_keys=False) + "\n")
        run_table(metrics, provenance).to_csv(runs_path, index=False)
        result.written = [out_path, cur_path, prov_path, runs_path]
    return result
