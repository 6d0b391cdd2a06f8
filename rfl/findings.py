"""``python -m rfl.findings RESULTS_CSV``: the paper's findings read from a collected sweep.

For Fig. 3 and Fig. 5 sweeps (F1-F5): per finding, the seeds both variants have, each
variant's mean score, the per-seed paired differences (better - worse) of the mean success
over the last fifth of training (``late``) and of the final policy (``final``), the mean
difference with its 95 % bootstrap interval over seeds, and the verdict (reproduced, not
reproduced, inconclusive) read from the ``late`` interval; then one line per finding with
its comparisons' verdicts combined (F1 and F4 hold several). For the Fig. 7 protocol sweep
(``--protocol``, F6): each seed's final trials and all seeds pooled, with Clopper-Pearson
95 % intervals, against the paper's 0.92. Definitions: :mod:`rfl.analysis.findings`.

Prints a Markdown table; ``--out FILE.csv`` also writes the numbers.

Exit status: 0 written, 2 a missing or unreadable table, or no finding it can compare.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from rfl.analysis.findings import findings_table, overall_verdicts, protocol_table


def _markdown(table: pd.DataFrame, protocol: bool) -> str:
    if protocol:
        head = "| seed | successes / trials | success | 95 % interval | verdict (paper 0.92) |"
        lines = [head, "|---|---|---|---|---|"]
        for r in table.itertuples():
            lines.append(
                f"| {r.seed} | {r.successes} / {r.trials} | {r.success:.2f} | "
                f"[{r.ci_low:.2f}, {r.ci_high:.2f}] | {r.verdict} |"
            )
        return "\n".join(lines)
    head = (
        "| finding | setting | better - worse | seeds | late: means | late: per-seed differences"
        " | late: mean difference [95 % CI] | final: per-seed differences"
        " | final: mean difference [95 % CI] | verdict |"
    )
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for r in table.itertuples():
        lines.append(
            f"| {r.finding} | {r.uncertainty} | {r.better} - {r.worse} | "
            f"{r.seeds} ({r.seed_list}) | "
            f"{_means(r.better_late, r.worse_late)} | {r.diff_late or '-'} | "
            f"{_interval(r.mean_diff_late, r.ci_low_late, r.ci_high_late)} | "
            f"{r.diff_final or '-'} | "
            f"{_interval(r.mean_diff_final, r.ci_low_final, r.ci_high_final)} | "
            f"{r.verdict} |"
        )
    return "\n".join(lines)


def _means(better: float, worse: float) -> str:
    return "-" if math.isnan(better) else f"{better:.2f} vs {worse:.2f}"


def _interval(point: float, low: float, high: float) -> str:
    return "-" if math.isnan(point) else f"{point:+.3f} [{low:+.3f}, {high:+.3f}]"


def _overall_markdown(overall: pd.DataFrame) -> str:
    lines = [
        "| finding | comparisons | reproduced | not reproduced | inconclusive | overall |",
        "|---|---|---|---|---|---|",
    ]
    for r in overall.to_dict("records"):
        lines.append(
            f"| {r['finding']} | {r['comparisons']} | {r['reproduced']} | "
            f"{r['not reproduced']} | {r['inconclusive']} | {r['overall']} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rfl.findings",
        description=(__doc__ or "").split("\n\n")[1],
        epilog="Exit status: 0 written, 2 a missing table or nothing to compare.",
    )
    parser.add_argument("results", metavar="RESULTS_CSV", help="a results.csv of rfl.collect")
    parser.add_argument("--protocol", action="store_true", help="Fig. 7's F6 instead of F1-F5")
    parser.add_argument("--out", metavar="FILE.csv", help="also write the table as CSV")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap random seed")
    args = parser.parse_args(argv)
    path = Path(args.results)
    try:
        results = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        print(f"rfl.findings: cannot read {path}: {exc}", file=sys.stderr)
        return 2
    missing = {"split", "seed", "episode", "success_rate", "episodes", "run_dir"} - set(results)
    missing |= set() if args.protocol else {"uncertainty", "variant"} - set(results)
    if missing:
        print(f"rfl.findings: {path} lacks columns {sorted(missing)}", file=sys.stderr)
        return 2
    table = protocol_table(results) if args.protocol else findings_table(results, args.seed)
    if table.empty:
        print(
            f"rfl.findings: {path} has no pair of variants that a finding compares", file=sys.stderr
        )
        return 2
    print(_markdown(table, args.protocol))
    if not args.protocol:
        print("\n" + _overall_markdown(overall_verdicts(table)))
    if args.out:
        table.to_csv(args.out, index=False, float_format="%.6g")
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
