"""``python -m rfl.bench``: the performance figures of rfl, as ratios measured in one run.

These machines are noisy, so every figure that matters is a ratio of two timings taken in
the same process, back to back. Absolute times are printed for context only.

Figures (name: meaning):

- ``mj_step_us``: one bare ``mujoco.mj_step`` of the peg-in-hole world, arm in free space.
- ``composer_substep_us``: one physics substep through ``composer.Environment.step``
  (the task's trivial ``before_step`` sets the torques; observables on).
- ``composer_substep_ratio``: ``composer_substep_us / mj_step_us``.
- ``render_hand_camera_ms``: one 84x84 RGB frame of the hand camera (``MUJOCO_GL``, shadows,
  reflections and skybox off).
- ``render_frame_buffer_ratio``: CPU time per frame with the model's 640x480 offscreen
  buffer over that with a frame-sized one, ``CameraRenderer``'s default (same pixels).
- ``render_in_thread_*``: frames and vision episodes with llvmpipe's worker threads over
  in the calling thread, ``import rfl``'s default (:mod:`rfl.benchmarks.render_threads`).
- ``physics_step_ratio`` (``_adaptive``): one whole controller-only episode at
  ``uncertainty=none``, stepped through ``env.step`` (state machine, composer, the 1 kHz
  kernel with the controller), over the replay of the same physics steps with the recorded
  torques through ``mujoco.rollout`` (C, no Python per step). ``episode_step_us`` and
  ``rollout_step_us`` are the two per physics step.
- ``physics_step_ratio_<mode>``: the same for each residual mode, with a constant action of
  0.05 in the policy's states (so the mode's residual path runs: IK at every physics step
  for ``pose_feedback``, J^T w for ``wrench``).
- ``fk_jacobian_us``, ``ik_dls_us``: the controller's kinematic model, per call.
- ``train_episode_ratio``: a short training run (hybrid, ``uncertainty=both``, 16 training
  and 16 evaluation episodes in one process: rollouts, policy, PPO updates, curriculum,
  metrics and checkpoints) per physics step, over the ``mujoco.rollout`` replay per physics
  step of that run's own episodes (the run made once more with the same seed and every
  episode recorded, :func:`rfl.benchmarks.replay.record_training_run`); the run is timed
  :data:`LEARN_REPEATS` times, each time followed by the replay, and the fastest of each
  counts. Its physics steps are every step of its episodes, those of a restored prefix
  (:mod:`rfl.sim.prefix`) included.
  ``train_replay_step_us`` is the replay per physics step, ``train_replay_max_qpos_deviation``
  the largest gap between an episode's last joint positions and its replay's (0: the same
  physics). ``train_kernel_replay_ratio``: the run's seconds in the 1 kHz kernel (physics
  and controller of the steps it simulates, not those of a restored prefix) over that
  replay; the rest of ``train_episode_ratio`` is everything else in the run.
  ``train_episode_ratio_controller_replay`` divides by the replay of 4 controller-only
  episodes instead (the reference before; their replay costs less per step than the
  run's own). ``train_s_per_episode`` is the run's wall time per episode
  (training and evaluation episodes).
- ``parallel_speedup``: the same 32 episodes on 1 worker process over on 2, each handed to
  whichever worker is free (:func:`rfl.benchmarks.parallel.pool_seconds`).
- ``parallel_ceiling``, ``sweep_layout_speedup``, ``sweep_job_s_*``: bare physics in 2
  pinned processes over 1 (the cores' own limit on any 2-worker speed-up), and two short
  training runs as a local sweep runs them, one core per job against two
  (:mod:`rfl.benchmarks.parallel`).
- ``paper_fig5_runs``, ``paper_fig5_node_hours_64``, ``quick_run_minutes_2cores``: the
  paper-scale Fig. 5 sweep on a 64-core node and one scale=quick run on 2 cores, from
  ``train_s_per_episode`` and ``parallel_speedup``; formulas in
  :mod:`rfl.benchmarks.projection`.
- ``prefix_cache_*``, ``sector_cull_*``: exact cuts of the simulation's cost, on against off
  (:mod:`rfl.benchmarks.cuts`).
- ``breakdown_*``: the shares of a training run's wall time (:mod:`rfl.benchmarks.breakdown`;
  ``--only breakdown`` prints the table).
- ``ppo_*``: one PPO update at scale=quick's size (16 episodes) and its share of a
  training episode's cost on one core (:mod:`rfl.benchmarks.ppo`).
- ``policy_step_*``: one rollout policy step, the plain module against TorchRL's module
  paths, same weights (:mod:`rfl.benchmarks.policy_step`).
- ``vision_*``: Fig. 3's vision path: the frame, the CNN step, a vision training episode
  over its physics replay, frames per policy step (:mod:`rfl.benchmarks.vision`).

Usage: ``python -m rfl.bench [--out FILE.json] [--only NAME ...] [overrides ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable

import mujoco
import numpy as np
from omegaconf import DictConfig

BenchFn = Callable[[DictConfig], dict[str, float]]
BENCHES: dict[str, BenchFn] = {}

LEARN_REPEATS = 2
"""Timed short training runs (each followed by a replay of its episodes) of ``learn``; the
fastest run and the fastest replay make its ratios."""


def bench(name: str) -> Callable[[BenchFn], BenchFn]:
    """Register a benchmark group; it returns named figures."""

    def register(fn: BenchFn) -> BenchFn:
        BENCHES[name] = fn
        return fn

    return register


def _best_of(fn: Callable[[], float], repeats: int = 5) -> float:
    """Smallest of ``repeats`` timings: the least disturbed by other processes."""
    return min(fn() for _ in range(repeats))


@bench("physics")
def bench_physics(cfg: DictConfig) -> dict[str, float]:
    """Bare mj_step against one composer substep, same world, same run."""
    from rfl.sim import build_env

    env = build_env(cfg, pos_std_m=0.0, ori_std_rad=0.0, raw_torque=True)
    n_sub = round(env.control_timestep() / cfg.world.physics_timestep_s)
    action = np.zeros(7)
    n_steps = 2000

    def time_bare() -> float:
        env.reset()  # same start state as the composer run
        model, data = env.physics.model.ptr, env.physics.data.ptr
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, n_steps)
        return (time.perf_counter() - t0) / n_steps

    def time_composer() -> float:
        env.reset()
        n_control = n_steps // n_sub
        t0 = time.perf_counter()
        for _ in range(n_control):
            env.step(action)
        return (time.perf_counter() - t0) / (n_control * n_sub)

    time_bare()
    time_composer()
    bare, comp = [], []
    for _ in range(5):  # interleaved, so both see the same machine load
        bare.append(time_bare())
        comp.append(time_composer())
    mj_step_s, composer_s = min(bare), min(comp)
    return {
        "mj_step_us": mj_step_s * 1e6,
        "composer_substep_us": composer_s * 1e6,
        "composer_substep_ratio": composer_s / mj_step_s,
    }


@bench("render")
def bench_render(cfg: DictConfig) -> dict[str, float]:
    """One 84x84 frame of the hand camera."""
    from rfl.learn.observations import HAND_CAMERA
    from rfl.sim import build_env
    from rfl.sim.render import CameraRenderer

    env = build_env(cfg, pos_std_m=0.0, ori_std_rad=0.0, raw_torque=True)
    env.reset()
    renderer = CameraRenderer(env.physics, HAND_CAMERA, cfg.world.camera_size_px)
    renderer.render()
    n = 100

    def frames() -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            renderer.render()
        return (time.perf_counter() - t0) / n

    per_frame = _best_of(frames)
    renderer.close()
    return {
        "render_hand_camera_ms": per_frame * 1e3,
        "render_frame_buffer_ratio": frame_buffer_ratio(env.physics, cfg.world.camera_size_px),
    }


def frame_buffer_ratio(physics, size_px: int, frames: int = 300) -> float:
    """CPU time per hand-camera frame with the model's 640x480 offscreen buffer over that
    with a frame-sized one (:class:`rfl.sim.render.CameraRenderer`'s default): both renderers
    in turn at each of ``frames`` seeded random arm poses, which one goes first alternating."""
    from rfl.benchmarks.render_threads import random_arm_poses
    from rfl.learn.observations import HAND_CAMERA
    from rfl.sim.render import CameraRenderer

    renderers = [
        CameraRenderer(physics, HAND_CAMERA, size_px, frame_sized_buffer=sized)
        for sized in (False, True)
    ]
    seconds = [0.0, 0.0]
    for i in random_arm_poses(physics, frames):
        for k in (0, 1) if i % 2 == 0 else (1, 0):
            t0 = time.process_time()
            renderers[k].render()
            seconds[k] += time.process_time() - t0
    for renderer in renderers:
        renderer.close()
    return seconds[0] / seconds[1]


@bench("render_threads")
def bench_render_threads(cfg: DictConfig) -> dict[str, float]:
    """llvmpipe threads against the calling thread (:mod:`rfl.benchmarks.render_threads`)."""
    from rfl.benchmarks.render_threads import render_threads

    return render_threads()


def _episode_vs_rollout(
    cfg: DictConfig, repeats: int = 5, action_value: float = 0.0
) -> tuple[float, float, int]:
    """Best wall time of one whole episode's stepping and of its ``mujoco.rollout`` replay.

    Returns (episode seconds, replay seconds, physics steps). Episodes are recorded by
    :func:`rfl.benchmarks.replay.record_episode` and each replayed twice, interleaved so
    that both see the same machine load.
    """
    from rfl.benchmarks.replay import record_episode, replay_s
    from rfl.sim import build_env

    env = build_env(cfg)
    best_episode = best_replay = float("inf")
    for _ in range(repeats):
        initial, control, episode_s = record_episode(env, action_value)
        best_episode = min(best_episode, episode_s)
        for _ in range(2):
            best_replay = min(best_replay, replay_s(env.physics.model.ptr, initial, control))
    return best_episode, best_replay, len(control)


@bench("control")
def bench_control(cfg: DictConfig) -> dict[str, float]:
    """Controller-only episodes at uncertainty=none against their mujoco.rollout replay."""
    from rfl.benchmarks.kinematics import kinematics_figures
    from rfl.config import compose_config

    figures: dict[str, float] = {}
    for controller in ("impedance", "adaptive"):
        ccfg = compose_config(["uncertainty=none", f"controller={controller}"])
        episode_s, replay_s, steps = _episode_vs_rollout(ccfg)
        suffix = "" if controller == "impedance" else "_adaptive"
        figures[f"physics_step_ratio{suffix}"] = episode_s / replay_s
        figures[f"episode_step_us{suffix}"] = episode_s / steps * 1e6
        figures[f"rollout_step_us{suffix}"] = replay_s / steps * 1e6
    for mode in ("effort", "wrench", "joint_feedback", "pose_feedback", "hybrid", "scratch"):
        mcfg = compose_config(["uncertainty=none", f"residual={mode}"])
        episode_s, replay_s, steps = _episode_vs_rollout(mcfg, repeats=3, action_value=0.05)
        figures[f"physics_step_ratio_{mode}"] = episode_s / replay_s
    kin = kinematics_figures()
    figures["fk_jacobian_us"] = kin["fk_jacobian_us"]
    figures["ik_dls_us"] = kin["ik_dls_us"]
    return figures


@bench("learn")
def bench_learn(cfg: DictConfig) -> dict[str, float]:
    """Training cost per episode against the physics replay; 2 workers against 1."""
    import tempfile
    from pathlib import Path

    from rfl.benchmarks.parallel import pool_seconds
    from rfl.benchmarks.projection import projections
    from rfl.benchmarks.replay import (
        SHORT_RUN_OVERRIDES,
        record_training_run,
        replay_recorded,
        replay_s_per_step,
    )
    from rfl.config import compose_config
    from rfl.learn.trainer import Trainer
    from rfl.sim.insertion import InsertionTask

    tcfg = compose_config(["residual=hybrid", "uncertainty=both", *SHORT_RUN_OVERRIDES])
    recorded = record_training_run(tcfg)  # the episodes every timed run below makes

    def timed_run() -> tuple[float, float, float, Trainer]:
        """(run s, the learner's PPO and checkpoint s, kernel s, the trainer)."""
        serial = {"s": 0.0}
        kernel = {"s": 0.0}  # the 1 kHz kernel: physics and controller of simulated steps

        def timed(method, into):
            def wrapper(*args, **kwargs):
                t0 = time.perf_counter()
                try:
                    return method(*args, **kwargs)
                finally:
                    into["s"] += time.perf_counter() - t0

            return wrapper

        learn, save, physics = Trainer._learn, Trainer.save, InsertionTask.run_physics
        Trainer._learn, Trainer.save = timed(learn, serial), timed(save, serial)
        InsertionTask.run_physics = timed(physics, kernel)
        try:
            with tempfile.TemporaryDirectory() as tmp:
                trainer = Trainer(tcfg, Path(tmp), progress=False)
                t0 = time.perf_counter()
                trainer.train()
                train_s = time.perf_counter() - t0
        finally:
            Trainer._learn, Trainer.save = learn, save
            InsertionTask.run_physics = physics
        return train_s, serial["s"], kernel["s"], trainer

    # Runs and replays interleaved, the best of each kept (the host's speed drifts).
    runs, replays, controller_replays = [], [], []
    for _ in range(LEARN_REPEATS):
        runs.append(timed_run())
        replays.append(replay_recorded(recorded))
        controller_replays.append(replay_s_per_step(tcfg, 4))
    train_s, serial_s, kernel_s, trainer = min(runs, key=lambda run: run[0])
    replay = min(replays, key=lambda r: r.seconds)
    counters = trainer.counters
    env_steps = counters.env_steps
    n_train = counters.train_episodes
    n_episodes = n_train + sum(counters.eval_episodes)  # zero-shot, periodic, final
    if replay.steps != env_steps:
        raise RuntimeError(f"replayed {replay.steps} physics steps, the run made {env_steps}")
    train_step_s = train_s / env_steps
    speedup = pool_seconds(1) / pool_seconds(2)
    figures = {
        "train_episode_ratio": train_step_s / (replay.seconds / replay.steps),
        "train_replay_step_us": replay.seconds / replay.steps * 1e6,
        "train_replay_max_qpos_deviation": max(r.max_qpos_deviation for r in replays),
        "train_kernel_replay_ratio": kernel_s / replay.seconds,
        "train_episode_ratio_controller_replay": train_step_s / min(controller_replays),
        "train_s_per_episode": train_s / n_episodes,
        "parallel_speedup": speedup,
    }
    figures.update(
        projections(train_s / n_episodes, serial_s / n_train, n_train / n_episodes, speedup)
    )
    return figures


@bench("cuts")
def bench_cuts(cfg: DictConfig) -> dict[str, float]:
    """Each exact cut of the simulation's cost, off against on (:mod:`rfl.benchmarks.cuts`)."""
    from rfl.benchmarks.cuts import bench_cuts as cuts

    return cuts(cfg)


@bench("breakdown")
def bench_breakdown(cfg: DictConfig) -> dict[str, float]:
    """Shares of a training run's wall time (:mod:`rfl.benchmarks.breakdown`)."""
    from rfl.benchmarks.breakdown import breakdown

    return breakdown(cfg)


@bench("vision")
def bench_vision(cfg: DictConfig) -> dict[str, float]:
    """Fig. 3's vision path: frame, CNN step, training episode (:mod:`rfl.benchmarks.vision`)."""
    from rfl.benchmarks.vision import vision

    return vision(cfg)


@bench("parallel")
def bench_parallel(cfg: DictConfig) -> dict[str, float]:
    """The cores' parallel ceiling and a sweep's jobs layout (:mod:`rfl.benchmarks.parallel`)."""
    from rfl.benchmarks.parallel import parallel

    return parallel(cfg)


@bench("ppo")
def bench_ppo(cfg: DictConfig) -> dict[str, float]:
    """One PPO update at scale=quick's size (:mod:`rfl.benchmarks.ppo`)."""
    from rfl.benchmarks.ppo import ppo

    return ppo(cfg)


@bench("policy_step")
def bench_policy_step(cfg: DictConfig) -> dict[str, float]:
    """One policy step, plain module against TorchRL's (:mod:`rfl.benchmarks.policy_step`)."""
    from rfl.benchmarks.policy_step import policy_step

    return policy_step(cfg)


def _header() -> dict[str, object]:
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "mujoco": mujoco.__version__,
        "cpus": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
        # Other processes on the machine at the end of the run (1, 5, 15 min averages).
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }


def run(names: list[str], overrides: list[str]) -> dict[str, float]:
    """Run the named benchmark groups and return all their figures."""
    from rfl.config import compose_config

    cfg = compose_config(overrides)
    figures: dict[str, float] = {}
    for name in names:
        print(f"[rfl.bench] {name} ...", file=sys.stderr, flush=True)
        figures.update(BENCHES[name](cfg))
    return figures


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; Hydra overrides (``key=value``) may come anywhere, after ``--only`` too."""
    parser = argparse.ArgumentParser(
        prog="python -m rfl.bench", description="Measure rfl's performance figures."
    )
    parser.add_argument("--out", help="write the figures as a JSON object to this file")
    parser.add_argument(
        "--only", nargs="+", choices=sorted(BENCHES), help="run only these benchmark groups"
    )
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. world.bore_sectors=16")
    argv = sys.argv[1:] if argv is None else argv
    if "--" not in argv:  # an override after --only would be read as a group name
        is_override = [
            "=" in arg and not arg.startswith("-") and (i == 0 or argv[i - 1] != "--out")
            for i, arg in enumerate(argv)
        ]
        options = [arg for arg, override in zip(argv, is_override, strict=True) if not override]
        overrides = [arg for arg, override in zip(argv, is_override, strict=True) if override]
        argv = [*options, "--", *overrides]
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    names = args.only or list(BENCHES)
    figures = run(names, args.overrides)
    width = max(len(k) for k in figures)
    print(f"{'figure':<{width}}  value")
    for key, value in figures.items():
        small = value != 0 and abs(value) < 1e-3  # a deviation, not a time or ratio
        print(f"{key:<{width}}  {value:10.3e}" if small else f"{key:<{width}}  {value:10.3f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"figures": figures, "machine": _header()}, f, indent=2)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
