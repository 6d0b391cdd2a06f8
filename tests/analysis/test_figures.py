"""Figures: what they draw, that they save, and the ``python -m rfl.plot`` command."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib.colors
import numpy as np
import pandas as pd
import pytest
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.container import ErrorbarContainer

from rfl import plot
from rfl.analysis import figures, loading, summaries, table1
from rfl.analysis.collection import collect
from rfl.analysis.findings import clopper_pearson
from rfl.analysis.schema import ResultsError
from rfl.plot import main as plot_main
from tests.analysis.fake_sweep import (
    EVAL_EPISODES,
    FINAL_BONUS,
    FINAL_EVAL_EPISODES,
    SEEDS,
    UNCERTAINTIES,
    VARIANTS,
    curve,
    make_sweep,
)

MIN_PNG_BYTES = 10_000
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_sweep(tmp_path_factory.mktemp("figs") / "sweep")


@pytest.fixture(scope="module")
def metrics(sweep: Path) -> pd.DataFrame:
    return loading.load_metrics(sweep)


def labelled(ax: Axes) -> list[str]:
    """The legend entries of an axes: one per drawn curve."""
    return ax.get_legend_handles_labels()[1]


def errorbars(ax: Axes) -> list[ErrorbarContainer]:
    """The curves' error bars (the final evaluation's star has no legend label)."""
    return [
        c
        for c in ax.containers
        if isinstance(c, ErrorbarContainer) and not c.get_label().startswith("_")
    ]


def finals(ax: Axes) -> list[ErrorbarContainer]:
    """The final evaluations' stars."""
    return [
        c
        for c in ax.containers
        if isinstance(c, ErrorbarContainer) and c.lines[0].get_marker() == figures.FINAL_MARKER
    ]


def names(variants) -> list[str]:
    return sorted(figures.VARIANT_NAMES[v] for v in variants)


def bands(ax: Axes) -> list[PolyCollection]:
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def check_saved(fig, stem: Path) -> None:
    paths = figures.save(fig, stem)
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert paths[0].stat().st_size > MIN_PNG_BYTES
    assert paths[1].read_bytes().startswith(b"%PDF")


def test_learning_curves_one_panel_per_uncertainty_one_line_per_variant(metrics, tmp_path):
    fig = figures.learning_curves(metrics, std_factor=0.25)
    assert len(fig.axes) == len(UNCERTAINTIES)
    for ax, unc in zip(fig.axes, UNCERTAINTIES, strict=True):
        assert ax.get_title() == figures.UNCERTAINTY_TITLES[unc]
        assert sorted(labelled(ax)) == names(VARIANTS)
        bars = errorbars(ax)
        assert len(bars) == len(VARIANTS) and all(b.has_yerr for b in bars)
        for bar in bars:
            x, y = bar.lines[0].get_data()
            assert list(x) == list(EVAL_EPISODES)
            assert y[0] == pytest.approx(0.2)  # the controller alone, zero-shot
    check_saved(fig, tmp_path / "fig5")


def test_error_bars_scale_with_std_factor(metrics):
    def half_width(std_factor: float) -> float:
        fig = figures.learning_curves(metrics, std_factor=std_factor)
        segments = errorbars(fig.axes[0])[0].lines[2][0].get_segments()
        return float(np.ptp(segments[-1][:, 1]) / 2)

    assert half_width(0.5) == pytest.approx(2 * half_width(0.25))
    assert half_width(0.25) > 0


def test_a_single_seed_variant_has_no_error_bars(sweep, tmp_path):
    single = tmp_path / "single"
    shutil.copytree(sweep, single)
    for seed in SEEDS[1:]:
        for unc in UNCERTAINTIES:
            shutil.rmtree(single / unc / "effort" / f"seed_{seed}")
    df = loading.load_metrics(single)
    fig = figures.learning_curves(df)
    for ax in fig.axes:
        assert sorted(labelled(ax)) == [
            "joint effort action (1 seed)",
            f"joint space hybrid ({len(SEEDS)} seeds)",
        ]
        assert len(errorbars(ax)) == 1
    fig = figures.iqm_curves(df, rng=np.random.default_rng(0), n_bootstrap=100)
    assert all(len(bands(ax)) == 1 for ax in fig.axes)


def test_a_variant_with_other_seed_counts_in_other_panels_has_one_legend_entry(sweep, tmp_path):
    partial = tmp_path / "partial"
    shutil.copytree(sweep, partial)
    for seed in SEEDS[1:]:
        shutil.rmtree(partial / UNCERTAINTIES[0] / "effort" / f"seed_{seed}")
    fig = figures.learning_curves(loading.load_metrics(partial))
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend.count(f"joint effort action (1-{len(SEEDS)} seeds)") == 1
    assert sum("joint effort action" in label for label in legend) == 1


def test_three_uncertainties_give_three_panels_in_paper_order(tmp_path):
    sweep = make_sweep(tmp_path / "s3", uncertainties=("both", "orientation", "position"))
    fig = figures.learning_curves(loading.load_metrics(sweep))
    assert [ax.get_title() for ax in fig.axes] == [
        figures.UNCERTAINTY_TITLES[u] for u in ("position", "orientation", "both")
    ]


def test_iqm_curves_shade_the_bootstrap_interval(metrics):
    fig = figures.iqm_curves(metrics, rng=np.random.default_rng(0), n_bootstrap=200)
    assert len(fig.axes) == len(UNCERTAINTIES)
    for ax in fig.axes:
        assert sorted(labelled(ax)) == names(VARIANTS)
        assert len(bands(ax)) == len(VARIANTS)
        assert not errorbars(ax)
        assert len(finals(ax)) == len(VARIANTS)


def test_curriculum_histories_panels_follow_table_I(sweep):
    fig = figures.curriculum_histories(loading.load_curriculum(sweep))
    # position: pos_std; both: pos_std and ori_std (the always-zero ori_std of position is left out)
    assert [ax.get_ylabel() for ax in fig.axes] == [
        figures.QUANTITY_LABELS["pos_std"],
        figures.QUANTITY_LABELS["pos_std"],
        figures.QUANTITY_LABELS["ori_std"],
    ]
    for ax in fig.axes:
        assert sorted(labelled(ax)) == names(VARIANTS)
        assert len(bands(ax)) == len(VARIANTS)


def test_table1_figure_holds_the_paper_values(tmp_path):
    header, body = figures.table1_cells(table1.table1_data())
    assert header[2:] == ["Only\nposition", "Only\norientation", "Both\nunc. types"]
    assert body[1] == ["", "Evaluation", "0.016", "0", "0.015"]
    assert body[4] == ["", "Evaluation", "0", "0.15", "0.1"]
    assert body[-1] == ["Success rate bounds", "", "[0.6, 0.7]", "[0.6, 0.7]", "[0.6, 0.7]"]
    fig = figures.table1()
    texts = {t.get_text() for t in fig.axes[0].tables[0].get_celld().values() for t in [t._text]}
    assert {"0.007", "0.15", "[0.6, 0.7]", "Orientation std (rad)"} <= texts
    check_saved(fig, tmp_path / "table1")


def test_table1_reads_a_given_conf_dir(tmp_path):
    (tmp_path / "uncertainty").mkdir()
    (tmp_path / "uncertainty" / "position.yaml").write_text(
        "defaults: [uncertainty_schema]\nname: position\n"
        "initial: {pos: 0.002, ori: 0.0}\neval: {pos: 0.004, ori: 0.0}\n"
        "increment: {pos: 0.0005, ori: 0.0}\n"
    )
    (tmp_path / "curriculum").mkdir()
    (tmp_path / "curriculum" / "adaptive.yaml").write_text("lower: 0.5\nupper: 0.8\n")
    data = table1.table1_data(tmp_path, uncertainties=["position"])
    assert data.loc[("pos_std_m", "increment"), "position"] == pytest.approx(0.0005)
    assert data.loc[("success_rate_bounds", ""), "position"] == (0.5, 0.8)
    with pytest.raises(ResultsError, match=r"both\.yaml"):
        table1.table1_data(tmp_path, uncertainties=["both"])


# --- python -m rfl.plot ---------------------------------------------------------------------


def test_plot_table1_as_a_subprocess(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "rfl.plot", "table1", "--out", str(tmp_path)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {tmp_path / 'table1.png'}" in proc.stdout
    assert (tmp_path / "table1.png").stat().st_size > MIN_PNG_BYTES
    assert (tmp_path / "table1.pdf").is_file()
    assert "0.016" in (tmp_path / "table1.csv").read_text()


@pytest.mark.parametrize("figure", ["fig3", "fig5", "iqm", "fig6", "fig7"])
def test_plot_from_a_sweep_dir(sweep, tmp_path, figure, capsys):
    argv = [figure, str(sweep), "--out", str(tmp_path), "--n-bootstrap", "100"]
    assert plot_main(argv) == 0
    assert f"wrote {tmp_path / (figure + '.png')}" in capsys.readouterr().out
    assert (tmp_path / f"{figure}.png").stat().st_size > MIN_PNG_BYTES
    table = pd.read_csv(tmp_path / f"{figure}.csv")
    assert {"uncertainty", "variant", "episode", "center", "lower", "upper"} <= set(table.columns)


def test_fig3_bars_are_twice_fig5s(metrics):
    args = argparse.Namespace(split="eval", bin_episodes=None)
    fig3, fig5 = (plot.FIGURES[f].summarize(args, metrics, None) for f in ("fig3", "fig5"))
    np.testing.assert_allclose(
        fig3["upper"] - fig3["center"], 2 * (fig5["upper"] - fig5["center"]), atol=1e-12
    )
    assert (fig5["upper"] > fig5["center"]).any()


def test_plot_from_a_results_csv_with_its_curriculum(sweep, tmp_path):
    out = tmp_path / "collected" / "results.csv"
    collect(sweep, out=out)
    assert plot_main(["fig6", str(out)]) == 0  # default --out: a figures/ folder beside it
    assert (out.parent / "figures" / "fig6.png").is_file()
    out.with_name("results_curriculum.csv").unlink()
    assert plot_main(["fig6", str(out), "--out", str(tmp_path / "f")]) == 1


def test_plot_refuses_an_unclean_sweep_unless_allowed(sweep, tmp_path, capsys):
    dirty = tmp_path / "unfinished"
    shutil.copytree(sweep, dirty)
    (dirty / "both" / "hybrid" / "seed_2" / "DONE").unlink()
    assert plot_main(["fig5", str(dirty), "--out", str(tmp_path)]) == 1
    assert "both/hybrid/seed_2" in capsys.readouterr().err
    assert plot_main(["fig5", str(dirty), "--out", str(tmp_path), "--allow-unfinished"]) == 0


def test_plot_usage_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        plot_main(["fig9", str(tmp_path)])
    assert info.value.code == 2
    assert "invalid choice: 'fig9'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        plot_main(["fig5", str(tmp_path / "missing.csv")])
    assert info.value.code == 2
    assert "missing.csv' does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        plot_main(["fig5"])
    assert "fig5 needs RESULTS" in capsys.readouterr().err


def test_plot_help_lists_the_figures(capsys):
    with pytest.raises(SystemExit):
        plot_main(["--help"])
    out = capsys.readouterr().out
    for figure in ("fig3", "fig5", "fig6", "fig7", "table1", "iqm"):
        assert figure in out


def test_fig7_holds_tilt_history_training_success_and_the_final_evaluation(sweep, tmp_path):
    assert plot_main(["fig7", str(sweep), "--out", str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "fig7.csv")
    assert {"ori_std", "train_success", "final_eval_success"} <= set(table["quantity"])
    final = table[table["quantity"] == "final_eval_success"]
    assert final["center"].between(0, 1).all() and (final["n_seeds"] >= 1).all()
    # Every seed's final trials pooled, with their Clopper-Pearson interval.
    row = final.iloc[0]
    assert row["trials"] == row["n_seeds"] * FINAL_EVAL_EPISODES
    assert row["center"] == pytest.approx(row["successes"] / row["trials"])
    lower, upper = clopper_pearson(int(row["successes"]), int(row["trials"]))
    assert (row["lower"], row["upper"]) == (pytest.approx(lower), pytest.approx(upper))
    assert row["lower"] < row["center"] < row["upper"]
    tilt = table[table["quantity"] == "ori_std"]
    assert (tilt["lower"] <= tilt["center"]).all() and (tilt["center"] <= tilt["upper"]).all()


# ---- the paper's names, distinct styles, seed counts, the final point, resolution ---------

FIG5_VARIANTS = (
    "effort",
    "wrench",
    "joint_feedback",
    "pose_feedback",
    "hybrid",
    "scratch",
    "hybrid_fixed",
)
FIG3_VARIANTS = (
    "effort_b0",
    "effort_b10",
    "effort_b100",
    "effort_strict",
    "joint_feedback_preinsert",
)


def cielab_distance(a: str, b: str) -> float:
    """CIE76 colour difference of two sRGB colours (about 2.3: just noticeable)."""

    def lab(color: str) -> np.ndarray:
        rgb = np.array(matplotlib.colors.to_rgb(color))
        rgb = np.where(rgb > 0.04045, ((rgb + 0.055) / 1.055) ** 2.4, rgb / 12.92)
        to_xyz = np.array(
            [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]
        )
        xyz = to_xyz @ rgb / np.array([0.95047, 1.0, 1.08883])
        f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
        return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])

    return float(np.linalg.norm(lab(a) - lab(b)))


@pytest.mark.parametrize(
    ("variants", "expected"),
    [
        (
            FIG5_VARIANTS,
            [
                "end-effector pose feedback",
                "end-effector wrench",
                "joint effort action",
                "joint position feedback",
                "joint space hybrid",
                "joint space hybrid (without curriculum)",
                "learning from scratch",
            ],
        ),
        (
            FIG3_VARIANTS,
            [
                "joint effort action, b = 0",
                "joint effort action, b = 10",
                "joint effort action, b = 100",
                "joint effort action, strict",
                "joint position feedback",
            ],
        ),
    ],
)
def test_curves_use_the_papers_names_and_distinct_colours_and_markers(tmp_path, variants, expected):
    sweep = make_sweep(tmp_path / "s", variants=variants, uncertainties=("both",))
    fig = figures.learning_curves(loading.load_metrics(sweep))
    ax = fig.axes[0]
    assert sorted(labelled(ax)) == expected
    lines = [bar.lines[0] for bar in errorbars(ax)]
    colors = [matplotlib.colors.to_hex(line.get_color()) for line in lines]
    markers = [line.get_marker() for line in lines]
    assert len(set(colors)) == len(variants) and len(set(markers)) == len(variants)
    # No two colours close: tab10's pink and purple, once two curves of Fig. 5, are 27.7
    # apart in CIELAB.
    assert cielab_distance("#e377c2", "#9467bd") == pytest.approx(27.7, abs=0.1)
    gaps = [cielab_distance(a, b) for i, a in enumerate(colors) for b in colors[i + 1 :]]
    assert min(gaps) > 35
    # The final-evaluation entry closes the legend.
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:-1] == [figures.VARIANT_NAMES[v] for v in variants]  # the paper's order
    assert legend[-1] == "final evaluation (final policy)"


def test_the_title_names_the_seed_count(sweep, tmp_path):
    fig = figures.learning_curves(loading.load_metrics(sweep))
    assert fig._suptitle.get_text().endswith(f"({len(SEEDS)} seeds)")
    assert plot_main(["fig5", str(sweep), "--out", str(tmp_path)]) == 0
    uneven = tmp_path / "uneven"
    shutil.copytree(sweep, uneven)
    shutil.rmtree(uneven / "both" / "effort" / "seed_2")
    summary = summaries.summarize_curves(
        collect(uneven, allow=["missing_seeds"], write=False).metrics
    )
    fig = figures.draw_curves(summary, shaded=False, title="t")
    assert fig._suptitle.get_text() == "t (2-3 seeds)"
    assert figures.seed_count_text([1]) == "1 seed"


def test_the_final_evaluation_is_a_point_of_its_own_not_of_the_curve(metrics):
    fig = figures.learning_curves(metrics)
    ax = fig.axes[0]  # position
    last = EVAL_EPISODES[-1]
    for bar in errorbars(ax):
        x, y = bar.lines[0].get_data()
        assert list(x) == list(EVAL_EPISODES)  # the periodic points: none after the last
    stars = finals(ax)
    assert len(stars) == len(VARIANTS)
    for star, variant in zip(stars, sorted(VARIANTS), strict=True):
        x, y = star.lines[0].get_data()
        assert list(x) == [last]
        expected = np.mean([curve(variant, s, EVAL_EPISODES)[-1] + FINAL_BONUS for s in SEEDS])
        assert y[0] == pytest.approx(expected)
    # An unfinished run has no final evaluation: its last point is a periodic one.
    unfinished = metrics.assign(finished=False)
    assert not finals(figures.learning_curves(unfinished).axes[0])


def test_figures_are_written_at_150_dpi_or_more_beside_a_pdf(metrics, tmp_path):
    from PIL import Image

    paths = figures.save(figures.learning_curves(metrics), tmp_path / "fig5")
    assert [p.name for p in paths] == ["fig5.png", "fig5.pdf"]
    with Image.open(paths[0]) as png:
        assert min(png.info["dpi"]) >= 150
        width, height = png.size
    assert width >= 2 * 150 * 4 and height >= 150 * 3  # two panels of at least 4 x 3 in


def test_fig6_and_fig7_name_variants_and_seeds(sweep, tmp_path):
    fig = figures.curriculum_histories(loading.load_curriculum(sweep))
    assert sorted(labelled(fig.axes[0])) == names(VARIANTS)
    assert fig._suptitle.get_text().endswith(f"({len(SEEDS)} seeds)")
    assert plot_main(["fig7", str(sweep), "--out", str(tmp_path)]) == 0
    summary = pd.read_csv(tmp_path / "fig7.csv")
    fig = figures.protocol_figure(summary)
    assert "final evaluation (final policy)" in labelled(fig.axes[1])
    assert "seeds)" in fig._suptitle.get_text().splitlines()[0]
