"""The paper's presets: each composes at every scale, and fig5_contact runs end to end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from matplotlib.image import imread

from rfl.analysis.figures import VARIANT_NAMES, VARIANT_STYLES
from rfl.analysis.findings import FINDINGS
from rfl.config import CONF_DIR, compose_config

REPO = Path(__file__).resolve().parents[2]
PRESETS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))
SCALES = ("smoke", "quick", "paper")


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_composes_at_every_scale_with_its_sweep(preset, scale):
    cfg = compose_config([f"experiment={preset}", f"scale={scale}"])
    assert cfg.experiment.name == preset
    assert cfg.experiment.figure
    if cfg.experiment.train:
        sweep = cfg.experiment.sweeps[scale]
        assert "seed" in sweep, f"{preset} at {scale} sweeps no seeds"


@pytest.mark.parametrize("variant", sorted(p.stem for p in (CONF_DIR / "variant").glob("*.yaml")))
def test_every_variant_is_named_as_its_file(variant):
    # The run folder, the results tables, the figures' legends and the findings key on it.
    assert compose_config([f"variant={variant}"]).variant.name == variant


def test_every_compared_or_labelled_variant_is_a_variant_config():
    variants = {p.stem for p in (CONF_DIR / "variant").glob("*.yaml")}
    compared = {name for f in FINDINGS for name in (f.better, f.worse)}
    assert compared <= variants, compared - variants
    named = set(VARIANT_NAMES) | set(VARIANT_STYLES)
    assert named <= variants, named - variants


def test_the_presets_set_what_the_paper_describes():
    fig5 = compose_config(["experiment=fig5_contact", "scale=paper"]).experiment.sweeps.paper
    assert fig5.seed == "range(0,40)"
    assert set(fig5.uncertainty.split(",")) == {"position", "orientation", "both"}
    assert set(fig5.variant.split(",")) == {
        "effort",
        "wrench",
        "joint_feedback",
        "pose_feedback",
        "hybrid",
        "scratch",
        "hybrid_fixed",
    }
    fig3 = compose_config(["experiment=fig3_vision", "variant=effort_b100"])
    assert fig3.observation.name == "vision" and fig3.uncertainty.eval.pos == 0.016
    assert fig3.residual.name == "effort" and fig3.residual.buffer_steps == 100
    assert fig3.experiment.sweeps.paper.seed == "range(0,30)"
    assert compose_config(["experiment=fig3_vision", "variant=effort_strict"]).fsm.strict
    assert fig3.uncertainty.eval.ori == 0.0 and fig3.curriculum.name == "fixed"
    assert fig3.experiment.sweeps.quick.seed == "range(0,5)"
    for variant in fig3.experiment.sweeps.quick.variant.split(","):
        # Paper §V-B: the vision policy acts during "Move to pre-insert pose" only.
        cfg = compose_config(["experiment=fig3_vision", f"variant={variant}"])
        assert list(cfg.residual.states) == ["move_to_preinsert"], variant
        # The skill goes on from where the policy left the peg (experiments/fig3_headroom.py).
        assert cfg.fsm.anchor == "entry", variant
        wanted = {"joint_feedback": 0.1, "effort": 30.0}[cfg.residual.name]
        assert cfg.residual.scale[0] == wanted, variant  # twice Fig. 3's std (conf/residual/)
    assert compose_config(["variant=effort_b0"]).fsm.anchor == "nominal"
    # The PPO implementation's settings for image inputs (conf/algo/ppo_atari.yaml).
    assert fig3.algo.name == "ppo_atari" and fig3.algo.epochs == 4 and fig3.algo.lr == 2.5e-4
    assert compose_config([]).algo.name == "ppo"
    fig7 = compose_config(["experiment=fig7_protocol", "scale=quick"])
    assert fig7.residual.name == "hybrid" and list(fig7.curriculum.adapt) == ["ori"]
    assert fig7.curriculum.window == 15 and fig7.uncertainty.increment.ori == 0.0025
    assert fig7.uncertainty.initial.pos == 0.005 and fig7.uncertainty.initial.ori == 0.015
    assert fig7.uncertainty.eval.ori == 0.08 and fig7.scale.final_eval_episodes == 25
    assert fig7.scale.n_train_envs == 1  # one robot, one curriculum over every episode
    assert fig7.scale.eval_interval > fig7.scale.train_episodes  # train only
    # About 12 h on the robot at about 3 episodes a minute, whatever the scale but smoke.
    assert fig7.scale.train_episodes == 2160 and fig7.controller.name == "adaptive"
    paper7 = compose_config(["experiment=fig7_protocol", "scale=paper"])
    assert paper7.scale.train_episodes == 2160
    assert fig7.experiment.sweeps.paper.seed == "range(0,2)"
    fixed = compose_config(["variant=hybrid_fixed"])
    assert fixed.residual.name == "hybrid" and fixed.curriculum.name == "fixed"


def test_table1_preset_renders_without_training(tmp_path):
    out = tmp_path / "table1"
    done = _python("rfl.run", "experiment=table1", f"hydra.run.dir={out}", timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    table = pd.read_csv(out / "table1.csv")
    assert {"position", "orientation", "both"} <= set(table.columns)
    assert imread(out / "table1.png").std() > 0
    assert not (out / "metrics.csv").exists()
    assert (out / "DONE").read_text().strip()  # a sweep of it counts as finished


def _python(*args: object, timeout: float) -> subprocess.CompletedProcess:
    """``python -m <args>`` in the repository, output captured."""
    return subprocess.run(
        [sys.executable, "-m", *map(str, args)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _nonempty_png(path: Path) -> None:
    image = imread(path)
    assert image.shape[0] > 100 and image.shape[1] > 100
    assert image.std() > 0.01, f"{path} is blank"


@pytest.mark.slow
def test_fig5_contact_smoke_sweep_runs_to_a_figure(tmp_path):
    """The CI pipeline: python -m rfl.run -m experiment=fig5_contact scale=smoke."""
    sweep = tmp_path / "fig5"
    command = [
        "rfl.run",
        "-m",
        "experiment=fig5_contact",
        "scale=smoke",
        f"hydra.sweep.dir={sweep}",
    ]
    done = _python(*command, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    results = pd.read_csv(sweep / "results.csv")
    assert results["seed"].nunique() >= 2
    assert results["variant"].nunique() >= 2
    assert set(results["variant"]) == {"hybrid", "hybrid_fixed"}
    for name in ("fig5", "iqm"):
        _nonempty_png(sweep / "figures" / f"{name}.png")
        assert (sweep / "figures" / f"{name}.pdf").stat().st_size > 1000
        drawn = pd.read_csv(sweep / "figures" / f"{name}.csv")
        assert set(drawn["variant"]) == {"hybrid", "hybrid_fixed"}
        assert drawn["n_seeds"].min() >= 2
    # rfl.plot from the collected table (smoke runs are too short for a curriculum window).
    out = tmp_path / "plots"
    for figure in ("fig5", "fig3", "iqm"):
        plotted = _python("rfl.plot", figure, sweep / "results.csv", "--out", out, timeout=120)
        assert plotted.returncode == 0, plotted.stderr[-2000:]
        _nonempty_png(out / f"{figure}.png")
    # A relaunch skips all four runs and redraws.
    again = _python(*command, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stderr.count("skipped") >= 4


@pytest.mark.slow
def test_fig7_protocol_smoke_sweep_draws_the_protocol_figure(tmp_path):
    """Train only, then the final evaluation; its figure (no curriculum window at smoke)."""
    sweep = tmp_path / "fig7"
    done = _python(
        "rfl.run",
        "-m",
        "experiment=fig7_protocol",
        "scale=smoke",
        "seed=range(0,1)",
        f"hydra.sweep.dir={sweep}",
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    metrics = pd.read_csv(sweep / "results.csv")
    evals = metrics[metrics["split"] == "eval"]
    # The controller alone, then only the final policy: no evaluation point in between.
    assert list(evals["episode"]) == [0, 8]
    assert list(evals["episodes"]) == [25, 25]
    assert (evals["ori_std"] == 0.08).all()
    _nonempty_png(sweep / "figures" / "fig7.png")
    drawn = pd.read_csv(sweep / "figures" / "fig7.csv")
    assert "final_eval_success" in set(drawn["quantity"])
