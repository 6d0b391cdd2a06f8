"""The checks of a sweep before its runs become one table: the kinds of problem, and each found.

:func:`check_results` reports duplicate and missing seeds, provenance that differs between
runs (commits, dirty trees, package versions, absent files) and unfinished runs, each as an
:class:`Issue` of a kind of :data:`ALLOW_FLAGS`; :func:`rfl.analysis.collection.collect`
refuses a sweep with an issue of a kind not allowed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import pandas as pd

from rfl.analysis.schema import DONE_FILE, METRICS_FILE, PLAN_FILE, PROVENANCE_FILE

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


def runs_per_group(df: pd.DataFrame) -> pd.DataFrame:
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


def format_seeds(seeds: Iterable[int]) -> str:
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
                    f"{format_seeds(gaps)} of 0..{max(seeds)}",
                )
            )
    if len({frozenset(s) for s in sets.values()}) > 1:
        union = set().union(*sets.values())
        detail = "; ".join(
            f"'{v}'/'{u}' lacks {format_seeds(union - s)}"
            for (v, u), s in sorted(sets.items())
            if s != union
        )
        issues.append(
            Issue(
                "missing_seeds",
                f"variant/uncertainty groups have different seed sets (all seeds "
                f"{format_seeds(union)}): {detail}",
            )
        )
    return issues


def starts(record: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """Every start of a run, oldest first, from its ``provenance.json`` (a resumed run lists
    its earlier starts under ``earlier_starts``)."""
    return [*record.get("earlier_starts", []), record]


def start_commits(record: Mapping[str, Any]) -> list[str]:
    """The git commits a run was started and resumed at, oldest first, each once."""
    return list(dict.fromkeys(str(s.get("git_commit", "<unknown>")) for s in starts(record)))


def resumed_across_commits(
    provenance: Mapping[str, Mapping[str, Any]], run_dirs: Iterable[str]
) -> dict[str, list[str]]:
    """The runs that ran at more than one commit, with those commits, oldest first."""
    commits = {r: start_commits(provenance[r]) for r in run_dirs}
    return {r: c for r, c in commits.items() if len(c) > 1}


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
        for commit in start_commits(provenance[r]):
            commits.setdefault(commit, []).append(r)
    if len(commits) > 1:
        detail = "; ".join(
            f"{c} ({len(rs)} run(s), e.g. {rs[0]})" for c, rs in sorted(commits.items())
        )
        resumed = resumed_across_commits(provenance, present)
        if resumed:
            detail += f"; resumed at another commit: {', '.join(resumed)}"
        issues.append(Issue("mixed_commits", f"runs come from {len(commits)} commits: {detail}"))
    dirty = tuple(
        r for r in present if any(start.get("git_dirty", False) for start in starts(provenance[r]))
    )
    if dirty:
        issues.append(
            Issue(
                "dirty",
                f"{len(dirty)} run(s) were made from a dirty git tree: {', '.join(dirty)}",
                dirty,
            )
        )
    for name, versions in sorted(package_versions(provenance, present).items()):
        if len(versions) > 1:
            detail = ", ".join(f"{v} ({n} run(s))" for v, n in sorted(versions.items()))
            issues.append(Issue("mixed_versions", f"package '{name}' has versions {detail}"))
    return issues


def package_versions(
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
        df: rows of :func:`rfl.analysis.loading.load_metrics` (needs ``run_dir``,
            ``variant``, ``uncertainty``, ``seed``; ``finished`` when unfinished runs are to
            be flagged).
        provenance: :func:`rfl.analysis.loading.load_provenance`'s mapping, keyed by
            ``run_dir``.
        planned: the runs the sweep was launched for
            (:func:`rfl.analysis.loading.load_plan`: ``run_dir`` -> seed); one absent from
            ``df`` is a missing seed (even the highest, which leaves no gap).

    Returns:
        Issues of the kinds of :data:`ALLOW_FLAGS`: duplicate seeds, missing seeds (gaps in
        0..n or seed sets that differ between variant/uncertainty groups), provenance
        (missing files, mixed commits, dirty trees, mixed package versions) and unfinished
        runs. Empty when the sweep is clean.
    """
    runs = runs_per_group(df)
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
                f"{format_seeds(seeds)}) have no {METRICS_FILE}: {detail}{more}",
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


def describe(metrics: pd.DataFrame) -> str:
    """A short human summary: runs, variants, seeds per variant and uncertainty."""
    runs = runs_per_group(metrics)
    lines = [f"runs: {len(runs)}", f"variants: {', '.join(sorted(runs['variant'].unique()))}"]
    for (v, u), g in runs.groupby(["variant", "uncertainty"]):
        seeds = sorted(int(s) for s in g["seed"])
        lines.append(f"  {v} / {u}: {len(seeds)} seed(s) {format_seeds(seeds)}")
    return "\n".join(lines)
