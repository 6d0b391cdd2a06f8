"""``python -m rfl.collect SWEEP_DIR``: gather a sweep's runs into one checked results table.

Finds every run directory (one holding ``metrics.csv``) under ``SWEEP_DIR``, checks the
runs together and writes ``results.csv``, ``results_curriculum.csv``,
``results_provenance.json`` (the commit(s), package versions and seeds behind the table)
and ``results_runs.csv`` (one row per run: :mod:`rfl.analysis.runs`).
It refuses, listing every problem and exiting 1, when seeds are duplicated or missing (a
gap, seed sets that differ between variants, or a run the sweep was launched for that is
absent, as its ``sweep_plan.json`` shows: a missing highest seed leaves no gap), runs
come from different commits, dirty trees or package versions, or a run is unfinished;
each kind of problem can be accepted with its ``--allow-...`` flag, and is then recorded
in the provenance file.

Exit status: 0 written, 1 refused, 2 bad arguments or an unreadable sweep (a metrics cell
that is not a number, or a success rate outside [0, 1], is named with its file, line and
column).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rfl.analysis.checks import ALLOW_FLAGS, allow_flag, describe
from rfl.analysis.collection import collect
from rfl.analysis.schema import ResultsError


def add_allow_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one ``--allow-<kind>`` flag per kind of problem of ``check_results``."""
    group = parser.add_argument_group("accepting problems (each is recorded in the provenance)")
    for kind, meaning in ALLOW_FLAGS.items():
        group.add_argument(
            allow_flag(kind), dest=f"allow_{kind}", action="store_true", help=f"accept {meaning}"
        )


def allowed_kinds(args: argparse.Namespace) -> list[str]:
    """The problem kinds whose ``--allow-...`` flag was given."""
    return [kind for kind in ALLOW_FLAGS if getattr(args, f"allow_{kind}")]


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    parser = argparse.ArgumentParser(
        prog="python -m rfl.collect",
        description=(__doc__ or "").split("\n\nExit", 1)[0],
        epilog="Exit status: 0 written, 1 refused (problems listed), 2 bad arguments.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("sweep_dir", metavar="SWEEP_DIR", help="directory holding the run dirs")
    parser.add_argument(
        "--out",
        metavar="FILE",
        help="the results table to write (default SWEEP_DIR/results.csv); "
        "<stem>_curriculum.csv and <stem>_provenance.json go beside it",
    )
    parser.add_argument(
        "--finished-only",
        action="store_true",
        help="leave out runs without their DONE marker (a sweep still running or stopped); "
        "they are listed in the provenance",
    )
    add_allow_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        result = collect(
            args.sweep_dir,
            out=args.out,
            allow=allowed_kinds(args),
            finished_only=args.finished_only,
        )
    except ResultsError as exc:
        if exc.summary:
            print(exc.summary)
        print(f"error: {exc}", file=sys.stderr)
        return 1 if exc.issues else 2
    print(describe(result.metrics))
    left_out = result.provenance.get("left_out_unfinished", [])
    if left_out:
        print(f"left out {len(left_out)} unfinished runs: {', '.join(left_out)}")
    if result.issues:
        print(f"problems accepted: {len(result.issues)}")
        for issue in result.issues:
            print(f"  - {issue}")
    else:
        print("problems: none")
    for path in result.written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
