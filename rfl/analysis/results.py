"""Collect the run directories of a sweep into one checked table, and summarise it.

A sweep directory holds run directories at any depth; a run directory is one that contains
``metrics.csv`` (see :data:`METRIC_COLUMNS`), with ``curriculum.csv``, ``provenance.json``,
``config.yaml`` and, once finished, a ``DONE`` marker beside it.

:func:`collect` loads every run, checks the whole with :func:`check_results` and writes
``results.csv`` (every metrics row plus ``run_dir`` and ``finished``), ``results_curriculum.csv``
and ``results_provenance.json``. It refuses, raising :class:`ResultsError` that names each
problem, unless the caller allows that kind of problem explicitly.

The summaries (:func:`summarize_curves`, :func:`summarize_curriculum`, :func:`table1_data`)
compute the numbers the figures draw; :mod:`rfl.analysis.figures` only draws them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from rfl.analysis import stats
from rfl.errors import RflError

METRICS_FILE = "metrics.csv"
CURRICULUM_FILE = "curriculum.csv"
PROVENANCE_FILE = "provenance.json"
DONE_FILE = "DONE"

METRIC_COLUMNS: tuple[str, ...] = (
    "run_id",
    "seed",
    "config_hash",
    "variant",
    "uncertainty",
    "episode",
    "learning_steps",
    "env_steps",
    "split",
    "success_rate",
    "pos_std",
    "ori_std",
    "wall_s",
)
"""Columns of a run's ``metrics.csv``: one row per evaluation point (stds in m and rad)."""

CURRICULUM_COLUMNS: tuple[str, ...] = (
    "env_id",
    "episode",
    "success_rate",
    "pos_std",
    "ori_std",
    "change",
)
"""Columns of a run's ``curriculum.csv``: one row per curriculum update of a training env."""

IDENTITY_COLUMNS: tuple[str, ...] = ("run_id", "seed", "config_hash", "variant", "uncertainty")
"""Columns constant within one run."""

STRING_COLUMNS: dict[str, type] = {
    "run_id": str,
    "config_hash": str,
    "variant": str,
    "uncertainty": str,
    "split": str,
    "run_dir": str,
}
"""Read as strings even when they look like numbers (a hex hash of digits only)."""

UNCERTAINTY_ORDER: tuple[str, ...] = ("position", "orientation", "both")
"""The paper's order of the uncertainty settings (Table I, Fig. 5)."""

SUCCESS_RATE_BOUNDS: tuple[float, float] = (0.6, 0.7)
"""The curriculum lowers the difficulty below 0.6 and raises it above 0.7 (Table I); used
when ``conf/curriculum/adaptive.yaml`` gives no ``lower``/``upper``."""

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
"""The ``conf/`` folder of a source checkout, as ``rfl.config.CONF_DIR`` (not imported from
there: reading two YAML files should not need Hydra and the simulator)."""

IssueKind = Literal[
    "duplicates",
    "missing_seeds",
    "mixed_commits",
    "dirty",
    "mixed_versions",
    "unfinished",
    "missing_provenance",
]

ALLOW_FLAGS: dict[str, str] = {
    "duplicates": "the same variant, uncertainty and seed in more than one run (kept as is)",
    "missing_seeds": "gaps in a seed range 0..n, seed sets that differ between groups, or "
    "runs the sweep was launched for that are absent",
    "mixed_commits": "runs made from different git commits",
    "dirty": "runs made from a git tree with uncommitted changes",
    "mixed_versions": "runs made with different package versions",
    "unfinished": "runs without their DONE marker",
    "missing_provenance": "runs without provenance.json",
}
"""Every kind of problem :func:`check_results` reports, and what it means. The command-line
flag of kind ``k`` is ``--allow-`` followed by ``k`` with ``-`` for ``_``."""


def allow_flag(kind: str) -> str:
    """The command-line flag that allows problems of ``kind``, e.g. ``--allow-missing-seeds``."""
    return "--allow-" + kind.replace("_", "-")


@dataclass(frozen=True)
class Issue:
    """One problem of a sweep: its kind (a key of :data:`ALLOW_FLAGS`) and what is wrong."""

    kind: IssueKind
    message: str
    runs: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"[{self.kind}] {self.message} (allow with {allow_flag(self.kind)})"


class ResultsError(RflError):
    """The runs of a sweep cannot be collected as they are; the message names each problem.

    Attributes:
        issues: the problems that were not allowed (empty for a missing or malformed file).
        summary: :func:`describe` of the runs that were found ("" if none could be read).
    """

    def __init__(self, message: str, issues: Sequence[Issue] = (), summary: str = "") -> None:
        self.issues = list(issues)
        self.summary = summary
        if self.issues:
            lines = "\n".join(f"  - {issue}" for issue in self.issues)
            message = f"{message}: {len(self.issues)} problem(s):\n{lines}"
        super().__init__(message)


# --- loading ------------------------------------------------------------------------------


def find_runs(sweep_dir: str | Path) -> list[Path]:
    """Every run directory under ``sweep_dir``, at any depth, sorted; hidden folders
    (``.superseded/`` runs of an old config, ``.submitit/``) are not read.

    Raises:
        ResultsError: if ``sweep_dir`` is not a directory.
    """
    root = Path(sweep_dir)
    if not root.is_dir():
        raise ResultsError(f"sweep directory '{root}' does not exist or is not a directory")
    return sorted(
        p.parent
        for p in root.rglob(METRICS_FILE)
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(root).parts)
    )


def _run_key(run: Path, root: Path) -> str:
    """The ``run_dir`` value of a run: its path relative to the sweep, POSIX style."""
    rel = run.relative_to(root).as_posix()
    return rel if rel != "." else run.name


def _read_csv(path: Path, columns: Sequence[str]) -> pd.DataFrame:
    """Read a CSV and check that it has ``columns``."""
    try:
        df = pd.read_csv(path, dtype=STRING_COLUMNS)  # absent columns are ignored
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        raise ResultsError(f"cannot read '{path}': {exc}") from exc
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ResultsError(f"'{path}' lacks column(s) {missing}")
    return df


NUMERIC_COLUMNS: tuple[str, ...] = (
    "seed",
    "episode",
    "learning_steps",
    "env_steps",
    "success_rate",
    "pos_std",
    "ori_std",
    "wall_s",
)
"""Columns of :data:`METRIC_COLUMNS` that hold a number in every row."""


def check_numeric(df: pd.DataFrame, path: Path) -> pd.DataFrame:
    """``df`` with :data:`NUMERIC_COLUMNS` as numbers; a success rate must lie in [0, 1].

    Raises:
        ResultsError: naming the file, the line and the column of the first bad cell.
    """
    df = df.copy()
    for col in NUMERIC_COLUMNS:
        if col not in df.columns:
            continue
        values = pd.to_numeric(df[col], errors="coerce")
        bad = values.isna() | ~np.isfinite(values.astype(float))
        if col == "success_rate":
            bad |= (values < 0) | (values > 1)
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            want = "a number in [0, 1]" if col == "success_rate" else "a finite number"
            cell = df[col].iloc[row]
            text = "an empty cell" if pd.isna(cell) else f"'{cell}'"
            raise ResultsError(f"'{path}' line {row + 2}: column '{col}' holds {text}, not {want}")
        df[col] = values
    return df


def _read_metrics(run: Path) -> pd.DataFrame:
    """One run's metrics; its identity columns must hold one value each."""
    path = run / METRICS_FILE
    df = _read_csv(path, METRIC_COLUMNS)
    if df.empty:
        raise ResultsError(f"'{path}' has no rows")
    df = check_numeric(df, path)
    for col in IDENTITY_COLUMNS:
        values = df[col].unique()
        if len(values) > 1:
            raise ResultsError(f"'{path}' mixes {col} values {sorted(map(str, values))}")
    return df


def _runs(sweep_dir: str | Path) -> tuple[Path, list[Path]]:
    """The sweep root and its run directories."""
    root = Path(sweep_dir)
    return root, find_runs(root)


def load_metrics(sweep_dir: str | Path) -> pd.DataFrame:
    """Every run's ``metrics.csv``, concatenated.

    Returns:
        One row per evaluation point: :data:`METRIC_COLUMNS`, ``run_dir`` (the run's path
        relative to ``sweep_dir``) and ``finished`` (whether the run left its ``DONE``).

    Raises:
        ResultsError: if there are no runs, or a metrics file is unreadable, lacks columns or
            mixes identities (two seeds or variants in one run).
    """
    root, runs = _runs(sweep_dir)
    if not runs:
        raise ResultsError(f"no run directories (containing {METRICS_FILE}) under '{root}'")
    frames = []
    for run in runs:
        df = _read_metrics(run)
        df["run_dir"] = _run_key(run, root)
        df["finished"] = (run / DONE_FILE).exists()
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def load_curriculum(sweep_dir: str | Path) -> pd.DataFrame:
    """Every run's ``curriculum.csv``, concatenated, with the run's identity.

    Returns:
        :data:`CURRICULUM_COLUMNS` plus ``run_dir``, ``run_id``, ``seed``, ``variant`` and
        ``uncertainty`` (taken from the run's metrics). Runs without a curriculum file are
        left out; the frame is empty (with these columns) when no run has one.
    """
    root, runs = _runs(sweep_dir)
    frames = []
    for run in runs:
        path = run / CURRICULUM_FILE
        if not path.is_file():
            continue
        df = _read_csv(path, CURRICULUM_COLUMNS)
        ident = _read_metrics(run).iloc[0]
        df["run_dir"] = _run_key(run, root)
        for col in ("run_id", "seed", "variant", "uncertainty"):
            df[col] = ident[col]
        frames.append(df)
    columns = [*CURRICULUM_COLUMNS, "run_dir", "run_id", "seed", "variant", "uncertainty"]
    if not frames:
        return pd.DataFrame(columns=columns)
    return pd.concat(frames, ignore_index=True)[columns]


def load_provenance(sweep_dir: str | Path) -> dict[str, dict[str, Any]]:
    """Every run's ``provenance.json``, keyed by ``run_dir`` (as in :func:`load_metrics`).

    Runs without the file are absent from the mapping (:func:`check_results` flags them).
    """
    root, runs = _runs(sweep_dir)
    out: dict[str, dict[str, Any]] = {}
    for run in runs:
        path = run / PROVENANCE_FILE
        if not path.is_file():
            continue
        try:
            out[_run_key(run, root)] = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ResultsError(f"cannot read '{path}': {exc}") from exc
    return out


PLAN_FILE = "sweep_plan.json"
"""Written by the sweep launchers (:func:`rfl.sweep.jobs.write_plan`): every planned run."""


def load_plan(sweep_dir: str | Path) -> dict[str, int | None]:
    """The runs a sweep was launched for, ``run_dir`` (as in :func:`load_metrics`) -> seed;
    empty when ``sweep_dir`` has no plan (a sweep made by hand, or before plans existed).

    Raises:
        ResultsError: the plan file is unreadable.
    """
    path = Path(sweep_dir) / PLAN_FILE
    if not path.is_file():
        return {}
    try:
        runs = json.loads(path.read_text())["runs"]
        return {str(k): None if v["seed"] is None else int(v["seed"]) for k, v in runs.items()}
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ResultsError(f"cannot read '{path}': {exc}") from exc


def load_results(path: str | Path) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """A ``results.csv`` written by :func:`collect`, and its curriculum table if present.

    Args:
        path: the results table; its curriculum table is ``<stem>_curriculum.csv`` beside it.

    Returns:
        ``(metrics, curriculum)``; ``curriculum`` is ``None`` when its file is absent.
    """
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"results file '{path}' does not exist")
    metrics = check_numeric(_read_csv(path, [*METRIC_COLUMNS, "run_dir"]), path)
    cur_path = sibling(path, "curriculum", ".csv")
    curriculum = _read_csv(cur_path, CURRICULUM_COLUMNS) if cur_path.is_file() else None
    return metrics, curriculum


def sibling(results_csv: Path, what: str, suffix: str) -> Path:
    """``<dir>/<stem>_<what><suffix>`` for the results table ``<dir>/<stem>.csv``."""
    return results_csv.with_name(f"{results_csv.stem}_{what}{suffix}")


# --- checking -----------------------------------------------------------------------------


def _runs_per_group(df: pd.DataFrame) -> pd.DataFrame:
    """One row per run: run_dir, variant, uncertainty, seed, finished."""
    cols = ["run_dir", "variant", "uncertainty", "seed"]
    if "finished" in df.columns:
        cols.append("finished")
    return df[cols].drop_duplicates("run_dir")


def _check_duplicates(runs: pd.DataFrame) -> list[Issue]:
    issues: list[Issue] = []
    for (variant, unc, seed), g in runs.groupby(["variant", "uncertainty", "seed"]):
        if len(g) > 1:
            dirs = tuple(sorted(g["run_dir"]))
            issues.append(
                Issue(
                    "duplicates",
                    f"variant '{variant}', uncertainty '{unc}', seed {seed} appears in "
                    f"{len(g)} runs: {', '.join(dirs)}",
                    dirs,
                )
            )
    return issues


def _format_seeds(seeds: Iterable[int]) -> str:
    return "{" + ", ".join(str(s) for s in sorted(seeds)) + "}"


def _check_missing_seeds(runs: pd.DataFrame) -> list[Issue]:
    issues: list[Issue] = []
    sets: dict[tuple[str, str], set[int]] = {}
    for (variant, unc), g in runs.groupby(["variant", "uncertainty"]):
        seeds = {int(s) for s in g["seed"]}
        sets[(variant, unc)] = seeds
        gaps = set(range(max(seeds) + 1)) - seeds
        if gaps:
            issues.append(
                Issue(
                    "missing_seeds",
                    f"variant '{variant}', uncertainty '{unc}' lacks seed(s) "
                    f"{_format_seeds(gaps)} of 0..{max(seeds)}",
                )
            )
    if len({frozenset(s) for s in sets.values()}) > 1:
        union = set().union(*sets.values())
        detail = "; ".join(
            f"'{v}'/'{u}' lacks {_format_seeds(union - s)}"
            for (v, u), s in sorted(sets.items())
            if s != union
        )
        issues.append(
            Issue(
                "missing_seeds",
                f"variant/uncertainty groups have different seed sets (all seeds "
                f"{_format_seeds(union)}): {detail}",
            )
        )
    return issues


def _check_provenance(run_dirs: Sequence[str], provenance: Mapping[str, Mapping]) -> list[Issue]:
    issues: list[Issue] = []
    absent = tuple(r for r in run_dirs if r not in provenance)
    if absent:
        issues.append(
            Issue(
                "missing_provenance",
                f"{len(absent)} run(s) lack {PROVENANCE_FILE}: {', '.join(absent)}",
                absent,
            )
        )
    present = [r for r in run_dirs if r in provenance]
    commits: dict[str, list[str]] = {}
    for r in present:
        commits.setdefault(str(provenance[r].get("git_commit", "<unknown>")), []).append(r)
    if len(commits) > 1:
        detail = "; ".join(
            f"{c} ({len(rs)} run(s), e.g. {rs[0]})" for c, rs in sorted(commits.items())
        )
        issues.append(Issue("mixed_commits", f"runs come from {len(commits)} commits: {detail}"))
    dirty = tuple(r for r in present if provenance[r].get("git_dirty", False))
    if dirty:
        issues.append(
            Issue(
                "dirty",
                f"{len(dirty)} run(s) were made from a dirty git tree: {', '.join(dirty)}",
                dirty,
            )
        )
    for name, versions in sorted(_package_versions(provenance, present).items()):
        if len(versions) > 1:
            detail = ", ".join(f"{v} ({n} run(s))" for v, n in sorted(versions.items()))
            issues.append(Issue("mixed_versions", f"package '{name}' has versions {detail}"))
    return issues


def _package_versions(
    provenance: Mapping[str, Mapping], run_dirs: Sequence[str]
) -> dict[str, dict[str, int]]:
    """``{package: {version: number of runs}}``; a package a run lacks counts as ``<absent>``."""
    names = {n for r in run_dirs for n in provenance[r].get("packages", {})}
    out: dict[str, dict[str, int]] = {}
    for name in names:
        counts: dict[str, int] = {}
        for r in run_dirs:
            v = str(provenance[r].get("packages", {}).get(name, "<absent>"))
            counts[v] = counts.get(v, 0) + 1
        out[name] = counts
    return out


def check_results(
    df: pd.DataFrame,
    provenance: Mapping[str, Mapping[str, Any]],
    planned: Mapping[str, int | None] | None = None,
) -> list[Issue]:
    """Every problem of a collected table, in a fixed order of kinds.

    Args:
        df: rows of :func:`load_metrics` (needs ``run_dir``, ``variant``, ``uncertainty``,
            ``seed``; ``finished`` when unfinished runs are to be flagged).
        provenance: :func:`load_provenance`'s mapping, keyed by ``run_dir``.
        planned: the runs the sweep was launched for (:func:`load_plan`: ``run_dir`` ->
            seed); one absent from ``df`` is a missing seed (even the highest, which leaves
            no gap).

    Returns:
        Issues of the kinds of :data:`ALLOW_FLAGS`: duplicate seeds, missing seeds (gaps in
        0..n or seed sets that differ between variant/uncertainty groups), provenance
        (missing files, mixed commits, dirty trees, mixed package versions) and unfinished
        runs. Empty when the sweep is clean.
    """
    runs = _runs_per_group(df)
    issues = _check_duplicates(runs) + _check_missing_seeds(runs)
    absent = sorted(set(planned or {}) - set(runs["run_dir"]))
    if absent:
        seeds = sorted({s for s in (planned or {}).values() if s is not None})
        detail = ", ".join(f"{r} (seed {(planned or {})[r]})" for r in absent[:10])
        more = f" and {len(absent) - 10} more" if len(absent) > 10 else ""
        issues.append(
            Issue(
                "missing_seeds",
                f"{len(absent)} run(s) the sweep was launched for ({PLAN_FILE}, seeds "
                f"{_format_seeds(seeds)}) have no {METRICS_FILE}: {detail}{more}",
                tuple(absent),
            )
        )
    issues += _check_provenance(list(runs["run_dir"]), provenance)
    if "finished" in runs.columns:
        unfinished = tuple(runs.loc[~runs["finished"].astype(bool), "run_dir"])
        if unfinished:
            issues.append(
                Issue(
                    "unfinished",
                    f"{len(unfinished)} run(s) have no {DONE_FILE} marker: {', '.join(unfinished)}",
                    unfinished,
                )
            )
    return issues


# --- collecting ---------------------------------------------------------------------------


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
    """The content of ``results_provenance.json``: commits, versions, seeds, allowed issues."""
    run_dirs = list(dict.fromkeys(metrics["run_dir"]))
    present = [r for r in run_dirs if r in provenance]
    commits: dict[str, int] = {}
    for r in present:
        c = str(provenance[r].get("git_commit", "<unknown>"))
        commits[c] = commits.get(c, 0) + 1
    versions = _package_versions(provenance, present)
    runs = _runs_per_group(metrics)
    return {
        "sweep_dir": str(sweep_dir),
        "collected_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "n_runs": len(run_dirs),
        "git_commits": commits,
        "git_dirty_runs": [r for r in present if provenance[r].get("git_dirty", False)],
        "packages": {
            n: (next(iter(v)) if len(v) == 1 else sorted(v)) for n, v in sorted(versions.items())
        },
        "platforms": sorted({str(provenance[r].get("platform", "")) for r in present}),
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
            ``<stem>_curriculum.csv`` and ``<stem>_provenance.json``.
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
        metrics.to_csv(out_path, index=False)
        curriculum.to_csv(cur_path, index=False)
        prov_path.write_text(json.dumps(summary, indent=2, sort_keys=False) + "\n")
        result.written = [out_path, cur_path, prov_path]
    return result


def describe(metrics: pd.DataFrame) -> str:
    """A short human summary: runs, variants, seeds per variant and uncertainty."""
    runs = _runs_per_group(metrics)
    lines = [f"runs: {len(runs)}", f"variants: {', '.join(sorted(runs['variant'].unique()))}"]
    for (v, u), g in runs.groupby(["variant", "uncertainty"]):
        seeds = sorted(int(s) for s in g["seed"])
        lines.append(f"  {v} / {u}: {len(seeds)} seed(s) {_format_seeds(seeds)}")
    return "\n".join(lines)


# --- summaries for the figures -----------------------------------------------------------


def uncertainty_order(values: Iterable[str]) -> list[str]:
    """Uncertainty names in the paper's order (position, orientation, both), others after."""
    present = set(values)
    known = [u for u in UNCERTAINTY_ORDER if u in present]
    return known + sorted(present - set(known))


def episode_bins(episodes: np.ndarray, bin_episodes: int) -> np.ndarray:
    """Label episodes by bin: 0 stays 0 (zero-shot), ``e > 0`` goes to ``ceil(e / w) * w``.

    Args:
        episodes: shape ``(n,)``, training episodes at the evaluation points.
        bin_episodes: bin width ``w`` in episodes.

    Returns:
        Shape ``(n,)``, the right edge of each episode's bin.
    """
    if bin_episodes < 1:
        raise ValueError(f"bin_episodes must be >= 1, got {bin_episodes}")
    e = np.asarray(episodes, dtype=np.int64)
    return np.where(e <= 0, 0, -(-e // bin_episodes) * bin_episodes)


def _default_bin(rows: pd.DataFrame) -> int:
    """The widest median evaluation interval of any run: each run has a point in most bins."""
    widths = []
    for _, g in rows.groupby("run_dir"):
        eps = np.unique(g["episode"].to_numpy())
        if len(eps) > 1:
            widths.append(float(np.median(np.diff(eps))))
    return max(1, math.ceil(max(widths))) if widths else 1


def align_curves(
    rows: pd.DataFrame, value: str = "success_rate", bin_episodes: int | None = None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Runs' curves as one matrix over a common episode axis.

    If every run evaluated at the same episodes, those episodes are the axis. Otherwise the
    episodes are binned with :func:`episode_bins` (width ``bin_episodes``, default the
    widest median evaluation interval of any run), a run's value in a bin is the mean of
    its points there, and only bins where every run has a value are kept (a run that
    stopped early shortens the axis rather than biasing the tail). Episode 0, the
    controller's zero-shot evaluation, is always its own bin.

    Args:
        rows: metrics rows of one group (e.g. one variant, uncertainty and split), with
            ``run_dir``, ``episode`` and ``value``.
        value: the column to align.
        bin_episodes: force binning with this width, even when the schedules agree.

    Returns:
        ``(episodes, scores, run_dirs)``: episodes of shape ``(E,)``, scores of shape
        ``(num_runs, E)`` without NaN, and the runs in row order.
    """
    table = rows.pivot_table(index="run_dir", columns="episode", values=value, aggfunc="mean")
    if bin_episodes is None and not table.isna().to_numpy().any():
        return table.columns.to_numpy(), table.to_numpy(dtype=np.float64), list(table.index)
    width = bin_episodes if bin_episodes is not None else _default_bin(rows)
    binned = rows.assign(_bin=episode_bins(rows["episode"].to_numpy(), width))
    table = binned.pivot_table(index="run_dir", columns="_bin", values=value, aggfunc="mean")
    table = table.dropna(axis=1, how="any")
    return table.columns.to_numpy(), table.to_numpy(dtype=np.float64), list(table.index)


CURVE_COLUMNS: tuple[str, ...] = (
    "uncertainty",
    "variant",
    "episode",
    "n_seeds",
    "center",
    "lower",
    "upper",
    "final",
)
"""Columns of :func:`summarize_curves`: ``center`` is the mean or IQM, ``lower``/``upper``
the error bar or interval bounds; ``final`` marks the final evaluation's point (a row of
its own, not a point of the curve: :func:`final_evaluations`)."""


def summarize_curves(
    metrics: pd.DataFrame,
    *,
    statistic: Literal["mean", "iqm"] = "mean",
    value: str = "success_rate",
    split: str = "eval",
    std_factor: float = 0.25,
    confidence: float = 0.95,
    n_bootstrap: int = 2000,
    rng: np.random.Generator | None = None,
    bin_episodes: int | None = None,
) -> pd.DataFrame:
    """Learning curves over seeds: one row per (uncertainty, variant, episode).

    Args:
        metrics: rows of :func:`load_metrics`.
        statistic: ``"mean"``: center = mean over seeds, bounds = mean -/+ ``std_factor``
            std. ``"iqm"``: center = IQM, bounds = the ``confidence`` stratified bootstrap
            interval (``n_bootstrap`` samples drawn from ``rng``).
        value: the metric, e.g. ``success_rate``.
        split: ``"eval"`` (the constant evaluation difficulty) or ``"train"``.
        std_factor: error bar half-width in stds (``"mean"`` only).
        confidence, n_bootstrap, rng: bootstrap settings (``"iqm"`` only; ``rng`` required).
        bin_episodes: see :func:`align_curves`.

    Returns:
        Columns :data:`CURVE_COLUMNS`; a group with one seed has ``lower == upper == center``.
        The final evaluations of the finished runs (:func:`final_evaluations`) are
        summarised apart, in rows with ``final`` True.
    """
    rows = metrics[metrics["split"] == split]
    if rows.empty:
        raise ResultsError(
            f"no rows with split '{split}' (have {sorted(metrics['split'].unique())})"
        )
    if statistic == "iqm" and rng is None:
        raise ValueError("statistic 'iqm' needs an rng for the bootstrap")
    final = final_evaluations(rows) if split == "eval" else pd.Series(False, index=rows.index)
    frames = []
    for (unc, variant), g in rows.groupby(["uncertainty", "variant"], sort=False):
        for is_final in (False, True):
            part = g[final.loc[g.index] == is_final]
            if part.empty:
                continue
            episodes, scores, _ = align_curves(part, value, bin_episodes)
            n = scores.shape[0]
            if statistic == "mean":
                center, err = stats.mean_std(scores, std_factor=std_factor)
                lower, upper = center - err, center + err
            elif n == 1:
                center = lower = upper = scores[0]
            else:
                assert rng is not None
                ci = stats.stratified_bootstrap_ci(
                    scores,
                    stats.iqm_per_condition,
                    rng=rng,
                    n_bootstrap=n_bootstrap,
                    confidence=confidence,
                )
                center, lower, upper = ci.point, ci.lower, ci.upper
            frames.append(
                pd.DataFrame(
                    {
                        "uncertainty": unc,
                        "variant": variant,
                        "episode": episodes,
                        "n_seeds": n,
                        "center": center,
                        "lower": lower,
                        "upper": upper,
                        "final": is_final,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)[list(CURVE_COLUMNS)]


def final_evaluations(rows: pd.DataFrame) -> pd.Series:
    """Which evaluation rows are a run's final evaluation (``scale.final_eval_episodes``
    episodes of the final policy, rfl/learn/trainer.py): the last evaluation row of each
    finished run (``finished``; all False without that column).

    Args:
        rows: evaluation rows of :func:`load_metrics` (``run_dir``, ``finished``), in file
            order.

    Returns:
        A boolean Series on ``rows``' index.
    """
    if "finished" not in rows.columns or rows.empty:
        return pd.Series(False, index=rows.index)
    last = rows.groupby("run_dir", sort=False).cumcount(ascending=False) == 0
    return last & rows["finished"].astype(bool)


def _hold(episodes: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Sample a step function (value holds from its episode on) at ``grid``; before the first
    record the first value holds. Shapes ``(n,)``, ``(n,)``, ``(G,)`` -> ``(G,)``."""
    order = np.argsort(episodes, kind="stable")
    e, v = episodes[order], values[order]
    idx = np.searchsorted(e, grid, side="right") - 1
    return v[np.clip(idx, 0, len(v) - 1)]


MAX_CURRICULUM_POINTS = 500
"""At most this many grid episodes per curriculum history (longer histories are resampled)."""


def summarize_curriculum(
    curriculum: pd.DataFrame, *, std_factor: float = 0.25, quantities: Sequence[str] = ()
) -> pd.DataFrame:
    """Curriculum difficulty over training: mean and band over seeds and training envs.

    Each (run, env) history is a step function of the episode (a difficulty holds until the
    env's next update). Per (uncertainty, variant) the histories are sampled on the union of
    their update episodes, up to the last episode every run reached, and averaged.

    Args:
        curriculum: rows of :func:`load_curriculum`.
        std_factor: band half-width in stds (the paper's Fig. 6: 0.25).
        quantities: columns to summarise; default ``pos_std`` and ``ori_std``.

    Returns:
        Columns ``uncertainty, variant, quantity, episode, n_seeds, n_histories, center,
        lower, upper`` (stds in m for ``pos_std``, rad for ``ori_std``).
    """
    if curriculum.empty:
        raise ResultsError("the curriculum table is empty: no run wrote curriculum.csv")
    quantities = list(quantities) or ["pos_std", "ori_std"]
    frames = []
    for (unc, variant), g in curriculum.groupby(["uncertainty", "variant"], sort=False):
        last = g.groupby("run_dir")["episode"].max().min()
        grid = np.unique(g.loc[g["episode"] <= last, "episode"].to_numpy())
        if len(grid) > MAX_CURRICULUM_POINTS:
            grid = np.unique(np.linspace(grid[0], grid[-1], MAX_CURRICULUM_POINTS).round())
        histories = list(g.groupby(["run_dir", "env_id"]))
        for q in quantities:
            samples = np.stack(
                [_hold(h["episode"].to_numpy(), h[q].to_numpy(float), grid) for _, h in histories]
            )
            center, err = stats.mean_std(samples, std_factor=std_factor)
            frames.append(
                pd.DataFrame(
                    {
                        "uncertainty": unc,
                        "variant": variant,
                        "quantity": q,
                        "episode": grid,
                        "n_seeds": g["run_dir"].nunique(),
                        "n_histories": len(histories),
                        "center": center,
                        "lower": center - err,
                        "upper": center + err,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def curriculum_bounds(conf_dir: str | Path = CONF_DIR) -> tuple[float, float]:
    """The adaptive curriculum's success-rate bounds ``(lower, upper)``.

    Read from ``<conf_dir>/curriculum/adaptive.yaml`` (keys ``lower``, ``upper``); the
    paper's :data:`SUCCESS_RATE_BOUNDS` when that file or those keys are absent.
    """
    path = Path(conf_dir) / "curriculum" / "adaptive.yaml"
    if not path.is_file():
        return SUCCESS_RATE_BOUNDS
    cfg = OmegaConf.load(path)
    lower, upper = cfg.get("lower"), cfg.get("upper")
    if lower is None or upper is None:
        return SUCCESS_RATE_BOUNDS
    return float(lower), float(upper)


def table1_data(
    conf_dir: str | Path | None = None,
    uncertainties: Sequence[str] = UNCERTAINTY_ORDER,
    success_bounds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Table I (adaptive domain randomisation parameters) from ``conf/uncertainty/*.yaml``.

    Args:
        conf_dir: the config folder; default :data:`CONF_DIR`.
        uncertainties: the columns, each a file ``uncertainty/<name>.yaml`` (its ``defaults``
            key is dropped).
        success_bounds: the curriculum's success-rate bounds (lower, upper); default
            :func:`curriculum_bounds` of ``conf_dir``.

    Returns:
        Index ``(quantity, stage)``: ``("pos_std_m" | "ori_std_rad", "initial" | "eval" |
        "increment")`` and ``("success_rate_bounds", "")``; one column per uncertainty.
        Stds are floats (m, rad); the bounds are ``(lower, upper)`` tuples.
    """
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    bounds = success_bounds if success_bounds is not None else curriculum_bounds(conf)
    index = [
        (quantity, stage)
        for quantity in ("pos_std_m", "ori_std_rad")
        for stage in ("initial", "eval", "increment")
    ] + [("success_rate_bounds", "")]
    columns: dict[str, list[Any]] = {}
    for name in uncertainties:
        path = conf / "uncertainty" / f"{name}.yaml"
        if not path.is_file():
            raise ResultsError(f"uncertainty config '{path}' does not exist")
        cfg = OmegaConf.to_container(OmegaConf.load(path))
        if not isinstance(cfg, dict):
            raise ResultsError(f"uncertainty config '{path}' is not a mapping")
        cfg.pop("defaults", None)
        try:
            values: list[Any] = [
                float(cfg[stage][axis])
                for axis in ("pos", "ori")
                for stage in ("initial", "eval", "increment")
            ]
        except (KeyError, TypeError) as exc:
            raise ResultsError(f"uncertainty config '{path}' lacks {exc}") from exc
        columns[name] = [*values, tuple(bounds)]
    return pd.DataFrame(
        columns, index=pd.MultiIndex.from_tuples(index, names=["quantity", "stage"])
    )
