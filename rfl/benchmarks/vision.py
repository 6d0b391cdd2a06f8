"""The vision path of Fig. 3: frame, CNN forward, and a vision training episode (``vision``).

The config is Fig. 3's (``experiment=fig3_vision variant=effort_b0``: the hand camera's
84x84 RGB frame and the robot state, the CNN actor-critic, the policy acting in
``move_to_preinsert`` only). Figures:

- ``vision_frame_ms``: one vision observation at a policy step, the hand camera's frame
  rendered and copied plus the state vector (:class:`~rfl.learn.observations.ObservationBuilder`).
- ``vision_cnn_step_ms``: one policy step of the CNN actor-critic (batch 1, one torch
  thread, no autograd), observation to mean, log-std and value.
- ``vision_train_episode_ratio``: a short vision training run (rollouts, frames, CNN, PPO
  updates, evaluation episodes, checkpoints; one process) per physics step, over the
  ``mujoco.rollout`` replay per physics step of that run's own episodes; defined as
  ``train_episode_ratio`` of ``python -m rfl.bench --only learn``.
- ``vision_train_s_per_episode``: that run's wall time per episode.
- ``vision_frames_per_policy_step``, ``vision_frames_per_control_step``: frames rendered in
  that run per policy step and per control step (25 ms). The frame is rendered only when the
  policy acts, so the first is 1 and the second is the share of control steps in which it
  acts.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import torch
from omegaconf import DictConfig

from rfl.benchmarks.replay import SHORT_RUN_OVERRIDES
from rfl.cores import TORCH_THREADS

VISION_OVERRIDES = ("experiment=fig3_vision", "variant=effort_b0")
"""Fig. 3's vision config (the variant's action size does not change the vision path)."""
REPEATS = 20


def _best_ms(fn, n: int) -> float:
    """Best mean time of ``n`` calls of ``fn`` over :data:`REPEATS` runs, in ms."""
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e3


@contextlib.contextmanager
def _counting_frames() -> Iterator[dict[str, int]]:
    """Count the hand camera's frames rendered in the block (in this process)."""
    from rfl.sim.render import CameraRenderer

    frames = {"n": 0}
    render = CameraRenderer.render

    def counted(self):
        frames["n"] += 1
        return render(self)

    CameraRenderer.render = counted
    try:
        yield frames
    finally:
        CameraRenderer.render = render


def _frame_and_cnn(cfg: DictConfig) -> dict[str, float]:
    """``vision_frame_ms`` and ``vision_cnn_step_ms`` at the first policy step."""
    from rfl.learn.agent import model_input
    from rfl.learn.models import make_model
    from rfl.learn.observations import ObservationBuilder
    from rfl.sim import build_env

    env = build_env(cfg)
    env.reset_to_policy()
    builder = ObservationBuilder(cfg, "vision")
    builder.reset(env)
    builder(env)  # warm-up: the GL context's first frame
    frame_ms = _best_ms(lambda: builder(env), 10)
    model = make_model(cfg, int(env.action_spec().shape[0]))
    model.eval()
    obs = model_input(builder(env))
    threads = torch.get_num_threads()
    torch.set_num_threads(TORCH_THREADS)
    try:
        model.step(obs, model.initial_state(1))
        cnn_ms = _best_ms(lambda: model.step(obs, model.initial_state(1)), 10)
    finally:
        torch.set_num_threads(threads)
    builder.close()
    return {"vision_frame_ms": frame_ms, "vision_cnn_step_ms": cnn_ms}


def _training_run(cfg: DictConfig) -> dict[str, float]:
    """The short training run's cost per physics step against the replay of its episodes
    (recorded in a run before it, replayed right after it); frames counted."""
    from rfl.benchmarks.replay import record_training_run, replay_recorded
    from rfl.learn.trainer import Trainer

    recorded = record_training_run(cfg)  # the episodes the timed run makes
    with _counting_frames() as frames, tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, Path(tmp), progress=False)
        t0 = time.perf_counter()
        trainer.train()
        train_s = time.perf_counter() - t0
    replay = replay_recorded(recorded)
    counters = trainer.counters
    n_episodes = counters.train_episodes + sum(counters.eval_episodes)
    control_steps = (
        counters.env_steps
        * float(cfg.world.physics_timestep_s)
        / float(cfg.world.control_timestep_s)
    )
    if replay.steps != counters.env_steps:
        raise RuntimeError(f"replayed {replay.steps} steps, the run made {counters.env_steps}")
    replay_step_s = replay.seconds / replay.steps
    return {
        "vision_train_episode_ratio": (train_s / counters.env_steps) / replay_step_s,
        "vision_train_s_per_episode": train_s / n_episodes,
        "vision_frames_per_control_step": frames["n"] / control_steps,
    }


def _frames_per_policy_step(cfg: DictConfig) -> float:
    """Frames rendered per policy step over 2 training-kind episodes of the rollout path."""
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner

    runner = EpisodeRunner(cfg)
    steps = 0
    with _counting_frames() as frames:
        for episode in range(2):
            steps += runner.run(EpisodeJob("train", 0, episode, 0.016, 0.0)).policy_steps
    return frames["n"] / max(1, steps)


def vision(cfg: DictConfig) -> dict[str, float]:
    """The figures of the module docstring (``cfg`` is ignored: Fig. 3's config is used)."""
    from rfl.config import compose_config

    vcfg = compose_config([*VISION_OVERRIDES, *SHORT_RUN_OVERRIDES])
    figures = _frame_and_cnn(vcfg)
    figures["vision_frames_per_policy_step"] = _frames_per_policy_step(vcfg)
    figures.update(_training_run(vcfg))
    return figures
