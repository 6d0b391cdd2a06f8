"""Reading a sweep from disk: its run directories, their tables and provenance, its plan.

:func:`load_metrics`, :func:`load_curriculum` and :func:`load_provenance` read every run
directory under a sweep (:func:`find_runs`) into one frame or mapping; :func:`load_results`
reads a table written by :func:`rfl.analysis.collection.collect` back. Each raises
:class:`rfl.analysis.schema.ResultsError` naming the file that does not fit
:mod:`rfl.analysis.schema`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rfl.analysis.schema import (
    CURRICULUM_COLUMNS,
    CURRICULUM_FILE,
    DONE_FILE,
    IDENTITY_COLUMNS,
    METRIC_COLUMNS,
    METRICS_FILE,
    NUMERIC_COLUMNS,
    PLAN_FILE,
    PROVENANCE_FILE,
    STRING_COLUMNS,
    ResultsError,
)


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

    Runs without the file are absent from the mapping
    (:func:`rfl.analysis.checks.check_results` flags them).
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
    """A ``results.csv`` written by :func:`rfl.analysis.collection.collect`, and its
    curriculum table if present.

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
