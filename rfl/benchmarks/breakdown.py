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
add up to the wall time (``other``: what no timer covers). The same timers also take CPU
time (``time.thread_time``; the CPU columns add up to the CPU time of both processes over
the run), which other processes on a shared machine disturb less than wall time:

- ``physics, free space`` / ``physics, in contact``: the time of the 1 kHz kernel
  (:func:`rfl.sim.loop.run_period`, called by ``InsertionTask.run_physics``) in control
  periods without / with a MuJoCo contact (``data.ncon`` at the period's start or end), less
  the controller's share below. Training episodes only.
- ``controller + residual (kernel)``: the kernel's controller path per physics step
  (:func:`rfl.control.impedance.impedance_step` with the joint-feedback and joint-torque
  residual adds and the robot's torque limits, timed alone in a compiled loop of 20000
  steps in this process; its CPU time for the CPU column) times the training episodes'
  physics steps.
- ``per-control-step Python``: ``reset_to_policy`` and ``step_to_policy`` (composer's
  reset and step, the state machine's tick, the set-point, the residual split, the
  gating between policy and controller states) less the kernel.
- ``observation building``: ``ObservationBuilder`` calls (``reset`` and per policy step).
- ``policy forward + sampling``: ``ModelPolicy.act``: the actor-critic's step (the numba
  kernel of :mod:`rfl.learn.policy_kernel`, or the model's torch ``step``), the exploration
  noise and the log-probability.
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
        self.cpu_start: float | None = None
        self.seconds: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))

    def add(self, key: str, value: float, cpu: float | None = None) -> None:
        """Add wall seconds (or a count) to ``key`` and CPU seconds to ``cpu:key``."""
        self.seconds[self.bucket][key] += value
        if cpu is not None:
            self.seconds[self.bucket][CPU + key] += cpu

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {bucket: dict(values) for bucket, values in self.seconds.items()}


_TIMERS = _Timers()
CPU = "cpu:"
"""Prefix of the CPU-time keys (``time.thread_time``) beside the wall-time ones."""


def _now() -> tuple[float, float]:
    return time.perf_counter(), time.thread_time()


def _add_since(key: str, start: tuple[float, float]) -> None:
    wall, cpu = _now()
    _TIMERS.add(key, wall - start[0], cpu - start[1])


def _wrap(owner: object, name: str, key: str, undo: list) -> None:
    """Replace ``owner.name`` by a timed version that adds its seconds to ``key``."""
    own = name in vars(owner)
    original = getattr(owner, name)

    @functools.wraps(original)
    def timed(*args, **kwargs):
        start = _now()
        try:
            return original(*args, **kwargs)
        finally:
            _add_since(key, start)

    setattr(owner, name, timed)
    undo.append((owner, name, original if own else None))


def _install_worker_timers() -> list:
    """Timers in an episode worker process (see the module docstring)."""
    from rfl.control.fsm import InsertionStateMachine
    from rfl.learn import rollout
    from rfl.learn.observations import ObservationBuilder
    from rfl.sim.insertion import InsertionEnvironment, InsertionTask
    from rfl.sim.loop import STAT_PHYSICS_STEPS

    undo: list = []
    run = rollout.EpisodeRunner.run

    def timed_run(self, job):
        _TIMERS.bucket = "warmup" if job.env_id == WARMUP_ENV_ID else job.split
        if _TIMERS.bucket != "warmup" and _TIMERS.cpu_start is None:
            _TIMERS.cpu_start = time.process_time()  # the worker's CPU from its first job on
        start = _now()
        try:
            return run(self, job)
        finally:
            _add_since("episode", start)
            _TIMERS.add("episodes", 1)

    rollout.EpisodeRunner.run = timed_run
    undo.append((rollout.EpisodeRunner, "run", run))
    run_physics = InsertionTask.run_physics

    def timed_run_physics(self, physics, n_steps=None):
        before = physics.data.ncon
        steps = self.stats[STAT_PHYSICS_STEPS]
        start = _now()
        try:
            return run_physics(self, physics, n_steps)
        finally:
            kind = "contact" if (before or physics.data.ncon) else "free"
            _add_since(f"kernel_{kind}", start)
            _TIMERS.add(f"steps_{kind}", float(self.stats[STAT_PHYSICS_STEPS] - steps))

    InsertionTask.run_physics = timed_run_physics
    undo.append((InsertionTask, "run_physics", run_physics))
    _wrap(InsertionEnvironment, "reset_to_policy", "env", undo)
    _wrap(InsertionEnvironment, "step_to_policy", "env", undo)
    _wrap(InsertionEnvironment, "reset", "composer_reset", undo)
    _wrap(InsertionStateMachine, "tick", "fsm_tick", undo)
    _wrap(ObservationBuilder, "__call__", "observation", undo)
    _wrap(ObservationBuilder, "reset", "observation", undo)
    _wrap(rollout.ModelPolicy, "act", "policy", undo)  # forward, sampling, log-probability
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
        if _TIMERS.cpu_start is not None:
            _TIMERS.bucket = "process"
            _TIMERS.add("cpu", time.process_time() - _TIMERS.cpu_start)
        path = Path(out_dir) / f"worker-{os.getpid()}.json"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(_TIMERS.as_dict()))
        tmp.replace(path)


@numba.njit  # not cached: numba would not see edits of the code it times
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


def controller_seconds_per_step(cfg: DictConfig, n_steps: int = 20000) -> tuple[float, float]:
    """The kernel's controller path per physics step, (wall, CPU) seconds (best of 3 each),
    at the policy's first state of an episode (the controller's set-point and adaptive
    state as they are there)."""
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
    best = [float("inf"), float("inf")]
    for _ in range(3):
        start = _now()
        _controller_loop(*args, n_steps)
        end = _now()
        best = [min(b, e - s) for b, e, s in zip(best, end, start, strict=True)]
    env.close()
    return best[0] / n_steps, best[1] / n_steps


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
    total_s: float,
    worker: dict[str, dict[str, float]],
    learner: dict[str, float],
    controller_s: float,
    clock: str = "",
) -> dict[str, float]:
    """Seconds of each row of :data:`ROWS` from the timers (see the module docstring).

    ``clock`` "" takes the wall times and ``total_s`` is the run's wall time; :data:`CPU`
    takes the CPU times, and ``total_s`` is the CPU time of both processes.
    """

    def pick(values: dict[str, float]) -> defaultdict:
        picked = {k[len(clock) :]: v for k, v in values.items() if k.startswith(clock)}
        for count in ("steps_free", "steps_contact", "episodes"):
            picked[count] = values.get(count, 0.0)
        return defaultdict(float, picked)

    train = pick(worker.get("train", {}))
    evals = pick(worker.get("eval", {}))
    learner = pick(learner)
    kernel_free, kernel_contact = train["kernel_free"], train["kernel_contact"]
    rows = {
        "physics_free": kernel_free - controller_s * train["steps_free"],
        "physics_contact": kernel_contact - controller_s * train["steps_contact"],
        "controller": controller_s * (train["steps_free"] + train["steps_contact"]),
        "python_control_step": train["env"] - kernel_free - kernel_contact,
        "observation": train["observation"],
        "policy": train["policy"],
        "episode_loop": train["episode"] - train["env"] - train["observation"] - train["policy"],
        "transfer": train["transfer"] + evals["transfer"] + learner["transfer"],
        "ppo": learner["ppo"],
        "evaluation": evals["episode"],
        "checkpoint": learner["checkpoint"],
    }
    rows["other"] = total_s - sum(rows.values())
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
            t0, cpu0 = time.perf_counter(), time.process_time()
            trainer.train()
            wall_s = time.perf_counter() - t0
            learner_cpu_s = time.process_time() - cpu0
            learner = dict(_TIMERS.seconds["learner"])
        finally:
            _undo(undo)
        worker = _read_workers(out_dir)
    controller_s, controller_cpu_s = controller_seconds_per_step(tcfg)
    rows = rows_from_timers(wall_s, worker, learner, controller_s)
    cpu_s = learner_cpu_s + worker.get("process", {}).get("cpu", 0.0)
    cpu_rows = rows_from_timers(cpu_s, worker, learner, controller_cpu_s, clock=CPU)
    train = worker.get("train", {})
    n_train = round(train.get("episodes", 0))
    _print_table(rows, wall_s, cpu_rows, cpu_s, n_train, train, tcfg)
    figures = {f"breakdown_{key}_pct": 100.0 * rows[key] / wall_s for key, _ in ROWS}
    figures.update({f"breakdown_{key}_cpu_pct": 100.0 * cpu_rows[key] / cpu_s for key, _ in ROWS})
    figures.update(
        breakdown_wall_s=wall_s,
        breakdown_cpu_s=cpu_s,
        breakdown_s_per_train_episode=wall_s / max(n_train, 1),
        breakdown_controller_us_per_step=controller_s * 1e6,
        breakdown_free_steps_per_train_episode=train.get("steps_free", 0.0) / max(n_train, 1),
        breakdown_contact_steps_per_train_episode=train.get("steps_contact", 0.0) / max(n_train, 1),
    )
    return figures


def _print_table(
    rows: dict[str, float],
    wall_s: float,
    cpu_rows: dict[str, float],
    cpu_s: float,
    n_train: int,
    train: dict,
    cfg: DictConfig,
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
        f"episodes, 1 worker, wall {wall_s:.1f} s, CPU {cpu_s:.1f} s (load average "
        f"{os.getloadavg()[0]:.1f})"
    )
    width = max(len(label) for _, label in ROWS) + 2
    out(f"{'part':<{width}}{'wall s':>8}{'%':>7}{'ms/train ep':>13}{'CPU s':>8}{'%':>7}")
    n = max(n_train, 1)
    for key, label in ROWS:
        seconds, cpu = rows[key], cpu_rows[key]
        out(
            f"{label:<{width}}{seconds:8.2f}{100 * seconds / wall_s:7.1f}"
            f"{1e3 * seconds / n:13.1f}{cpu:8.2f}{100 * cpu / cpu_s:7.1f}"
        )
    total = f"{wall_s:8.2f}{100.0:7.1f}{1e3 * wall_s / n:13.1f}{cpu_s:8.2f}{100.0:7.1f}"
    out(f"{'total':<{width}}{total}")
    steps = train.get("steps_free", 0.0) + train.get("steps_contact", 0.0)
    out(
        f"of which: state machine tick {train.get('fsm_tick', 0.0):.2f} s, composer reset "
        f"{train.get('composer_reset', 0.0):.2f} s; physics steps per training episode "
        f"{steps / max(n_train, 1):.0f} ({train.get('steps_free', 0.0) / max(steps, 1):.0%} "
        f"in free space)"
    )
