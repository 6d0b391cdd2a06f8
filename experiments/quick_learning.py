"""Issue "learning": quick-scale learning curves, one run per (residual, uncertainty, seed).

Runs (or resumes, or skips when finished) ``python -m rfl.run scale=quick`` for the
settings below, then copies each run's tables into ``results/learning/`` (the run folders
themselves are git-ignored), and writes ``results/learning/summary.csv`` (zero-shot and final
evaluation success, wall time per run) and ``results/learning/curves.png`` (mean over seeds,
a quarter std error bars).

Usage::

    python experiments/quick_learning.py                 # all settings, seeds 0 1 2
    python experiments/quick_learning.py --seeds 0 --collect-only

A setting may carry extra overrides (its run folder then ends in their label) and its own
seeds: the plain joint-feedback run is kept as the reference of the privileged-critic one.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd


@dataclass(frozen=True)
class Setting:
    """One learning curve: residual mode, uncertainty group, extra overrides."""

    residual: str
    uncertainty: str
    overrides: tuple[str, ...] = ()
    label: str = ""
    """Suffix of the run folder for the extra overrides."""
    seeds: tuple[int, ...] | None = None
    """Seeds to run and collect; None: ``--seeds``."""

    def run_dir(self, seed: int) -> Path:
        return (
            RUNS
            / f"{self.residual}-adaptive-{self.uncertainty}-proprio{self.label}"
            / f"seed{seed}"
        )


SETTINGS = [
    Setting("joint_feedback", "position", seeds=(0,)),
    Setting("joint_feedback", "position", ("model.privileged_critic=true",), "-privileged"),
    Setting(
        "joint_feedback",
        "position",
        ("model.privileged_critic=true", "algo.lr=1e-3"),
        "-privileged-lr1e-3",
    ),
    Setting(
        "joint_feedback",
        "position",
        ("model.privileged_critic=true", "algo.lr=2e-3", "algo.lr_schedule=linear"),
        "-privileged-lr2e-3-linear",
    ),
    Setting(
        "joint_feedback",
        "position",
        ("model.privileged_critic=true", "algo.lr=1e-3", "observation.pos_scale_m=0.01"),
        "-privileged-lr1e-3-pos0.01",
    ),
    Setting("effort", "orientation"),
    Setting("hybrid", "both"),
]
RUNS = Path("results/runs/quick")
OUT = Path("results/learning")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--collect-only", action="store_true", help="do not train")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for setting in SETTINGS:
        residual, uncertainty = setting.residual, setting.uncertainty
        for seed in setting.seeds or args.seeds:
            src = setting.run_dir(seed)
            # A finished run is kept even when the config has changed since (rfl.run would
            # move it aside and train again); its config.yaml and hash are in its tables.
            if not args.collect_only and not (src / "DONE").exists():
                command = [
                    sys.executable,
                    "-m",
                    "rfl.run",
                    f"residual={residual}",
                    f"uncertainty={uncertainty}",
                    "scale=quick",
                    f"seed={seed}",
                    *setting.overrides,
                    f"hydra.run.dir={src}",
                ]
                subprocess.run(command, check=True)
            if not (src / "DONE").exists():
                print(f"[quick_learning] {src} is not finished; left out", file=sys.stderr)
                continue
            dst = OUT / src.parent.name / src.name
            dst.mkdir(parents=True, exist_ok=True)
            for name in (
                "metrics.csv",
                "curriculum.csv",
                "provenance.json",
                "config.yaml",
                "learning_curve.png",
                "DONE",
            ):
                shutil.copy2(src / name, dst / name)
            if (src / "learner.csv").exists():  # not in runs made before it existed
                shutil.copy2(src / "learner.csv", dst / "learner.csv")
            metrics = pd.read_csv(src / "metrics.csv")
            evals = metrics[metrics["split"] == "eval"]
            rows.append(
                {
                    "residual": residual,
                    "uncertainty": uncertainty,
                    "overrides": " ".join(setting.overrides),
                    "seed": seed,
                    "zero_shot": evals["success_rate"].iloc[0],
                    "final": evals["success_rate"].iloc[-1],
                    "final_episodes": int(evals["episodes"].iloc[-1]),
                    "train_episodes": int(metrics["episode"].max()),
                    "wall_s": float(metrics["wall_s"].max()),
                }
            )
    summary = pd.DataFrame(rows)
    summary.to_csv(OUT / "summary.csv", index=False)
    print(summary.to_string(index=False))
    if rows:
        from rfl.analysis.figures import learning_curves, save
        from rfl.analysis.loading import load_metrics

        metrics = load_metrics(OUT)
        # One curve per setting: a setting with extra overrides is labelled by its folder
        # suffix (the runs' own label is the residual mode only).
        folder = metrics["run_dir"].astype(str).str.split("/").str[0]
        for setting in SETTINGS:
            if setting.label:
                mine = folder == setting.run_dir(0).parent.name
                metrics.loc[mine, "variant"] = f"{setting.residual} ({setting.label.strip('-')})"
        save(
            learning_curves(metrics, title="quick scale, eval split, 0.25 std"),
            OUT / "curves",
        )
        print(f"wrote {OUT}/summary.csv and curves.png")


if __name__ == "__main__":
    main()
