"""Figures: what they draw, that they save, and the ``python -m rfl.plot`` command."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.container import ErrorbarContainer

from rfl import plot
from rfl.analysis import figures, results
from rfl.analysis.results import collect
from rfl.plot import main as plot_main
from tests.analysis.test_results import EVAL_EPISODES, SEEDS, UNCERTAINTIES, VARIANTS, make_sweep

MIN_PNG_BYTES = 10_000
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_sweep(tmp_path_factory.mktemp("figs") / "sweep")


@pytest.fixture(scope="module")
def metrics(sweep: Path) -> pd.DataFrame:
    return results.load_metrics(sweep)


def labelled(ax: Axes) -> list[str]:
    """The legend entries of an axes: one per drawn curve."""
    return ax.get_legend_handles_labels()[1]


def errorbars(ax: Axes) -> list[ErrorbarContainer]:
    return [c for c in ax.containers if isinstance(c, ErrorbarContainer)]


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
        assert sorted(labelled(ax)) == sorted(VARIANTS)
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
    df = results.load_metrics(single)
    fig = figures.learning_curves(df)
    for ax in fig.axes:
        assert sorted(labelled(ax)) == ["effort (1 seed)", "hybrid"]
        assert len(errorbars(ax)) == 1
    fig = figures.iqm_curves(df, rng=np.random.default_rng(0), n_bootstrap=100)
    assert all(len(bands(ax)) == 1 for ax in fig.axes)


def test_three_uncertainties_give_three_panels_in_paper_order(tmp_path):
    sweep = make_sweep(tmp_path / "s3", uncertainties=("both", "orientation", "position"))
    fig = figures.learning_curves(results.load_metrics(sweep))
    assert [ax.get_title() for ax in fig.axes] == [
        figures.UNCERTAINTY_TITLES[u] for u in ("position", "orientation", "both")
    ]


def test_iqm_curves_shade_the_bootstrap_interval(metrics):
    fig = figures.iqm_curves(metrics, rng=np.random.default_rng(0), n_bootstrap=200)
    assert len(fig.axes) == len(UNCERTAINTIES)
    for ax in fig.axes:
        assert sorted(labelled(ax)) == sorted(VARIANTS)
        assert len(bands(ax)) == len(VARIANTS)
        assert not errorbars(ax)


def test_curriculum_histories_panels_follow_table_I(sweep):
    fig = figures.curriculum_histories(results.load_curriculum(sweep))
    # position: pos_std; both: pos_std and ori_std (the always-zero ori_std of position is left out)
    assert [ax.get_ylabel() for ax in fig.axes] == [
        figures.QUANTITY_LABELS["pos_std"],
        figures.QUANTITY_LABELS["pos_std"],
        figures.QUANTITY_LABELS["ori_std"],
    ]
    for ax in fig.axes:
        assert sorted(labelled(ax)) == sorted(VARIANTS)
        assert len(bands(ax)) == len(VARIANTS)


def test_table1_figure_holds_the_paper_values(tmp_path):
    header, body = figures.table1_cells(results.table1_data())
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
    data = results.table1_data(tmp_path, uncertainties=["position"])
    assert data.loc[("pos_std_m", "increment"), "position"] == pytest.approx(0.0005)
    assert data.loc[("success_rate_bounds", ""), "position"] == (0.5, 0.8)
    with pytest.raises(results.ResultsError, match=r"both\.yaml"):
        results.table1_data(tmp_path, uncertainties=["both"])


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
    tilt = table[table["quantity"] == "ori_std"]
    assert (tilt["lower"] <= tilt["center"]).all() and (tilt["center"] <= tilt["upper"]).all()
