"""Rendering in the calling thread against llvmpipe's worker threads (``render_threads``).

Mesa's software rasteriser (llvmpipe, what ``MUJOCO_GL=egl`` uses on a machine without a
GPU) hands each frame to ``LP_NUM_THREADS`` worker threads, by default one per CPU. An 84x84
frame is a few tiles, so the hand-off and the wait for the workers cost more than they
share, most of all when every core already runs an episode worker. ``import rfl`` therefore
sets ``LP_NUM_THREADS=0`` (rasterise in the calling thread) unless it is set already.
Figures, from the same work done in three fresh processes per setting, interleaved (190
frames of the hand camera at seeded random arm poses, then :data:`EPISODES` training-kind
episodes of Fig. 3's vision config with an untrained policy):

- ``render_in_thread_cpu_ratio``: process CPU time per frame with one worker thread per
  CPU over that in the calling thread (> 1: the default saves CPU time).
- ``render_in_thread_wall_ratio``: the same for wall time per frame.
- ``render_in_thread_episode_cpu_ratio``, ``render_in_thread_episode_wall_ratio``: the same
  per vision episode (frames, CNN, physics, state machine).
- ``render_in_thread_bit_identical``: 1 if both settings give the same frames byte for byte
  and the same episodes (pixels, actions, rewards, outcomes).
- ``render_in_thread_is_llvmpipe``: 1 if the OpenGL renderer is llvmpipe (elsewhere the
  setting does nothing and the ratios are about 1).
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Iterator

from rfl.benchmarks.vision import VISION_OVERRIDES

FRAMES = 200
WARMUP_FRAMES = 10
PAIRS = 3
EPISODES = 8


def random_arm_poses(physics, count: int, seed: int = 0, std_rad: float = 0.05) -> Iterator[int]:
    """Put the arm at ``count`` seeded random poses in turn, yielding each pose's index.

    Each pose is the 7 joint angles at the call plus N(0, ``std_rad``) rad each, then
    ``physics.forward()``; the joint angles of the call are restored (and forwarded) after
    the last pose, or when the caller stops early.
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    qpos = physics.data.qpos.copy()
    try:
        for i in range(count):
            physics.data.qpos[:7] = qpos[:7] + rng.normal(0.0, std_rad, 7)
            physics.forward()
            yield i
    finally:
        physics.data.qpos[:] = qpos
        physics.forward()


def frames_run(episodes: int = EPISODES) -> dict[str, object]:
    """Render :data:`FRAMES` frames at seeded random arm poses, then run ``episodes``.

    Returns CPU and wall ms per frame (after :data:`WARMUP_FRAMES`), CPU and wall s per
    episode, the SHA-256 of the frames and the episodes' data, the OpenGL renderer's name.
    """
    from rfl.config import compose_config
    from rfl.learn.observations import HAND_CAMERA
    from rfl.sim import build_env
    from rfl.sim.render import CameraRenderer

    cfg = compose_config(list(VISION_OVERRIDES))
    env = build_env(cfg)
    env.reset()
    renderer = CameraRenderer(env.physics, HAND_CAMERA, cfg.world.camera_size_px)
    from OpenGL import GL

    gl_renderer = GL.glGetString(GL.GL_RENDERER).decode()
    digest = hashlib.sha256()
    cpu0 = wall0 = 0.0
    for i in random_arm_poses(env.physics, FRAMES):
        if i == WARMUP_FRAMES:
            usage = resource.getrusage(resource.RUSAGE_SELF)
            cpu0, wall0 = usage.ru_utime + usage.ru_stime, time.perf_counter()
        digest.update(renderer.render().tobytes())
    usage = resource.getrusage(resource.RUSAGE_SELF)
    n = FRAMES - WARMUP_FRAMES
    figures: dict[str, object] = {
        "cpu_ms": (usage.ru_utime + usage.ru_stime - cpu0) / n * 1e3,
        "wall_ms": (time.perf_counter() - wall0) / n * 1e3,
        "renderer": gl_renderer,
    }
    renderer.close()
    figures.update(_episodes(episodes, digest))
    figures["sha256"] = digest.hexdigest()
    return figures


def _episodes(episodes: int, digest) -> dict[str, float]:
    """CPU and wall seconds per vision episode; the episodes' data go into ``digest``."""
    from rfl.benchmarks.replay import SHORT_RUN_OVERRIDES
    from rfl.config import compose_config
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner

    runner = EpisodeRunner(compose_config([*VISION_OVERRIDES, *SHORT_RUN_OVERRIDES]))
    runner.run(EpisodeJob("train", 0, 0, 0.016, 0.0))  # warm-up: JIT caches, first frame
    usage = resource.getrusage(resource.RUSAGE_SELF)
    cpu0, wall0 = usage.ru_utime + usage.ru_stime, time.perf_counter()
    for episode in range(1, episodes + 1):
        data = runner.run(EpisodeJob("train", 0, episode, 0.016, 0.0))
        for array in (data.pixels, data.actions, data.rewards, data.obs):
            digest.update(array.tobytes())
        digest.update(repr((data.success, data.fault, data.physics_steps)).encode())
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "episode_cpu_s": (usage.ru_utime + usage.ru_stime - cpu0) / max(1, episodes),
        "episode_wall_s": (time.perf_counter() - wall0) / max(1, episodes),
    }


def in_subprocess(lp_num_threads: int, episodes: int = EPISODES) -> dict[str, object]:
    """:func:`frames_run` in a fresh Python process with ``LP_NUM_THREADS`` set."""
    env = {**os.environ, "LP_NUM_THREADS": str(lp_num_threads)}
    code = (
        "import json, rfl.benchmarks.render_threads as r; "
        f"print(json.dumps(r.frames_run({episodes})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def render_threads() -> dict[str, float]:
    """The figures of the module docstring."""
    workers = len(os.sched_getaffinity(0))
    runs: dict[int, list[dict[str, object]]] = {0: [], workers: []}
    for _ in range(PAIRS):
        for threads in runs:
            runs[threads].append(in_subprocess(threads))

    def best(threads: int, key: str) -> float:
        return min(float(run[key]) for run in runs[threads])

    digests = {str(run["sha256"]) for group in runs.values() for run in group}
    return {
        "render_in_thread_cpu_ratio": best(workers, "cpu_ms") / best(0, "cpu_ms"),
        "render_in_thread_wall_ratio": best(workers, "wall_ms") / best(0, "wall_ms"),
        "render_in_thread_episode_cpu_ratio": best(workers, "episode_cpu_s")
        / best(0, "episode_cpu_s"),
        "render_in_thread_episode_wall_ratio": best(workers, "episode_wall_s")
        / best(0, "episode_wall_s"),
        "render_in_thread_bit_identical": float(len(digests) == 1),
        "render_in_thread_is_llvmpipe": float("llvmpipe" in str(runs[0][0]["renderer"])),
    }
