"""The end of a sweep: collect its runs into one table and draw its figure.

Registered as a Hydra callback in ``conf/config.yaml``: when every job of ``rfl.run -m``
has finished, the sweep directory gets ``results.csv`` (``python -m rfl.collect``, with its
checks) and ``figures/<figure>.png|pdf|csv`` (``python -m rfl.plot``), where the figure is
the experiment preset's (``experiment.figure``), else ``fig5``'s learning curves; curve
figures also get their IQM version. A sweep with a failed job ends before this (exit 1).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

CURVE_FIGURES = ("fig3", "fig5")
ALLOWED = ("dirty",)  # a development tree: recorded in the provenance, not refused


class CollectAndPlot(Callback):
    """``on_multirun_end``: ``rfl.collect`` the sweep, then ``rfl.plot`` its figure."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from rfl.analysis.collection import collect
        from rfl.analysis.schema import ResultsError
        from rfl.plot import main as plot_main

        sweep_dir = Path(str(config.hydra.sweep.dir))
        figure = str(OmegaConf.select(config, "experiment.figure", default="") or "fig5")
        if figure == "table1":
            return  # rendered by its one job
        try:
            result = collect(sweep_dir, allow=list(ALLOWED))
        except ResultsError as error:
            print(f"[sweep] not collected: {error}", file=sys.stderr)
            if error.summary:
                print(error.summary, file=sys.stderr)
            print(
                f"[sweep] see `python -m rfl.collect {sweep_dir} --help` to accept a problem",
                file=sys.stderr,
            )
            return
        for path in result.written:
            print(f"[sweep] wrote {path}", file=sys.stderr)
        table = sweep_dir / "results.csv"
        names = [figure, "iqm"] if figure in CURVE_FIGURES else [figure]
        for name in names:
            status = plot_main([name, str(table), "--out", str(sweep_dir / "figures")])
            if status != 0:
                print(f"[sweep] rfl.plot {name} failed (exit {status})", file=sys.stderr)
