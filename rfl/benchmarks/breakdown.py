"""Where the wall time of training goes: ``python -m rfl.bench --only breakdown``.

One short training run (``Trainer.train``) of the composed config (``python -m rfl.run``'s
defaults: residual=hybrid, controller=adaptive, uncertainty=both) with one episode worker
process, at a scale with the paper's proportions: :data:`SCALE` (64 training episodes on 4
training environments, a PPO update every 16, one evaluation point of 4 episodes, 2
zero-shot and 2 final evaluation episodes: 12.5 % evaluation episodes, against 9.7 % at
scale=quick and 10.6 % at scale=paper). The worker runs one warm-up episode first (imports,
JIT caches), outside the timed run.

Timers wrap functions in both processes (in this module only; nothing in ``rfl`` is
changed). Each row is one part of the run's wall time, exclusive of the others, so the rows
add up to the wall time (``other``: what no timer covers):

- ``physics, free space`` / ``physics, in contact``: the time of the 1 kHz kernel
  (:func:`rfl.sim.loop.run_period`, called by ``InsertionTask.run_physics``) in control
  periods without / with a MuJoCo contact (``data.ncon`` at the period's start or end), less
  the controller's share below. Training episodes only.
- ``controller + residual (kernel)``: the kernel's controller path per physics step
  (:func:`rfl.control.impedance.impedance_step` with the joint-feedback and joint-torque
  residual adds and the robot's torque limits, timed alone in a compiled loop of 20000
  steps in this process) times the training episodes' physics steps.
- ``per-control-step Python``: ``reset_to_policy`` and ``step_to_policy`` (composer's
  reset and step, the state machine's tick, the set-point, the residual split, the
  gating between policy and controller states) less the kernel.
- ``observation building``: ``ObservationBuilder`` calls (``reset`` and per policy step).
- ``policy forward + sampling``: the actor-critic's ``step``, the exploration noise and the
  log-probability.
- ``episode loop, rest``: the rest of ``EpisodeRunner.run`` (lists, array conversions).
- ``inter-process transfer``: the worker's ``Connection.send`` of each episode's data
  (pickling and the pipe) and the learner's ``send`` (weights, jobs) and ``recv``.
- ``PPO update``: ``Trainer._learn`` (curriculum update, batching, GAE, the update).
- ``evaluation episodes``: whole evaluation episodes (zero-shot, periodic, final) in the
  worker, all their parts.
- ``checkpoint + tables``: ``Trainer.save``.
"""

from __future__ import annotations

import functools
import json
import multiprocessing.connection
import os
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from omegaconf import DictConfig, OmegaConf, open_dict

from rfl.control.impedance import impedance_step, limit_torque

SCALE = {
    "train_episodes": 64,
    "eval_interval": 64,
    "eval_episodes": 4,
    "zero_shot_episodes": 2,
    "final_eval_episodes": 2,
    "critic_warmup_episodes": 16,
    "n_train_envs": 4,
    "n_eval_envs": 4,
    "episodes_per_update": 16,
    "workers": 1,
}
"""The scale of the timed run (``scale.*``)."""

WARMUP_ENV_ID = 99_999
"""Environment id of the worker's untimed warm-up episode."""

ROWS = (
    ("physics_free", "physics, free space"),
    ("physics_contact", "physics, in contact"),
    ("controller", "controller + residual (kernel)"),
    ("python_control_step", "per-control-step Python"),
    ("observation", "observation building"),
    ("policy", "policy forward + sampling"),
    ("episode_loop", "episode loop, rest"),
    ("transfer", "inter-process transfer"),
    ("ppo", "PPO update"),
    ("evaluation", "evaluation episodes"),
    ("checkpoint", "checkpoint + tables"),
    ("other", "other"),
)
"""(figure key, table label) of each row, in table order."""


class _Timers:
    """Seconds and counts per (bucket, key); the bucket is the current job's split."""

    def __init__(self) -> None:
        self.bucket = "setup"
        self.seconds: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))

    def add(self, key: str, value: float) -> None:
        self.seconds[self.bucket][key] += value

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {bucket: dict(values) for bucket, values in self.seconds.items()}


_TIMERS = _Timers()


def _wrap(owner: object, name: str, key: str, undo: list) -> None:
    """Replace ``owner.name`` by a timed version that adds its seconds to ``key``."""
    own = name in vars(owner)
    original = getattr(owner, name)

    @functools.wraps(original)
    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            _TIMERS.add(key, time.perf_counter() - t0)

    setattr(owner, name, timed)
    undo.append((owner, name, original if own else None))


def _install_worker_timers() -> list:
    """Timers in an episode worker process (see the module docstring)."""
    from rfl.control.fsm import InsertionStateMachine
    from rfl.learn import models, rollout
    from rfl.learn.observations import ObservationBuilder
    from rfl.sim.insertion import InsertionEnvironment, InsertionTask
    from rfl.sim.loop import STAT_PHYSICS_STEPS

    undo: list = []
    run = rollout.EpisodeRunner.run

    def timed_run(self, job):
        _TIMERS.bucket = "warmup" if job.env_id == WARMUP_ENV_ID else job.split
        t0 = time.perf_counter()
        try:
            return run(self, job)
        finally:
            _TIMERS.add("episode", time.perf_counter() - t0)
            _TIMERS.add("episodes", 1)

    rollout.EpisodeRunner.run = timed_run
    undo.append((rollout.EpisodeRunner, "run", run))
    run_physics = InsertionTask.run_physics

    def timed_run_physics(self, physics, n_steps=None):
        before = physics.data.ncon
        steps = self.stats[STAT_PHYSICS_STEPS]
        t0 = time.perf_counter()
        try:
            return run_physics(self, physics, n_steps)
        finally:
            elapsed = time.perf_counter() - t0
            kind = "contact" if (before or physics.data.ncon) else "free"
            _TIMERS.add(f"kernel_{kind}", elapsed)
            _TIMERS.add(f"steps_{kind}", float(self.stats[STAT_PHYSICS_STEPS] - steps))

    InsertionTask.run_physics = timed_run_physics
    undo.append((InsertionTask, "run_physics", run_physics))
    _wrap(InsertionEnvironment, "reset_to_policy", "env", undo)
    _wrap(InsertionEnvironment, "step_to_policy", "env", undo)
    _wrap(InsertionEnvironment, "reset", "composer_reset", undo)
    _wrap(InsertionStateMachine, "tick", "fsm_tick", undo)
    _wrap(ObservationBuilder, "__call__", "observation", undo)
    _wrap(ObservationBuilder, "reset", "observation", undo)
    for cls in (models.RecurrentActorCritic, models.VisionActorCritic):
        _wrap(cls, "step", "policy", undo)
    _wrap(models.HeldNoise, "sample", "policy", undo)
    _wrap(rollout, "log_prob", "policy", undo)
    _wrap(multiprocessing.connection.Connection, "send", "transfer", undo)
    return undo


def _undo(undo: list) -> None:
    for owner, name, original in reversed(undo):
        if original is None:  # inherited: drop the override
            delattr(owner, name)
        else:
            setattr(owner, name, original)


def _timed_worker(out_dir: str, cfg_yaml: str, conn) -> None:
    """``rfl.learn.rollout._worker`` with the timers; writes them to ``out_dir`` at exit."""
    from rfl.learn import rollout

    _install_worker_timers()
    try:
        rollout._worker(cfg_yaml, conn)
    finally:
        path = Path(out_dir) / f"worker-{os.getpid()}.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(_TIMERS.as_dict()))
        tmp.replace(path)


@numba.njit(cache=True)
def _controller_loop(controller, q, dq, tau, d_q, d_tau, tau_prev, limits, max_delta, n):
    """The kernel's controller path (hybrid residual: joint feedback + joint torques) n times."""
    q_ctrl = np.empty(7)
    tau_c = np.empty(7)
    tau_cmd = np.empty(7)
    total = 0.0
    for _ in range(n):
        for i in range(7):
            q_ctrl[i] = q[i] + d_q[i]
        impedance_step(controller, q_ctrl, dq, tau, tau_c)
        for i in range(7):
            tau_c[i] += d_tau[i]
        limit_torque(tau_c, tau_prev, limits, max_delta, tau_cmd)
        for i in range(7):
            tau_prev[i] = tau_cmd[i]
            total += tau_cmd[i]
    return total


def controller_seconds_per_step(cfg: DictConfig, n_steps: int = 20000) -> float:
    """The kernel's controller path per physics step (best of 3), at the policy's first
    state of an episode (the controller's set-point and adaptive state as they are there)."""
    from rfl.sim import build_env
    from rfl.sim.panda import TORQUE_LIMITS_NM, TORQUE_RATE_LIMIT_NM_S

    env = build_env(cfg)
    env.reset_to_policy()
    task = env.task
    data = env.physics.data
    q, dq = data.qpos[:7].copy(), data.qvel[:7].copy()
    tau = np.zeros(7)
    d_q = np.full(7, 1e-3)
    d_tau = np.full(7, 0.1)
    limits = TORQUE_LIMITS_NM.astype(float).copy()
    max_delta = TORQUE_RATE_LIMIT_NM_S * float(cfg.world.physics_timestep_s)
    state = task.controller.state
    args = (state, q, dq, tau, d_q, d_tau, np.zeros(7), limits, max_delta)
    _controller_loop(*args, 10)  # compile or load from the cache
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        _controller_loop(*args, n_steps)
        best = min(best, time.perf_counter() - t0)
    env.close()
    return best / n_steps


def _install_learner_timers(out_dir: str) -> list:
    from rfl.learn import rollout
    from rfl.learn.trainer import Trainer

    undo: list = []
    _wrap(Trainer, "_learn", "ppo", undo)
    _wrap(Trainer, "save", "checkpoint", undo)
    _wrap(multiprocessing.connection.Connection, "send", "transfer", undo)
    _wrap(multiprocessing.connection.Connection, "recv", "transfer", undo)
    worker = rollout._worker
    rollout._worker = functools.partial(_timed_worker, out_dir)
    undo.append((rollout, "_worker", worker))
    return undo


def _read_workers(out_dir: Path, timeout_s: float = 60.0) -> dict[str, dict[str, float]]:
    """The worker's timers (it writes them as it exits), summed over workers."""
    deadline = time.monotonic() + timeout_s
    while not list(out_dir.glob("worker-*.json")):
        if time.monotonic() > deadline:
            raise RuntimeError(f"no worker timers in {out_dir} after {timeout_s:.0f} s")
        time.sleep(0.1)
    total: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for path in out_dir.glob("worker-*.json"):
        for bucket, values in json.loads(path.read_text()).items():
            for key, value in values.items():
                total[bucket][key] += value
    return total


def rows_from_timers(
    wall_s: float,
    worker: dict[str, dict[str, float]],
    learner: dict[str, float],
    controller_s: float,
) -> dict[str, float]:
    """Seconds of each row of :data:`ROWS` from the timers (see the module docstring)."""
    train = defaultdict(float, worker.get("train", {}))
    evals = defaultdict(float, worker.get("eval", {}))
    kernel_free, kernel_contact = train["kernel_free"], train["kernel_contact"]
    rows = {
        "physics_free": kernel_free - controller_s * train["steps_free"],
        "physics_contact": kernel_contact - controller_s * train["steps_contact"],
        "controller": controller_s * (train["steps_free"] + train["steps_contact"]),
        "python_control_step": train["env"] - kernel_free - kernel_contact,
        "observation": train["observation"],
        "policy": train["policy"],
        "episode_loop": train["episode"] - train["env"] - train["observation"] - train["policy"],
        "transfer": train["transfer"] + evals["transfer"] + learner.get("transfer", 0.0),
        "ppo": learner.get("ppo", 0.0),
        "evaluation": evals["episode"],
        "checkpoint": learner.get("checkpoint", 0.0),
    }
    rows["other"] = wall_s - sum(rows.values())
    return rows


def _scaled_config(cfg: DictConfig) -> DictConfig:
    tcfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    with open_dict(tcfg):
        for key, value in SCALE.items():
            tcfg.scale[key] = value
    return tcfg


def breakdown(cfg: DictConfig) -> dict[str, float]:
    """Run the timed training and print the table; returns ``breakdown_*`` figures."""
    from rfl.learn.rollout import EpisodeJob
    from rfl.learn.trainer import Trainer

    tcfg = _scaled_config(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(tmp) / "timers"
        out_dir.mkdir()
        undo = _install_learner_timers(str(out_dir))
        try:
            trainer = Trainer(tcfg, Path(tmp) / "run", progress=False)
            weights = {k: v.detach().clone() for k, v in trainer.model.state_dict().items()}
            warmup = EpisodeJob("eval", WARMUP_ENV_ID, 0, 0.0, 0.0, zero_policy=True)
            trainer.pool.run(weights, [warmup])
            _TIMERS.seconds.clear()
            _TIMERS.bucket = "learner"
            t0 = time.perf_counter()
            trainer.train()
            wall_s = time.perf_counter() - t0
            learner = dict(_TIMERS.seconds["learner"])
        finally:
            _undo(undo)
        worker = _read_workers(out_dir)
    controller_s = controller_seconds_per_step(tcfg)
    rows = rows_from_timers(wall_s, worker, learner, controller_s)
    train = worker.get("train", {})
    n_train = round(train.get("episodes", 0))
    _print_table(rows, wall_s, n_train, train, tcfg)
    figures = {f"breakdown_{key}_pct": 100.0 * rows[key] / wall_s for key, _ in ROWS}
    figures.update(
        breakdown_wall_s=wall_s,
        breakdown_s_per_train_episode=wall_s / max(n_train, 1),
        breakdown_controller_us_per_step=controller_s * 1e6,
        breakdown_free_steps_per_train_episode=train.get("steps_free", 0.0) / max(n_train, 1),
        breakdown_contact_steps_per_train_episode=train.get("steps_contact", 0.0) / max(n_train, 1),
    )
    return figures


def _print_table(
    rows: dict[str, float], wall_s: float, n_train: int, train: dict, cfg: DictConfig
) -> None:
    out: Callable[[str], None] = functools.partial(print, file=sys.stdout)
    n_eval = (
        SCALE["zero_shot_episodes"]
        + SCALE["final_eval_episodes"]
        + SCALE["eval_episodes"] * (SCALE["train_episodes"] // SCALE["eval_interval"])
    )
    out(
        f"breakdown: residual={cfg.residual.name} controller={cfg.controller.name} "
        f"uncertainty={cfg.uncertainty.name}, {n_train} training + {n_eval} evaluation "
        f"episodes, 1 worker, wall {wall_s:.1f} s"
    )
    width = max(len(label) for _, label in ROWS) + 2
    out(f"{'part':<{width}}{'s':>8}{'%':>7}{'ms/train ep':>13}")
    for key, label in ROWS:
        seconds = rows[key]
        per_episode = 1e3 * seconds / max(n_train, 1)
        out(f"{label:<{width}}{seconds:8.2f}{100 * seconds / wall_s:7.1f}{per_episode:13.1f}")
    out(f"{'total':<{width}}{wall_s:8.2f}{100.0:7.1f}{1e3 * wall_s / max(n_train, 1):13.1f}")
    steps = train.get("steps_free", 0.0) + train.get("steps_contact", 0.0)
    out(
        f"of which: state machine tick {train.get('fsm_tick', 0.0):.2f} s, composer reset "
        f"{train.get('composer_reset', 0.0):.2f} s; physics steps per training episode "
        f"{steps / max(n_train, 1):.0f} ({train.get('steps_free', 0.0) / max(steps, 1):.0%} "
        f"in free space)"
    )
