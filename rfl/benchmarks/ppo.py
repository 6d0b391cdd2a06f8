"""The PPO update at scale=quick's size, against the episodes it learns from.

16 training episodes of the default config (joint space hybrid, ``uncertainty=both`` at
the curriculum's start), rolled out in this process with the initial policy, then one PPO
update on them as a quick run makes it (Kostrikov's 10 epochs of 16 one-episode
minibatches, each padded to the batch's longest episode), on one thread:

- ``ppo_update_s``: the update (best of 3).
- ``ppo_s_per_train_episode``: ``ppo_update_s`` over its 16 episodes;
  ``ppo_rollout_s_per_train_episode``: the wall time of rolling out one of them;
  ``ppo_share_of_training``: the update's share of the two (the learner's part of a
  training episode's cost on one core).
"""

from __future__ import annotations

import copy
import time

import torch
from omegaconf import DictConfig

from rfl.cores import TORCH_THREADS

EPISODES = 16
"""Training episodes per update (scale=quick's ``episodes_per_update``)."""


def ppo(cfg: DictConfig) -> dict[str, float]:
    """The figures of the module docstring (``cfg`` is not used: the default config)."""
    del cfg
    from rfl.config import compose_config, to_schema
    from rfl.config.schemas import PPOConfig
    from rfl.learn.batch import episode_batch
    from rfl.learn.loss import make_loss
    from rfl.learn.ppo import make_optimizer, ppo_update
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner

    torch.set_num_threads(TORCH_THREADS)
    qcfg = compose_config(["scale=quick"])
    start = qcfg.uncertainty.initial
    runner = EpisodeRunner(qcfg)
    jobs = [
        EpisodeJob("train", k % 4, k // 4, float(start.pos), float(start.ori))
        for k in range(EPISODES)
    ]
    t0 = time.perf_counter()
    episodes = [runner.run(job) for job in jobs]
    rollout_s = time.perf_counter() - t0
    algo = to_schema(PPOConfig, qcfg.algo)
    batch = episode_batch(episodes, algo, pixels=False)
    update_s = float("inf")
    for _ in range(3):
        model = copy.deepcopy(runner.model)
        optimizer, loss = make_optimizer(model, algo), make_loss(model, algo)
        generator = torch.Generator().manual_seed(0)
        t0 = time.perf_counter()
        ppo_update(model, optimizer, batch, algo, False, generator=generator, loss=loss)
        update_s = min(update_s, time.perf_counter() - t0)
    per_episode = update_s / EPISODES
    rollout_per_episode = rollout_s / EPISODES
    return {
        "ppo_update_s": update_s,
        "ppo_s_per_train_episode": per_episode,
        "ppo_rollout_s_per_train_episode": rollout_per_episode,
        "ppo_share_of_training": per_episode / (per_episode + rollout_per_episode),
    }
