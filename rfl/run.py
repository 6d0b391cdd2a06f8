"""``python -m rfl.run``: train one configuration (PPO, residual policy, curriculum).

Examples::

    python -m rfl.run residual=hybrid                        # scale=smoke: under a minute
    python -m rfl.run residual=joint_feedback uncertainty=position scale=quick seed=2
    python -m rfl.run -m residual=effort,hybrid seed=0,1,2   # a local sweep
    python -m rfl.run -m experiment=fig5_contact scale=smoke  # a paper figure's preset
    python -m rfl.run experiment=table1                      # Table I, no training

The run directory (``hydra.run.dir``; by default derived from the config, so relaunching the
same command finds it) receives ``config.yaml`` (resolved), ``overrides.yaml``, ``.hydra/``,
``provenance.json``, ``metrics.csv`` (one row per evaluation point and split),
``curriculum.csv``, ``checkpoint.pt`` (atomic, after every evaluation point), the figure
``learning_curve.png`` (and ``.pdf``) and ``DONE`` when finished. Nothing is written there
before the run holds the directory's lock (:mod:`rfl.learn.runlock`).

A run's identity is its config hash (every value that changes its results) and its seed.
Relaunching resumes from the checkpoint; a finished run is skipped (also in a read-only
directory); a directory holding a run of another config is moved aside (``.superseded/``,
the message names the changed keys) before the new run starts; one holding another seed of
the same config is refused (exit 2), never mixed.

With ``-m`` every job runs as its own process (``hydra/launcher=rfl_local``, one per core)
or as a Slurm job (``hydra/launcher=rfl_submitit_slurm``, docs/cluster.md). Finished jobs
are skipped, a failed job does not stop the others, the sweep ends with a summary naming
the failed jobs (``sweep_summary.txt``) and exit status 1 if any failed; otherwise the sweep
directory receives ``results.csv`` and ``figures/``.

Exit status: 0 done (or finished before), 1 a run or sweep job failed or its directory is
in use or not writable, 2 a config error (one line naming the key, and the job in a sweep).
"""

from __future__ import annotations

import errno
import json
import sys
import textwrap
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import (
    CONF_DIR,
    check_trainable,
    group_options,
    register_configs,
    reject_schema_choices,
    validate,
)
from rfl.errors import CheckpointError, ConfigError, RunDirError, exit_if_config_error, run_app

GROUP_HELP: dict[str, str] = {
    "residual": "how the policy joins the controller (paper Eqs. 1-5); none: no policy",
    "uncertainty": "hole-pose stds of Table I: curriculum start, evaluation, increment",
    "scale": "the budget: smoke (tests, < 1 min), quick (2-core machine), paper (cluster)",
    "controller": "the black box: adaptive (Johannsmeier et al.) or impedance (fixed law)",
    "curriculum": "adaptive domain randomisation (Table I) or fixed at the evaluation stds",
    "observation": "the policy's input: proprio (LSTM) or vision (84x84 camera, CNN)",
    "model": "the networks' sizes (one option for both observations)",
    "experiment": "a paper figure's preset and its sweep (use with -m; table1 without)",
    "variant": "one curve of a figure: a named combination of the groups above",
    "algo": "PPO's settings",
    "world": "geometry and timing of the peg-in-hole world",
    "fsm": "the insertion state machine's parameters",
}
"""One line per config group of ``--help``, in this order."""


def _defaults() -> dict[str, str]:
    """The default option of each group, from ``conf/config.yaml``."""
    out = {}
    for item in OmegaConf.load(CONF_DIR / "config.yaml").get("defaults", []):
        if isinstance(item, DictConfig):
            for group, option in item.items():
                if not str(group).startswith("override "):
                    out[str(group)] = str(option)
    return out


def help_page() -> str:
    """The project's page of ``python -m rfl.run --help`` (Hydra's follows it)."""
    defaults = _defaults()
    lines = [
        "python -m rfl.run: train a residual policy (PPO) on top of a black-box controller in",
        "the simulated peg-in-hole task, with the adaptive curriculum of the paper; or, with",
        "-m, sweep several configurations and collect them into one table and figure.",
        "",
        "usage:",
        "  python -m rfl.run [group=option ...] [key=value ...]       one run",
        "  python -m rfl.run -m residual=effort,hybrid seed=0,1,2     a sweep: every combination",
        "  python -m rfl.run -m experiment=fig5_contact scale=quick   a paper figure's sweep",
        "  python -m rfl.run experiment=table1                        Table I (no training)",
        "",
        "config groups (group=option; * the default):",
    ]
    for group, text in GROUP_HELP.items():
        options = [f"{o}*" if o == defaults.get(group) else o for o in group_options(group)]
        lines.append(f"  {group:<12} {text}")
        lines += textwrap.wrap(
            ", ".join(options), width=90, initial_indent=" " * 17, subsequent_indent=" " * 17
        )
    lines += [
        "  hydra/launcher  for -m: rfl_local* (one process per core), rfl_submitit_slurm",
        "",
        "keys: any value, e.g. seed=3 scale.train_episodes=400 uncertainty.eval.pos=0.01; every",
        "  key with its default and unit: docs/config.md; the composed config: --cfg job.",
        "",
        "results:",
        "  one run:  results/runs/<scale>/<residual>-<curriculum>-<uncertainty>-<observation>/",
        "            seed<n>/ (metrics.csv, learning_curve.png, checkpoint.pt, DONE); or",
        "            hydra.run.dir=DIR. Relaunching resumes; a finished run is skipped.",
        "  a sweep:  results/sweeps/<scale>/<experiment or adhoc>/.../seed<n>/ per job, then",
        "            results.csv and figures/ in the sweep folder (rfl.collect, rfl.plot)",
        "  experiment=table1: results/runs/table1/ (table1.png, .pdf, .csv)",
        "",
        "exit status: 0 done, 1 a run or job failed, 2 a config error (one line naming the key)",
        "",
        "-------- Hydra's help --------",
    ]
    return "\n".join(lines)


def _write_records(run_dir: Path, cfg: DictConfig, overrides: list[str] | None) -> None:
    """``overrides.yaml``, ``.hydra/`` (as Hydra writes them), ``config.yaml`` (resolved) and
    ``provenance.json`` (with the earlier starts' provenance of a resumed run): written once
    the run holds its directory's lock."""
    from rfl.learn.provenance import atomic_write_text, provenance, with_earlier_starts

    if overrides is not None:
        text = OmegaConf.to_yaml(OmegaConf.create(list(overrides)))
        atomic_write_text(run_dir / "overrides.yaml", text)
        hydra_dir = run_dir / ".hydra"
        hydra_dir.mkdir(exist_ok=True)
        atomic_write_text(hydra_dir / "overrides.yaml", text)
        atomic_write_text(hydra_dir / "config.yaml", OmegaConf.to_yaml(cfg))
        if HydraConfig.initialized():
            hydra_cfg = OmegaConf.create({"hydra": HydraConfig.get()})
            atomic_write_text(hydra_dir / "hydra.yaml", OmegaConf.to_yaml(hydra_cfg))
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    record = with_earlier_starts(provenance(cfg), run_dir / "provenance.json")
    atomic_write_text(run_dir / "provenance.json", json.dumps(record, indent=2))


def _skip(run_dir: Path, metrics, why: str = ""):
    evals = metrics[metrics["split"] == "eval"]
    print(
        f"[rfl.run] {run_dir} is complete{why}; skipping (eval success "
        f"{evals['success_rate'].iloc[0]:.2f} -> {evals['success_rate'].iloc[-1]:.2f} after "
        f"{int(evals['episode'].iloc[-1])} episodes; metrics.csv unchanged)",
        file=sys.stderr,
    )
    metrics.attrs["skipped"] = True
    return metrics


def train(
    cfg: DictConfig, run_dir: Path, progress: bool = True, overrides: list[str] | None = None
):
    """Validate, take the run directory, write the run's records, train (or resume).

    Args:
        cfg: the root config.
        run_dir: the run directory.
        progress: print a line per evaluation point.
        overrides: the command line's overrides, written to ``overrides.yaml`` and
            ``.hydra/`` (None: neither is written).

    Returns:
        The metrics table; ``metrics.attrs["skipped"]`` is True when the run had finished
        before (nothing was written).

    Raises:
        ConfigError: a bad value, or ``run_dir`` holds another seed of this config.
        RunDirError: the directory is in use by another process or cannot be written.
    """
    from rfl.learn.provenance import config_hash
    from rfl.learn.runlock import RunDirReadOnlyError, run_lock
    from rfl.sweep.supersede import finished_metrics

    validate(cfg)
    check_trainable(cfg)
    if cfg.seed in cfg.inject_faults.crash_seeds:
        raise RuntimeError(f"inject_faults.crash_seeds: seed {cfg.seed} crashes on purpose")
    digest, seed = config_hash(cfg), int(cfg.seed)
    try:
        with run_lock(run_dir):
            return _train_locked(cfg, run_dir, progress, overrides)
    except RunDirReadOnlyError:
        metrics = finished_metrics(run_dir, digest, seed)
        if metrics is None:
            raise
        return _skip(run_dir, metrics, " (read-only)")


def _train_locked(cfg: DictConfig, run_dir: Path, progress: bool, overrides: list[str] | None):
    """:func:`train` once the run holds its directory's lock."""
    from rfl.learn.provenance import atomic_write_text, config_hash
    from rfl.learn.trainer import Trainer
    from rfl.sweep.supersede import (
        check_same_seed,
        finished_metrics,
        supersede_stale_run,
        write_marker,
    )

    digest, seed = config_hash(cfg), int(cfg.seed)
    check_same_seed(run_dir, digest, seed)
    metrics = finished_metrics(run_dir, digest, seed)
    if metrics is not None:
        return _skip(run_dir, metrics)
    moved, changes = supersede_stale_run(run_dir, digest, cfg)
    if moved is not None:
        print(
            f"[rfl.run] the config changed ({changes}): moved the old run to {moved}",
            file=sys.stderr,
        )
    _write_records(run_dir, cfg, overrides)
    metrics = Trainer(cfg, run_dir, progress=progress).train()
    title = f"{cfg.residual.name}, uncertainty={cfg.uncertainty.name}, seed {cfg.seed}"
    plot_run(run_dir, title)
    # The marker last: a run stopped before it (even while drawing its figure) is not
    # finished, and its relaunch resumes from the final checkpoint and ends it.
    write_marker(run_dir, digest, seed, atomic_write_text)
    return metrics


def render_only(cfg: DictConfig, run_dir: Path, overrides: list[str] | None = None) -> None:
    """A preset without training (``experiment=table1``): draw its figure into ``run_dir``,
    then write the completion marker (so a sweep of it counts as finished). Its config hash
    is not a training run's (:func:`rfl.learn.provenance.config_hash`)."""
    from rfl.learn.provenance import atomic_write_text, config_hash
    from rfl.learn.runlock import run_lock
    from rfl.plot import main as plot_main
    from rfl.sweep.supersede import supersede_stale_run, write_marker

    validate(cfg)
    with run_lock(run_dir):
        moved, changes = supersede_stale_run(run_dir, config_hash(cfg), cfg)
        if moved is not None:
            print(f"[rfl.run] moved the run of another config ({changes}) to {moved}")
        _write_records(run_dir, cfg, overrides)
        if plot_main([cfg.experiment.figure, "--out", str(run_dir)]) != 0:
            raise ConfigError("experiment.figure", f"could not draw '{cfg.experiment.figure}'")
        write_marker(run_dir, config_hash(cfg), int(cfg.seed), atomic_write_text)


def plot_run(run_dir: Path, title: str) -> None:
    """The run's learning curve (evaluation split; its first point is the controller alone)."""
    from rfl.analysis.figures import learning_curves, save
    from rfl.analysis.loading import load_metrics

    metrics = load_metrics(run_dir)
    metrics["finished"] = True  # trained to the end: its last evaluation is the final one
    save(learning_curves(metrics, title=title), run_dir / "learning_curve")


register_configs()

WRITE_ERRNOS = frozenset({errno.EACCES, errno.EPERM, errno.EROFS})


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    overrides = list(HydraConfig.get().overrides.task)
    try:
        reject_schema_choices(HydraConfig.get().runtime.choices)
        if not cfg.experiment.train:
            render_only(cfg, run_dir, overrides)
            return
        metrics = train(cfg, run_dir, overrides=overrides)
    except (RunDirError, CheckpointError) as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(1)
    except OSError as error:
        if error.errno not in WRITE_ERRNOS:
            raise
        print(
            f"error: cannot write {error.filename or run_dir} ({error.strerror}): make "
            f"{run_dir} writable or choose another hydra.run.dir",
            file=sys.stderr,
        )
        sys.exit(1)
    except Exception as error:
        exit_if_config_error(error)
        raise
    if metrics.attrs.get("skipped"):
        return
    evals = metrics[metrics["split"] == "eval"]
    print(
        f"[rfl.run] wrote {run_dir}/metrics.csv and learning_curve.png: eval success "
        f"{evals['success_rate'].iloc[0]:.2f} (controller alone) -> "
        f"{evals['success_rate'].iloc[-1]:.2f} after {int(evals['episode'].iloc[-1])} episodes"
    )


if __name__ == "__main__":
    run_app(main, help_page)
