"""The paper's figures, drawn from the summaries of :mod:`rfl.analysis.results`.

Figures are built as ``matplotlib.figure.Figure`` objects on the Agg canvas, without pyplot
(no global figure registry, no display needed). Each function returns the figure; the
numbers it draws come from a ``summarize_*`` function, so they can be written beside it.

- :func:`learning_curves`: success rate against training episodes, mean over seeds with
  ``std_factor`` std error bars (Fig. 3: 0.5, Fig. 5: 0.25), one panel per uncertainty.
- :func:`iqm_curves`: the same with the IQM and shaded stratified bootstrap intervals.
- :func:`curriculum_histories`: Fig. 6, the training difficulty (pos_std, ori_std) over time.
- :func:`table1`: Table I rendered from the uncertainty configs.

:func:`save` writes a figure as PNG and PDF.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rfl.analysis import results

PANEL_SIZE_IN = (4.0, 3.2)
"""Width and height of one panel, inches."""

DPI = 150

UNCERTAINTY_TITLES: dict[str, str] = {
    "position": "position uncertainty",
    "orientation": "orientation uncertainty",
    "both": "position and orientation uncertainty",
}

QUANTITY_LABELS: dict[str, str] = {
    "pos_std": "position std (m)",
    "ori_std": "orientation std (rad)",
}


def new_figure(n_panels: int, *, sharey: bool = True) -> tuple[Figure, list[Axes]]:
    """A figure with ``n_panels`` panels in one row, on the Agg canvas."""
    n = max(1, n_panels)
    fig = Figure(figsize=(PANEL_SIZE_IN[0] * n, PANEL_SIZE_IN[1]), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, n, sharey=sharey, squeeze=False)[0]
    return fig, list(axes)


def variant_colors(variants: Sequence[str]) -> dict[str, str]:
    """A fixed colour per variant (sorted names, tab10), the same in every panel."""
    return {v: f"C{i % 10}" for i, v in enumerate(sorted(set(variants)))}


def save(fig: Figure, path_stem: str | Path) -> list[Path]:
    """Write ``<path_stem>.png`` and ``<path_stem>.pdf`` (parents created); return both paths."""
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")]
    for path in paths:
        fig.savefig(path, dpi=DPI)
    return paths


def _style_curve_axes(ax: Axes, uncertainty: str, split: str, first: bool) -> None:
    ax.set_title(UNCERTAINTY_TITLES.get(uncertainty, uncertainty))
    ax.set_xlabel("training episodes")
    if first:
        ax.set_ylabel(f"success rate ({split})")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)


def draw_curves(
    summary: pd.DataFrame, *, shaded: bool, split: str = "eval", title: str = ""
) -> Figure:
    """Draw :func:`results.summarize_curves` rows: a panel per uncertainty, a line per variant.

    ``shaded`` fills ``[lower, upper]``; otherwise draws error bars. A variant with one
    seed gets a plain line.
    """
    uncs = results.uncertainty_order(summary["uncertainty"])
    colors = variant_colors(list(summary["variant"]))
    fig, axes = new_figure(len(uncs))
    for i, (ax, unc) in enumerate(zip(axes, uncs, strict=True)):
        panel = summary[summary["uncertainty"] == unc]
        for variant in sorted(panel["variant"].unique()):
            c = panel[panel["variant"] == variant].sort_values("episode")
            x, y = c["episode"].to_numpy(), c["center"].to_numpy()
            color = colors[variant]
            if int(c["n_seeds"].iloc[0]) < 2:
                ax.plot(x, y, "o-", ms=3, color=color, label=f"{variant} (1 seed)")
            elif shaded:
                ax.plot(x, y, "o-", ms=3, color=color, label=variant)
                ax.fill_between(x, c["lower"], c["upper"], color=color, alpha=0.25, lw=0)
            else:
                yerr = np.vstack([y - c["lower"].to_numpy(), c["upper"].to_numpy() - y])
                ax.errorbar(x, y, yerr=yerr, fmt="o-", ms=3, capsize=2, color=color, label=variant)
        _style_curve_axes(ax, unc, split, first=i == 0)
    axes[0].legend(fontsize="small", loc="best")
    fig.suptitle(title, fontsize="medium")
    return fig


def learning_curves(
    metrics: pd.DataFrame,
    *,
    std_factor: float = 0.25,
    split: str = "eval",
    bin_episodes: int | None = None,
    title: str | None = None,
) -> Figure:
    """Success rate against training episodes, mean over seeds with ``std_factor`` std bars.

    The first point of each curve (episode 0) is the controller alone, zero-shot. Episodes
    are aligned across seeds by :func:`results.align_curves`.

    Args:
        metrics: rows of :func:`results.load_metrics`.
        std_factor: error bar half-width in stds (Fig. 3: 0.5, Fig. 5: 0.25).
        split: ``"eval"`` or ``"train"``.
        bin_episodes: see :func:`results.align_curves`.
        title: the figure title; default names the statistic.
    """
    summary = results.summarize_curves(
        metrics, statistic="mean", split=split, std_factor=std_factor, bin_episodes=bin_episodes
    )
    title = title or f"mean over seeds, error bars {std_factor:g} std"
    return draw_curves(summary, shaded=False, split=split, title=title)


def iqm_curves(
    metrics: pd.DataFrame,
    *,
    rng: np.random.Generator,
    split: str = "eval",
    confidence: float = 0.95,
    n_bootstrap: int = 2000,
    bin_episodes: int | None = None,
    title: str | None = None,
) -> Figure:
    """Success rate against episodes: IQM over seeds, shaded stratified bootstrap interval.

    Args:
        metrics: rows of :func:`results.load_metrics`.
        rng: the bootstrap's random generator.
        split, bin_episodes: as in :func:`learning_curves`.
        confidence, n_bootstrap: the interval's coverage and sample count.
        title: the figure title; default names the statistic.
    """
    summary = results.summarize_curves(
        metrics,
        statistic="iqm",
        split=split,
        confidence=confidence,
        n_bootstrap=n_bootstrap,
        rng=rng,
        bin_episodes=bin_episodes,
    )
    title = title or f"IQM over seeds, {confidence:.0%} stratified bootstrap CI"
    return draw_curves(summary, shaded=True, split=split, title=title)


def curriculum_panels(summary: pd.DataFrame) -> list[tuple[str, str]]:
    """The (uncertainty, quantity) panels of Fig. 6: each quantity that is not always zero.

    With Table I this gives position/pos_std, orientation/ori_std, both/pos_std, both/ori_std.
    """
    panels = []
    for unc in results.uncertainty_order(summary["uncertainty"]):
        for q in QUANTITY_LABELS:
            rows = summary[(summary["uncertainty"] == unc) & (summary["quantity"] == q)]
            if not rows.empty and np.any(rows["center"].to_numpy() != 0.0):
                panels.append((unc, q))
    return panels


def curriculum_histories(
    curriculum: pd.DataFrame, *, std_factor: float = 0.25, title: str | None = None
) -> Figure:
    """Fig. 6: training-env difficulty against episodes, mean over seeds and envs.

    One panel per (uncertainty, quantity) that varies (:func:`curriculum_panels`), one line
    per variant with a ``std_factor`` std band.

    Args:
        curriculum: rows of :func:`results.load_curriculum`.
        std_factor: band half-width in stds (the paper: 0.25).
        title: the figure title.
    """
    summary = results.summarize_curriculum(curriculum, std_factor=std_factor)
    return draw_curriculum(
        summary, title=title or f"curriculum of the training envs, bands {std_factor:g} std"
    )


def draw_curriculum(summary: pd.DataFrame, *, title: str = "") -> Figure:
    """Draw :func:`results.summarize_curriculum` rows: a panel per (uncertainty, quantity)."""
    panels = curriculum_panels(summary) or [
        (u, "pos_std") for u in results.uncertainty_order(summary["uncertainty"])
    ]
    colors = variant_colors(list(summary["variant"]))
    fig, axes = new_figure(len(panels), sharey=False)
    for ax, (unc, q) in zip(axes, panels, strict=True):
        panel = summary[(summary["uncertainty"] == unc) & (summary["quantity"] == q)]
        for variant in sorted(panel["variant"].unique()):
            c = panel[panel["variant"] == variant].sort_values("episode")
            x, color = c["episode"].to_numpy(), colors[variant]
            ax.plot(x, c["center"], color=color, label=variant)
            if int(c["n_histories"].iloc[0]) > 1:
                ax.fill_between(x, c["lower"], c["upper"], color=color, alpha=0.25, lw=0)
        ax.set_title(UNCERTAINTY_TITLES.get(unc, unc))
        ax.set_xlabel("training episodes")
        ax.set_ylabel(QUANTITY_LABELS[q])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small", loc="best")
    fig.suptitle(title, fontsize="medium")
    return fig


def protocol_figure(summary: pd.DataFrame) -> Figure:
    """Fig. 7 from ``rfl.plot``'s fig7 summary: the tilt std the curriculum reached and the
    training success rate against episodes (mean over seeds, bands), the final evaluation
    success in the title."""
    fig, (ax_tilt, ax_success) = new_figure(2, sharey=False)
    for ax, quantity, label in (
        (ax_tilt, "ori_std", "orientation std (rad)"),
        (ax_success, "train_success", "training success rate (window)"),
    ):
        rows = summary[summary["quantity"] == quantity].sort_values("episode")
        x = rows["episode"].to_numpy()
        ax.plot(x, rows["center"], "o-", ms=3, color="C0")
        ax.fill_between(x, rows["lower"], rows["upper"], color="C0", alpha=0.25, lw=0)
        if rows.empty:
            ax.text(0.5, 0.5, "no curriculum window ended", ha="center", transform=ax.transAxes)
        ax.set_xlabel("training episodes")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax_success.set_ylim(-0.02, 1.02)
    final = summary[summary["quantity"] == "final_eval_success"]
    title = "hardware protocol in simulation, bands 0.5 std"
    if not final.empty:
        row = final.iloc[0]
        seeds = int(row["n_seeds"])
        title += (
            f"\nfinal evaluation success {row['center']:.2f} "
            f"({seeds} seed{'s' if seeds != 1 else ''}; the paper, on the robot: 0.92)"
        )
    fig.suptitle(title, fontsize="medium")
    return fig


TABLE1_COLUMN_LABELS: dict[str, str] = {
    "position": "Only\nposition",
    "orientation": "Only\norientation",
    "both": "Both\nunc. types",
}
TABLE1_QUANTITY_LABELS: dict[str, str] = {
    "pos_std_m": "Position std (m)",
    "ori_std_rad": "Orientation std (rad)",
    "success_rate_bounds": "Success rate bounds",
}
TABLE1_STAGE_LABELS: dict[str, str] = {
    "initial": "Initial",
    "eval": "Evaluation",
    "increment": "Increment",
    "": "",
}


def _cell(value: object) -> str:
    """A Table I cell: ``0.007``, ``0``, or ``[0.6, 0.7]`` for the bounds."""
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return f"{float(value):g}"  # type: ignore[arg-type]


def table1_cells(data: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Header and body of Table I: quantity (shown once per group), stage, one column per
    uncertainty of :func:`results.table1_data`."""
    header = ["Parameter", "", *[TABLE1_COLUMN_LABELS.get(c, c) for c in data.columns]]
    body, previous = [], None
    for (quantity, stage), row in zip(data.index, data.itertuples(index=False), strict=True):
        label = TABLE1_QUANTITY_LABELS.get(quantity, quantity) if quantity != previous else ""
        previous = quantity
        body.append([label, TABLE1_STAGE_LABELS.get(stage, stage), *[_cell(v) for v in row]])
    return header, body


def table1(data: pd.DataFrame | None = None) -> Figure:
    """Table I as a matplotlib table.

    Args:
        data: :func:`results.table1_data`'s frame; default reads ``conf/``.
    """
    data = results.table1_data() if data is None else data
    header, body = table1_cells(data)
    fig = Figure(figsize=(7.5, 3.2), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.axis("off")
    n_values = len(header) - 2
    widths = [0.28, 0.16, *[0.56 / max(1, n_values)] * n_values]
    table = ax.table(
        cellText=body, colLabels=header, colWidths=widths, cellLoc="center", bbox=[0, 0, 1, 0.92]
    )
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    for (r, _), cell in table.get_celld().items():
        if r == 0:
            cell.set_text_props(weight="bold")
    ax.set_title("Table I: adaptive domain randomisation parameters", fontsize=10)
    return fig
