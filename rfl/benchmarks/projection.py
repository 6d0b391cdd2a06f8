"""What the measured cost per episode means for whole runs and sweeps (``rfl.bench``, learn).

Episodes of one run at a scale (:func:`episodes_per_run`): its training episodes, one
evaluation point of ``eval_episodes`` per ``eval_interval`` training episodes, the zero-shot
and the final evaluation::

    E = train + (train // eval_interval) * eval_episodes + zero_shot + final_eval

(scale=paper: 16000 + 40 * 40 + 50 + 50 = 17700; scale=quick: 6000 + 24 * 20 + 50 + 50 = 6580).

Both take from a short training run in one process on one core: ``c`` =
``train_s_per_episode``, its wall seconds per episode (training and evaluation episodes,
PPO updates, checkpoints); ``s``, the learner's PPO update and checkpoint seconds per
training episode; ``f``, the share of training episodes among its episodes. So ``c - s * f``
is the cost of an episode alone, and a run of ``E`` episodes of which ``T`` train costs
``(c - s * f) * E + s * T`` on one core, whatever the short run's own mix.

- ``paper_fig5_node_hours_64``: the paper-scale Fig. 5 sweep (``experiment=fig5_contact``,
  its ``paper`` sweep: 40 seeds x 3 uncertainty settings x 7 variants = 840 runs) on a
  64-core node, each core running whole runs one after another::

      hours = ((c - s * f) * E_paper + s * train_paper) * runs / 64 / 3600

- ``quick_run_minutes_2cores``: one scale=quick run with 2 episode workers: the episodes
  run in parallel (``parallel_speedup``), the learner's PPO updates and checkpoints do
  not::

      minutes = ((c - s * f) * E_quick / speedup + s * train_quick) / 60
"""

from __future__ import annotations

import math

from omegaconf import DictConfig

NODE_CORES = 64
"""Cores of the node ``paper_fig5_node_hours_64`` divides the sweep over."""


def episodes_per_run(scale: DictConfig) -> int:
    """Training plus evaluation episodes of one run at ``scale`` (formula above)."""
    train = int(scale.train_episodes)
    points = train // int(scale.eval_interval)
    return (
        train
        + points * int(scale.eval_episodes)
        + int(scale.zero_shot_episodes)
        + int(scale.final_eval_episodes)
    )


def _count(value: object) -> int:
    """Values in a sweep parameter: ``range(a,b)``, a comma list, or one value."""
    text = str(value).replace(" ", "")
    if text.startswith("range(") and text.endswith(")"):
        return len(range(*(int(v) for v in text[6:-1].split(","))))
    return len(text.split(","))


def sweep_runs(experiment: str, scale_name: str) -> int:
    """Runs of ``experiment``'s sweep at ``scale_name`` (product of its parameters' counts)."""
    from rfl.config import compose_config

    cfg = compose_config([f"experiment={experiment}", f"scale={scale_name}"])
    params = cfg.experiment.sweeps[scale_name]
    return math.prod(_count(value) for value in params.values())


def projections(
    s_per_episode: float,
    serial_s_per_train_episode: float,
    train_share: float,
    parallel_speedup: float,
) -> dict[str, float]:
    """``paper_fig5_node_hours_64`` and ``quick_run_minutes_2cores`` (formulas above).

    Args:
        s_per_episode: ``c``, wall seconds per episode of the measured run.
        serial_s_per_train_episode: ``s``, the learner's PPO and checkpoint seconds per
            training episode in that run.
        train_share: ``f``, training episodes over all episodes of that run.
        parallel_speedup: episodes on 2 workers against 1.
    """
    from rfl.config import compose_config

    paper = compose_config(["scale=paper"]).scale
    quick = compose_config(["scale=quick"]).scale
    runs = sweep_runs("fig5_contact", "paper")
    episode_only = s_per_episode - serial_s_per_train_episode * train_share

    def run_s(scale: DictConfig, speedup: float = 1.0) -> float:
        """``(c - s f) E / speedup + s T``: episodes in parallel, PPO updates not."""
        episodes_s = episode_only * episodes_per_run(scale) / speedup
        return episodes_s + serial_s_per_train_episode * int(scale.train_episodes)

    node_hours = run_s(paper) * runs / NODE_CORES / 3600.0
    quick_s = run_s(quick, parallel_speedup)
    return {
        "paper_fig5_runs": float(runs),
        "paper_fig5_node_hours_64": node_hours,
        "quick_run_minutes_2cores": quick_s / 60.0,
    }
