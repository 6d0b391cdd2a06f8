"""Folder names of runs and sweep jobs, as Hydra resolvers (``rfl_subdir``, ``rfl_run_dir``).

``conf/config.yaml`` names ``hydra.sweep.subdir`` and ``hydra.run.dir`` through these;
:func:`rfl.config.compose.register_configs` registers them.
"""

from __future__ import annotations

import hashlib
import re


def run_dirname(override_dirname: str, limit: int = 80) -> str:
    """A sweep job's folder name from its overrides (``hydra.job.override_dirname``).

    ``""`` (only the seed swept) -> ``default``; longer than ``limit`` characters -> the first
    ``limit`` characters, ``-``, and 8 hex digits of the whole, so names stay unique.
    """
    name = re.sub(r"[/\\\[\]'\" ]", "_", override_dirname) or "default"
    if len(name) <= limit:
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:8]
    return f"{name[:limit]}-{digest}"


def sweep_subdir(preset: str, override_dirname: str, seed: int) -> str:
    """``hydra.sweep.subdir``: the preset's ``experiment.sweep_subdir``, else
    ``<run_dirname(override_dirname)>/seed<seed>``."""
    return preset or f"{run_dirname(override_dirname)}/seed{seed}"


def default_run_dir(train: bool, figure: str, training_dir: str) -> str:
    """``hydra.run.dir``'s default: ``training_dir`` for a training run, and
    ``results/runs/<figure>`` for a preset that only renders (``experiment=table1``), so
    that it never writes into a training run's directory."""
    return training_dir if train else f"results/runs/{figure}"
