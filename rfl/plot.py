"""``python -m rfl.plot FIGURE RESULTS``: draw one of the paper's figures from collected runs.

FIGURE is one of:

  fig3    success rate against training episodes, mean over seeds, error bars 0.5 std
  fig5    the same with error bars 0.25 std (the paper's Fig. 5), a panel per uncertainty
  iqm     the same curves as IQM over seeds with 95 % stratified bootstrap intervals
  fig6    curriculum history of the training envs (pos_std, ori_std), bands 0.25 std
  fig7    the hardware protocol: tilt std of the curriculum and the training success over
          its windows, 0.5 std, with the final evaluation success
  table1  Table I, the curriculum parameters of conf/uncertainty/*.yaml (needs no RESULTS)

RESULTS is a results.csv written by ``python -m rfl.collect`` (fig6 and fig7 then also read the
results_curriculum.csv beside it) or a sweep directory, which is collected in memory with
the same checks as rfl.collect. Writes OUT/FIGURE.png, OUT/FIGURE.pdf and OUT/FIGURE.csv
(the numbers drawn).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from rfl.analysis import figures, summaries
from rfl.analysis.collection import collect
from rfl.analysis.findings import pooled_trials
from rfl.analysis.loading import load_results
from rfl.analysis.schema import ResultsError
from rfl.analysis.table1 import table1_data
from rfl.collect import add_allow_arguments, allowed_kinds


@dataclass(frozen=True)
class FigureSpec:
    """How to make one figure: its summary from the loaded tables, and how to draw it."""

    summarize: Callable[[argparse.Namespace, pd.DataFrame, pd.DataFrame | None], pd.DataFrame]
    draw: Callable[[argparse.Namespace, pd.DataFrame], Figure]
    needs_results: bool = True


def _curves(std_factor: float) -> FigureSpec:
    def summarize(args: argparse.Namespace, metrics: pd.DataFrame, _: object) -> pd.DataFrame:
        return summaries.summarize_curves(
            metrics, split=args.split, std_factor=std_factor, bin_episodes=args.bin_episodes
        )

    def draw(args: argparse.Namespace, summary: pd.DataFrame) -> Figure:
        title = f"mean, error bars {std_factor:g} std"
        return figures.draw_curves(summary, shaded=False, split=args.split, title=title)

    return FigureSpec(summarize, draw)


def _iqm_summary(args: argparse.Namespace, metrics: pd.DataFrame, _: object) -> pd.DataFrame:
    return summaries.summarize_curves(
        metrics,
        statistic="iqm",
        split=args.split,
        n_bootstrap=args.n_bootstrap,
        rng=np.random.default_rng(args.seed),
        bin_episodes=args.bin_episodes,
    )


def _iqm_draw(args: argparse.Namespace, summary: pd.DataFrame) -> Figure:
    title = "IQM, 95% stratified bootstrap CI"
    return figures.draw_curves(summary, shaded=True, split=args.split, title=title)


def _fig6_summary(
    args: argparse.Namespace, _: pd.DataFrame, curriculum: pd.DataFrame | None
) -> pd.DataFrame:
    if curriculum is None:
        raise ResultsError(
            f"fig6 needs the curriculum table: '{args.results}' has no "
            "results_curriculum.csv beside it; pass the sweep directory instead"
        )
    return summaries.summarize_curriculum(curriculum, std_factor=0.25)


def _fig6_draw(_: argparse.Namespace, summary: pd.DataFrame) -> Figure:
    return figures.draw_curriculum(summary, title="curriculum of the training envs, 0.25 std")


def _fig7_summary(
    args: argparse.Namespace, metrics: pd.DataFrame, curriculum: pd.DataFrame | None
) -> pd.DataFrame:
    """Fig. 7: the tilt std of the curriculum and the training success rate over its windows
    (0.5 std bands over seeds and training envs), plus the final evaluation success (the
    hardware protocol's 25 trials per seed, pooled, with their Clopper-Pearson 95 % interval)."""
    if curriculum is None:
        raise ResultsError(
            f"fig7 needs the curriculum table: '{args.results}' has no "
            "results_curriculum.csv beside it; pass the sweep directory instead"
        )
    columns = ["uncertainty", "variant", "quantity", "episode", "n_seeds", "center"]
    parts = []
    if not curriculum.empty:  # runs shorter than one window (scale=smoke) have no history
        history = summaries.summarize_curriculum(
            curriculum, std_factor=0.5, quantities=["ori_std", "success_rate"]
        )
        history["quantity"] = history["quantity"].replace({"success_rate": "train_success"})
        parts.append(history[[*columns, "lower", "upper"]])
    evals = metrics[metrics["split"] == "eval"]
    last = evals[summaries.final_evaluations(evals)]
    if last.empty:  # no finished run: each run's last evaluation point
        last = evals[evals["episode"] == evals.groupby("run_id")["episode"].transform("max")]
    # Every seed's trials pooled, with their Clopper-Pearson 95 % interval.
    rows = []
    for (unc, variant), group in last.groupby(["uncertainty", "variant"]):
        trials = pooled_trials(group)
        trials["center"] = trials.pop("success")
        rows.append({"uncertainty": unc, "variant": variant, "n_seeds": group["seed"].nunique()})
        rows[-1].update(trials)
    final = pd.DataFrame(rows)
    parts.append(final.assign(quantity="final_eval_success", episode=last["episode"].max()))
    out = pd.concat(parts, ignore_index=True)
    return out.reindex(columns=[*columns, "lower", "upper", "successes", "trials"])


def _fig7_draw(_: argparse.Namespace, summary: pd.DataFrame) -> Figure:
    return figures.protocol_figure(summary)


def _table1_summary(args: argparse.Namespace, *_: object) -> pd.DataFrame:
    return table1_data(args.conf)


def _table1_draw(_: argparse.Namespace, data: pd.DataFrame) -> Figure:
    return figures.table1(data)


FIGURES: dict[str, FigureSpec] = {
    "fig3": _curves(std_factor=0.5),
    "fig5": _curves(std_factor=0.25),
    "iqm": FigureSpec(_iqm_summary, _iqm_draw),
    "fig6": FigureSpec(_fig6_summary, _fig6_draw),
    "fig7": FigureSpec(_fig7_summary, _fig7_draw),
    "table1": FigureSpec(_table1_summary, _table1_draw, needs_results=False),
}


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    parser = argparse.ArgumentParser(
        prog="python -m rfl.plot",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("figure", metavar="FIGURE", choices=list(FIGURES), help=", ".join(FIGURES))
    parser.add_argument(
        "results", metavar="RESULTS", nargs="?", help="results.csv or a sweep directory"
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="output folder (default: a 'figures' folder beside RESULTS, or ./figures)",
    )
    parser.add_argument(
        "--split", choices=["eval", "train"], default="eval", help="curves of this split"
    )
    parser.add_argument(
        "--bin-episodes",
        type=int,
        metavar="N",
        help="bin evaluation episodes N wide (default: exact episodes when every seed shares "
        "the schedule, else bins as wide as the widest evaluation interval)",
    )
    parser.add_argument(
        "--n-bootstrap", type=int, default=2000, metavar="N", help="bootstrap samples (iqm)"
    )
    parser.add_argument("--seed", type=int, default=0, help="bootstrap random seed (iqm)")
    parser.add_argument(
        "--conf", metavar="DIR", help="config folder for table1 (default: the project's conf/)"
    )
    add_allow_arguments(parser)
    return parser


def load(path: Path, allow: Sequence[str]) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """The metrics and curriculum tables of RESULTS: a sweep directory (collected in memory
    with the checks of ``rfl.collect``) or a ``results.csv`` (its curriculum table beside it)."""
    if path.is_dir():
        collected = collect(path, allow=allow, write=False)
        return collected.metrics, collected.curriculum
    return load_results(path)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status (0 written, 1 refused or failed, 2 usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    spec = FIGURES[args.figure]
    metrics = curriculum = None
    out_dir = Path("figures")
    if args.results is not None:
        path = Path(args.results)
        if not path.exists():
            parser.error(f"RESULTS '{path}' does not exist (a results.csv or a sweep directory)")
        out_dir = (path if path.is_dir() else path.parent) / "figures"
    if args.results is not None and spec.needs_results:
        try:
            metrics, curriculum = load(path, allowed_kinds(args))
        except ResultsError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    elif spec.needs_results:
        parser.error(f"{args.figure} needs RESULTS (a results.csv or a sweep directory)")
    if args.out is not None:
        out_dir = Path(args.out)
    try:
        summary = spec.summarize(args, metrics, curriculum)  # type: ignore[arg-type]
    except ResultsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    fig = spec.draw(args, summary)
    stem = out_dir / args.figure
    written = figures.save(fig, stem)
    table = stem.with_name(stem.name + ".csv")
    summary.to_csv(table, index=args.figure == "table1")
    for p in [*written, table]:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
