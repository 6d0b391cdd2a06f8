"""The paper's figures, drawn from the summaries of :mod:`rfl.analysis.summaries`.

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

from rfl.analysis import summaries
from rfl.analysis.findings import PAPER_PROTOCOL_SUCCESS
from rfl.analysis.schema import uncertainty_order
from rfl.analysis.table1 import table1_data

PANEL_SIZE_IN = (4.8, 3.8)
"""Width and height of one panel, inches."""

DPI = 200
"""Resolution of the PNG files (a panel is 960 x 760 pixels); the PDF is vector."""

VARIANT_NAMES: dict[str, str] = {
    "effort": "joint effort action",
    "wrench": "end-effector wrench",
    "joint_feedback": "joint position feedback",
    "pose_feedback": "end-effector pose feedback",
    "hybrid": "joint space hybrid",
    "scratch": "learning from scratch",
    "hybrid_fixed": "joint space hybrid (without curriculum)",
    "effort_b0": "joint effort action, b = 0",
    "effort_b10": "joint effort action, b = 10",
    "effort_b100": "joint effort action, b = 100",
    "effort_strict": "joint effort action, strict",
    "joint_feedback_preinsert": "joint position feedback",
}
"""The paper's names of the variants (Fig. 3 and Fig. 5 legends); others keep their name."""

VARIANT_STYLES: dict[str, tuple[str, str]] = {
    "effort": ("#1f77b4", "o"),
    "wrench": ("#ff7f0e", "s"),
    "joint_feedback": ("#2ca02c", "^"),
    "pose_feedback": ("#d62728", "v"),
    "hybrid": ("#9467bd", "D"),
    "scratch": ("#000000", "X"),
    "hybrid_fixed": ("#8c564b", "P"),
    "effort_b0": ("#1f77b4", "o"),
    "effort_b10": ("#17becf", "s"),
    "effort_b100": ("#bcbd22", "^"),
    "effort_strict": ("#ff7f0e", "v"),
    "joint_feedback_preinsert": ("#2ca02c", "D"),
}
"""A colour and marker per variant, the same in every figure: tab10 colours without its pink
and grey (hard to tell from its purple and brown: CIELAB distance 28), black instead, so that
any two curves of Fig. 5 or Fig. 3 are at least 38 apart, and a different marker for each."""
OTHER_STYLES: tuple[tuple[str, str], ...] = (
    ("#e377c2", "<"),
    ("#7f7f7f", ">"),
    ("#17becf", "h"),
    ("#bcbd22", "*"),
    ("#1f77b4", "p"),
    ("#ff7f0e", "d"),
)
FINAL_MARKER = "*"
"""The final evaluation's point (a separate marker, not a point of the curve)."""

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


def variant_label(variant: str) -> str:
    """The paper's name of ``variant`` (:data:`VARIANT_NAMES`), else the name itself."""
    return VARIANT_NAMES.get(variant, variant)


def variant_order(variants: Sequence[str]) -> list[str]:
    """The variants in the paper's order (that of :data:`VARIANT_NAMES`), others after."""
    known = list(VARIANT_NAMES)
    return sorted(set(variants), key=lambda v: (known.index(v) if v in known else len(known), v))


def variant_styles(variants: Sequence[str]) -> dict[str, tuple[str, str]]:
    """A fixed (colour, marker) per variant, the same in every panel and figure: the paper's
    variants have their own (:data:`VARIANT_STYLES`), others take :data:`OTHER_STYLES` in
    name order."""
    others = iter(OTHER_STYLES * 10)
    return {
        v: VARIANT_STYLES[v] if v in VARIANT_STYLES else next(others) for v in sorted(set(variants))
    }


def seed_count_text(n_seeds: Sequence[int]) -> str:
    """``"5 seeds"``, or ``"3-5 seeds"`` when curves have different counts."""
    counts = sorted({int(n) for n in n_seeds})
    if not counts:
        return "no seeds"
    span = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{span} seed{'s' if counts[-1] != 1 else ''}"


def save(fig: Figure, path_stem: str | Path) -> list[Path]:
    """Write ``<path_stem>.png`` (:data:`DPI`) and ``<path_stem>.pdf`` (parents created);
    return both paths."""
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")]
    for path in paths:
        fig.savefig(path, dpi=DPI)
    return paths


def _style_axes(ax: Axes, ylabel: str | None, uncertainty: str | None = None) -> None:
    """A panel against training episodes: the title of ``uncertainty`` (none if ``None``),
    ``ylabel`` (none if ``None``) and a light grid."""
    if uncertainty is not None:
        ax.set_title(UNCERTAINTY_TITLES.get(uncertainty, uncertainty))
    ax.set_xlabel("training episodes")
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def draw_curves(
    summary: pd.DataFrame, *, shaded: bool, split: str = "eval", title: str = ""
) -> Figure:
    """Draw :func:`summaries.summarize_curves` rows: a panel per uncertainty, a line per variant.

    ``shaded`` fills ``[lower, upper]``; otherwise draws error bars. A variant with one
    seed gets a plain line. Each variant has its paper name, colour and marker
    (:func:`variant_styles`), one legend entry across the panels, with its seed count where
    the curves' counts differ; its final evaluation (rows with ``final``) is a star of its
    colour at its episode, not joined to the curve. The title ends with the seed count.
    """
    uncs = uncertainty_order(summary["uncertainty"])
    styles = variant_styles(list(summary["variant"]))
    final = summary["final"].astype(bool) if "final" in summary else summary["episode"] < 0
    curves = summary[~final]
    uniform = curves["n_seeds"].nunique() <= 1
    fig, axes = new_figure(len(uncs))
    for i, (ax, unc) in enumerate(zip(axes, uncs, strict=True)):
        panel = summary[summary["uncertainty"] == unc]
        for variant in variant_order(panel["variant"].unique()):
            rows = panel[panel["variant"] == variant]
            color, marker = styles[variant]
            label = variant_label(variant)
            if not uniform:
                variant_seeds = curves.loc[curves["variant"] == variant, "n_seeds"]
                label += f" ({seed_count_text(variant_seeds)})"
            c = rows[~final.loc[rows.index]].sort_values("episode")
            x, y = c["episode"].to_numpy(), c["center"].to_numpy()
            fmt = f"{marker}-"
            if c.empty:
                pass
            elif int(c["n_seeds"].iloc[0]) < 2:
                ax.plot(x, y, fmt, ms=4, color=color, label=label)
            elif shaded:
                ax.plot(x, y, fmt, ms=4, color=color, label=label)
                ax.fill_between(x, c["lower"], c["upper"], color=color, alpha=0.2, lw=0)
            else:
                yerr = np.vstack([y - c["lower"].to_numpy(), c["upper"].to_numpy() - y])
                ax.errorbar(x, y, yerr=yerr, fmt=fmt, ms=4, capsize=2, color=color, label=label)
            _draw_final(ax, rows[final.loc[rows.index]], color)
        _style_axes(ax, f"success rate ({split})" if i == 0 else None, unc)
        ax.set_ylim(-0.05, 1.05)
    handles, labels = _legend_entries(axes)
    if final.any():
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], ls="none", marker=FINAL_MARKER, ms=10, color="0.3"))
        labels.append("final evaluation (final policy)")
    _figure_legend(fig, axes, handles, labels)
    seeds = seed_count_text(summary["n_seeds"])
    fig.suptitle(f"{title} ({seeds})" if title else seeds, fontsize="medium")
    return fig


def _figure_legend(fig: Figure, axes: Sequence[Axes], handles: list, labels: list[str]) -> None:
    """One legend under the panels: 2 columns for one panel, 3 for two, 4 for more."""
    ncols = {1: 2, 2: 3}.get(len(axes), 4)
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=min(ncols, len(labels)),
        fontsize="x-small" if len(axes) == 1 else "small",
    )


def _legend_entries(axes: Sequence[Axes]) -> tuple[list, list[str]]:
    """Every panel's labelled artists, each label once, in drawing order."""
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    return handles, labels


def _draw_final(ax: Axes, rows: pd.DataFrame, color: str) -> None:
    """The final evaluation: a star with its error bar, apart from the curve."""
    for row in rows.itertuples(index=False):
        yerr = [[row.center - row.lower], [row.upper - row.center]]
        ax.errorbar(
            [row.episode],
            [row.center],
            yerr=yerr,
            fmt=FINAL_MARKER,
            ms=10,
            mec="black",
            mew=0.5,
            capsize=3,
            color=color,
        )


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
    are aligned across seeds by :func:`summaries.align_curves`.

    Args:
        metrics: rows of :func:`rfl.analysis.loading.load_metrics`.
        std_factor: error bar half-width in stds (Fig. 3: 0.5, Fig. 5: 0.25).
        split: ``"eval"`` or ``"train"``.
        bin_episodes: see :func:`summaries.align_curves`.
        title: the figure title; default names the statistic.
    """
    summary = summaries.summarize_curves(
        metrics, statistic="mean", split=split, std_factor=std_factor, bin_episodes=bin_episodes
    )
    title = title or f"mean, error bars {std_factor:g} std"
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
        metrics: rows of :func:`rfl.analysis.loading.load_metrics`.
        rng: the bootstrap's random generator.
        split, bin_episodes: as in :func:`learning_curves`.
        confidence, n_bootstrap: the interval's coverage and sample count.
        title: the figure title; default names the statistic.
    """
    summary = summaries.summarize_curves(
        metrics,
        statistic="iqm",
        split=split,
        confidence=confidence,
        n_bootstrap=n_bootstrap,
        rng=rng,
        bin_episodes=bin_episodes,
    )
    title = title or f"IQM, {confidence:.0%} stratified bootstrap CI"
    return draw_curves(summary, shaded=True, split=split, title=title)


def curriculum_panels(summary: pd.DataFrame) -> list[tuple[str, str]]:
    """The (uncertainty, quantity) panels of Fig. 6: each quantity that is not always zero.

    With Table I this gives position/pos_std, orientation/ori_std, both/pos_std, both/ori_std.
    """
    panels = []
    for unc in uncertainty_order(summary["uncertainty"]):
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
        curriculum: rows of :func:`rfl.analysis.loading.load_curriculum`.
        std_factor: band half-width in stds (the paper: 0.25).
        title: the figure title.
    """
    summary = summaries.summarize_curriculum(curriculum, std_factor=std_factor)
    return draw_curriculum(
        summary, title=title or f"curriculum of the training envs, bands {std_factor:g} std"
    )


def draw_curriculum(summary: pd.DataFrame, *, title: str = "") -> Figure:
    """Draw :func:`summaries.summarize_curriculum` rows: a panel per (uncertainty, quantity)."""
    panels = curriculum_panels(summary) or [
        (u, "pos_std") for u in uncertainty_order(summary["uncertainty"])
    ]
    styles = variant_styles(list(summary["variant"]))
    fig, axes = new_figure(len(panels), sharey=False)
    for ax, (unc, q) in zip(axes, panels, strict=True):
        panel = summary[(summary["uncertainty"] == unc) & (summary["quantity"] == q)]
        for variant in variant_order(panel["variant"].unique()):
            c = panel[panel["variant"] == variant].sort_values("episode")
            x, (color, marker) = c["episode"].to_numpy(), styles[variant]
            every = max(1, len(x) // 12)  # a few markers: the line stays readable
            ax.plot(
                x,
                c["center"],
                color=color,
                marker=marker,
                ms=4,
                markevery=every,
                label=variant_label(variant),
            )
            if int(c["n_histories"].iloc[0]) > 1:
                ax.fill_between(x, c["lower"], c["upper"], color=color, alpha=0.2, lw=0)
        _style_axes(ax, QUANTITY_LABELS[q], unc)
    handles, labels = _legend_entries(axes)
    _figure_legend(fig, axes, handles, labels)
    seeds = seed_count_text(summary["n_seeds"]) if "n_seeds" in summary else ""
    fig.suptitle(f"{title} ({seeds})" if seeds else title, fontsize="medium")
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
        _style_axes(ax, label)
    ax_success.set_ylim(-0.02, 1.02)
    final = summary[summary["quantity"] == "final_eval_success"]
    seeds = seed_count_text(summary["n_seeds"].dropna())
    title = f"hardware protocol in simulation, bands 0.5 std ({seeds})"
    if not final.empty:
        row = final.iloc[0]
        err = [[row["center"] - row["lower"]], [row["upper"] - row["center"]]]
        ax_success.errorbar(
            [row["episode"]],
            [row["center"]],
            yerr=err if np.isfinite(err).all() else None,
            ls="none",
            marker=FINAL_MARKER,
            ms=12,
            mec="black",
            mew=0.5,
            color="C1",
            ecolor="C1",
            capsize=4,
            label="final evaluation (final policy)",
        )
        ax_success.axhline(
            PAPER_PROTOCOL_SUCCESS, color="0.4", ls=":", lw=1, label="the paper, on the robot"
        )
        ax_success.legend(fontsize="small", loc="best")
        trials = f"{int(row['successes'])}/{int(row['trials'])}, " if "trials" in row else ""
        title += (
            f"\nfinal evaluation success {row['center']:.2f}, 95 % binomial interval "
            f"({trials}{seed_count_text([row['n_seeds']])}; the paper, on the robot: 0.92)"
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
    uncertainty of :func:`rfl.analysis.table1.table1_data`."""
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
        data: :func:`rfl.analysis.table1.table1_data`'s frame; default reads ``conf/``.
    """
    data = table1_data() if data is None else data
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
