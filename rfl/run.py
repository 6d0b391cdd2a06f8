"""``python -m rfl.run``: train one configuration (PPO, residual policy, curriculum).

Examples::

    python -m rfl.run residual=hybrid                        # scale=smoke: under a minute
    python -m rfl.run residual=joint_feedback uncertainty=position scale=quick seed=2
    python -m rfl.run -m residual=effort,hybrid seed=0,1,2   # a local sweep
    python -m rfl.run -m experiment=fig5_contact scale=smoke  # a paper figure's preset
    python -m rfl.run experiment=table1                      # Table I, no training

The run directory (``hydra.run.dir``; by default derived from the config, so relaunching the
same command finds it) receives ``config.yaml`` (resolved), ``overrides.yaml``,
``provenance.json``, ``metrics.csv`` (one row per evaluation point and split),
``curriculum.csv``, ``checkpoint.pt`` (atomic, after every evaluation point), the figure
``learning_curve.png`` (and ``.pdf``) and ``DONE`` when finished. Relaunching resumes from
the checkpoint; a finished run is skipped; a directory holding a run of another config is
moved aside (``.superseded/``) before the new run starts.

With ``-m`` every job runs as its own process (``hydra/launcher=rfl_local``, one per core)
or as a Slurm job (``hydra/launcher=rfl_submitit_slurm``, docs/cluster.md). Finished jobs
are skipped, a failed job does not stop the others, the sweep ends with a summary naming
the failed jobs (``sweep_summary.txt``) and exit status 1 if any failed; otherwise the sweep
directory receives ``results.csv`` and ``figures/``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import CONF_DIR, register_configs, validate
from rfl.errors import ConfigError
from rfl.learn.runlock import RunInUseError


def train(cfg: DictConfig, run_dir: Path, progress: bool = True):
    """Validate, write the run's records, train (or resume); returns the metrics table."""
    from rfl.learn.provenance import atomic_write_text, config_hash, provenance
    from rfl.learn.runlock import run_lock
    from rfl.learn.trainer import DONE, Trainer
    from rfl.sweep.supersede import supersede_stale_run

    validate(cfg)
    if cfg.seed in cfg.inject_faults.crash_seeds:
        raise RuntimeError(f"inject_faults.crash_seeds: seed {cfg.seed} crashes on purpose")
    run_dir.mkdir(parents=True, exist_ok=True)
    done = run_dir / DONE
    with run_lock(run_dir):
        if done.exists() and done.read_text().strip() == config_hash(cfg):
            print(f"[rfl.run] {run_dir} is complete; skipping", file=sys.stderr)
            import pandas as pd

            return pd.read_csv(run_dir / "metrics.csv")
        moved = supersede_stale_run(run_dir, config_hash(cfg))
        if moved is not None:
            print(f"[rfl.run] the config changed: moved the old run to {moved}", file=sys.stderr)
        atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
        atomic_write_text(run_dir / "provenance.json", json.dumps(provenance(cfg), indent=2))
        metrics = Trainer(cfg, run_dir, progress=progress).train()
        title = f"{cfg.residual.name}, uncertainty={cfg.uncertainty.name}, seed {cfg.seed}"
        plot_run(run_dir, title)
        # The marker last: a run stopped before it (even while drawing its figure) is not
        # finished, and its relaunch resumes from the final checkpoint and ends it.
        atomic_write_text(done, config_hash(cfg) + "\n")
    return metrics


def render_only(cfg: DictConfig, run_dir: Path) -> None:
    """A preset without training (``experiment=table1``): draw its figure into ``run_dir``,
    then write the completion marker (so a sweep of it counts as finished)."""
    from rfl.learn.provenance import atomic_write_text, config_hash
    from rfl.learn.trainer import DONE
    from rfl.plot import main as plot_main

    validate(cfg)
    if plot_main([cfg.experiment.figure, "--out", str(run_dir)]) != 0:
        raise ConfigError("experiment.figure", f"could not draw '{cfg.experiment.figure}'")
    atomic_write_text(run_dir / DONE, config_hash(cfg) + "\n")


def plot_run(run_dir: Path, title: str) -> None:
    """The run's learning curve (evaluation split; its first point is the controller alone)."""
    from rfl.analysis.figures import learning_curves, save
    from rfl.analysis.results import load_metrics

    save(learning_curves(load_metrics(run_dir), title=title), run_dir / "learning_curve")


register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    overrides = list(HydraConfig.get().overrides.task)
    (run_dir).mkdir(parents=True, exist_ok=True)
    (run_dir / "overrides.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(overrides)))
    try:
        if not cfg.experiment.train:
            render_only(cfg, run_dir)
            return
        metrics = train(cfg, run_dir)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except RunInUseError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(1)
    evals = metrics[metrics["split"] == "eval"]
    print(
        f"[rfl.run] wrote {run_dir}/metrics.csv and learning_curve.png: eval success "
        f"{evals['success_rate'].iloc[0]:.2f} (controller alone) -> "
        f"{evals['success_rate'].iloc[-1]:.2f} after {int(evals['episode'].iloc[-1])} episodes"
    )


if __name__ == "__main__":
    main()
