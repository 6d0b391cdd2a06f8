"""A synthetic sweep in the on-disk format of ``python -m rfl.run``: runs, curves, provenance.

Shared by the analysis tests (collection, summaries, figures, run tables).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

VARIANTS = ("hybrid", "effort")
UNCERTAINTIES = ("position", "both")
SEEDS = (0, 1, 2)
EVAL_EPISODES = (0, 50, 100, 150, 200)
ZERO_SHOT_SUCCESS = 0.2
FINAL_BONUS = 0.02
"""A finished run's final evaluation (after its last periodic one, at the same episode):
its curve's last value plus this."""
PACKAGES = {"numpy": "2.4.6", "torch": "2.13.0", "mujoco": "3.3.0"}


def curve(variant: str, seed: int, episodes: Sequence[int]) -> np.ndarray:
    """Synthetic success rates: the controller's zero-shot rate, rising per variant."""
    e = np.asarray(episodes, dtype=float)
    top = 0.9 if variant == "hybrid" else 0.6
    rise = (top - ZERO_SHOT_SUCCESS) * (1.0 - np.exp(-e / 80.0))
    noise = 0.05 * np.sin(1.0 + seed + e / 37.0) * (e > 0)
    return np.clip(ZERO_SHOT_SUCCESS + rise + noise, 0.0, 1.0)


FINAL_EVAL_EPISODES = 25
"""Episodes of a finished run's final evaluation (the other points have 20)."""


def write_run(
    run_dir: Path,
    *,
    variant: str,
    uncertainty: str,
    seed: int,
    episodes: Sequence[int] = EVAL_EPISODES,
    commit: str = "abc123",
    dirty: bool = False,
    packages: dict[str, str] | None = None,
    done: bool = True,
    n_envs: int = 2,
    cpu: str | None = None,
) -> Path:
    """One run directory in the format of ``python -m rfl.run``; a finished run (``done``)
    ends with its final evaluation, an eval row at the last episode after the periodic one.
    Without ``cpu`` its provenance has no CPU, like a run made before rfl recorded it."""
    run_dir.mkdir(parents=True)
    run_id = f"{variant}-{uncertainty}-s{seed}"
    rows = []
    values = list(zip(episodes, curve(variant, seed, episodes), strict=True))
    points = [("train", ep, sr) for ep, sr in values] + [("eval", ep, sr) for ep, sr in values]
    if done:
        points.append(("eval", episodes[-1], min(1.0, points[-1][2] + FINAL_BONUS)))
    n_final = len(points) - 1 if done else -1
    for i, (split, ep, sr) in enumerate(points):
        rows.append(
            {
                "run_id": run_id,
                "seed": seed,
                "config_hash": "0123",  # digits only: must stay a string
                "variant": variant,
                "uncertainty": uncertainty,
                "episode": ep,
                "learning_steps": ep * 10,
                "env_steps": ep * 400,
                "split": split,
                "success_rate": sr if split == "eval" else min(1.0, sr + 0.05),
                "pos_std": 0.016 if uncertainty == "position" else 0.015,
                "ori_std": 0.0 if uncertainty == "position" else 0.1,
                "wall_s": 1.5 * ep,
                "episodes": FINAL_EVAL_EPISODES if i == n_final else 20,
            }
        )
    pd.DataFrame(rows).to_csv(run_dir / "metrics.csv", index=False)
    cur = []
    for env in range(n_envs):
        pos = 0.007 if uncertainty != "orientation" else 0.0
        ori = 0.05 if uncertainty != "position" else 0.0
        for k, ep in enumerate(range(0, max(episodes) + 1, 25)):
            change = 1 if (k + env + seed) % 3 else -1
            pos = max(0.0, pos + 0.001 * change) if pos > 0 else 0.0
            ori = max(0.0, ori + 0.01 * change) if ori > 0 else 0.0
            cur.append(
                {
                    "env_id": env,
                    "episode": ep,
                    "success_rate": 0.65 + 0.1 * change,
                    "pos_std": pos,
                    "ori_std": ori,
                    "change": change,
                }
            )
    pd.DataFrame(cur).to_csv(run_dir / "curriculum.csv", index=False)
    provenance = {
        "git_commit": commit,
        "git_dirty": dirty,
        "packages": packages or dict(PACKAGES),
        "seed": seed,
        "threads": {"torch": 1},
        "platform": "Linux-x86_64",
        "config_hash": "0123",
    }
    if cpu is not None:
        provenance["cpu"] = cpu
    (run_dir / "provenance.json").write_text(json.dumps(provenance))
    (run_dir / "config.yaml").write_text(f"seed: {seed}\nvariant: {variant}\n")
    if done:
        (run_dir / "DONE").write_text("")
    return run_dir


def make_sweep(
    root: Path,
    variants: Sequence[str] = VARIANTS,
    uncertainties: Sequence[str] = UNCERTAINTIES,
    seeds: Sequence[int] = SEEDS,
) -> Path:
    """A finished, clean sweep: ``root/<uncertainty>/<variant>/seed_<s>/``."""
    for unc in uncertainties:
        for variant in variants:
            for seed in seeds:
                write_run(
                    root / unc / variant / f"seed_{seed}",
                    variant=variant,
                    uncertainty=unc,
                    seed=seed,
                )
    return root


def rewrite_run(sweep: Path, uncertainty: str, variant: str, seed: int, **changes) -> Path:
    """Replace the run ``sweep/<uncertainty>/<variant>/seed_<seed>`` of :func:`make_sweep` by
    one written with ``changes`` (keyword arguments of :func:`write_run`)."""
    run_dir = sweep / uncertainty / variant / f"seed_{seed}"
    shutil.rmtree(run_dir)
    return write_run(run_dir, variant=variant, uncertainty=uncertainty, seed=seed, **changes)
