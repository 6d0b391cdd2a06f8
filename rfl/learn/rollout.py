"""Episodes for the learner: one worker process per core, each running whole episodes.

An *episode job* names a logical environment (a training env under its curriculum, or an
evaluation env at the fixed ``eval`` difficulty), an episode index, the hole-pose stds and
whether the policy acts deterministically. Every random draw of the episode comes from
seeds derived from ``(cfg.seed, env_id, episode index)``: the hole pose (the composer
environment's ``random_state`` is re-seeded before each reset) and the policy's action noise
(a ``torch.Generator``). An episode's result therefore does not depend on which worker ran
it or what ran before, so runs are reproducible and resumable from counters alone.

Rollouts use the plain torch model (one ``step`` per policy step, no TensorDict), as the
TorchRL LSTM path costs more than the physics here (DESIGN.md §7); PPO's advantages come
from TorchRL's GAE (:mod:`rfl.learn.ppo`).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import traceback
from dataclasses import asdict, dataclass, field, fields

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from rfl.learn.models import HeldNoise, log_prob, make_model
from rfl.learn.observations import ObservationBuilder

TRAIN = "train"
EVAL = "eval"


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run.

    Attributes:
        split: ``"train"`` (stochastic policy, data for the learner) or ``"eval"``
            (the mean action; ``zero_policy`` for the controller alone).
        env_id: logical environment; seeds derive from it.
        episode: the environment's episode index; seeds derive from it.
        pos_std_m, ori_std_rad: hole-pose stds of this episode.
        zero_policy: send zero actions (the plain controller: the curves' first point).
        inject: testing hook: ``"nan_action"`` or ``"divergence"`` at the 3rd policy step.
    """

    split: str
    env_id: int
    episode: int
    pos_std_m: float
    ori_std_rad: float
    zero_policy: bool = False
    inject: str = ""


@dataclass
class EpisodeData:
    """What one episode produced. Arrays are over its T policy steps.

    Attributes:
        obs: (T, D) float32 state observations (D = 12, 18 with the privileged critic);
            pixels: (T, 84, 84, 3) uint8 or None.
        actions: (T, A) raw Gaussian samples (the env clips them to [-1, 1]).
        log_probs, values, rewards: (T,).
        final_value: the critic's value of the last observation (bootstrap on truncation).
        terminated: ended by success, the state machine or a fault; truncated: time limit.
    """

    job: EpisodeJob
    obs: np.ndarray
    pixels: np.ndarray | None
    actions: np.ndarray
    log_probs: np.ndarray
    values: np.ndarray
    rewards: np.ndarray
    final_value: float
    terminated: bool
    truncated: bool
    success: bool
    fault: str
    policy_steps: int
    physics_steps: int
    extra: dict = field(default_factory=dict)


_EPISODE_ARRAYS = ("obs", "pixels", "actions", "log_probs", "values", "rewards")


def episode_to_state(episode: EpisodeData) -> dict:
    """``episode`` as tensors and plain values (for a ``weights_only`` checkpoint)."""
    state = {f.name: getattr(episode, f.name) for f in fields(EpisodeData)}
    state["job"] = asdict(episode.job)
    for name in _EPISODE_ARRAYS:
        array = state[name]
        state[name] = None if array is None else torch.from_numpy(np.ascontiguousarray(array))
    return state


def episode_from_state(state: dict) -> EpisodeData:
    """The inverse of :func:`episode_to_state` (arrays back to numpy, same dtypes)."""
    values = dict(state)
    values["job"] = EpisodeJob(**values["job"])
    for name in _EPISODE_ARRAYS:
        tensor = values[name]
        values[name] = None if tensor is None else tensor.numpy()
    return EpisodeData(**values)


def episode_seeds(seed: int, env_id: int, episode: int) -> tuple[int, int]:
    """(hole-pose seed for ``np.random.RandomState``, action-noise seed for torch)."""
    words = np.random.SeedSequence([seed, env_id, episode]).generate_state(2)
    return int(words[0]), int(words[1])


class EpisodeRunner:
    """Runs episode jobs on one controlled-insertion environment with a local model copy."""

    def __init__(self, cfg: DictConfig) -> None:
        from rfl.sim import build_env

        torch.set_num_threads(1)
        self.cfg = cfg
        self.env = build_env(cfg)
        self.action_dim = int(self.env.action_spec().shape[0])
        self.builder = ObservationBuilder(cfg, cfg.observation.name)
        self.model = make_model(cfg, self.action_dim)
        self.model.eval()

    def load_weights(self, state_dict: dict) -> None:
        self.model.load_state_dict(state_dict)

    def _obs_tensor(self, obs: dict) -> object:
        state = torch.from_numpy(obs["observation"])[None]
        if "pixels" in obs:
            return {"pixels": torch.from_numpy(obs["pixels"])[None], "state": state}
        return state

    def run(self, job: EpisodeJob) -> EpisodeData:
        from rfl.sim.loop import STAT_PHYSICS_STEPS

        env = self.env
        hole_seed, noise_seed = episode_seeds(int(self.cfg.seed), job.env_id, job.episode)
        env.random_state.seed(hole_seed)
        env.task.set_uncertainty(job.pos_std_m, job.ori_std_rad)
        generator = torch.Generator().manual_seed(noise_seed)
        noise = HeldNoise(int(self.cfg.model.noise_hold_steps), generator)
        timestep, _ = env.reset_to_policy()
        self.builder.reset(env)
        state = self.model.initial_state(1)
        obs_list, pix_list, act_list, lp_list, val_list, rew_list = [], [], [], [], [], []
        zero = np.zeros(self.action_dim)
        steps = 0
        while not timestep.last():
            obs = self.builder(env)
            mean, log_std, value, state = self.model.step(self._obs_tensor(obs), state)
            if job.zero_policy:
                raw = torch.zeros_like(mean)
            elif job.split == EVAL:
                raw = mean
            else:
                raw = noise.sample(mean, log_std)
            action = raw[0].numpy().astype(np.float64)
            if job.zero_policy:
                action = zero
            steps += 1
            if job.inject and steps == 3:
                action = self._inject(job.inject, action)
            obs_list.append(obs["observation"])
            if "pixels" in obs:
                pix_list.append(obs["pixels"])
            act_list.append(raw[0].numpy())
            lp_list.append(float(log_prob(mean, log_std, raw)[0]))
            val_list.append(float(value[0]))
            timestep, _ = env.step_to_policy(action)
            rew_list.append(float(timestep.reward or 0.0))
        task = env.task
        terminated = bool(task.success or task.fsm.finished or task.fault is not None)
        final_value = 0.0
        if steps and not terminated:  # time limit: bootstrap from the last observation
            obs = self.builder(env)
            _, _, value, _ = self.model.step(self._obs_tensor(obs), state)
            final_value = float(value[0])
        dim = self.action_dim
        return EpisodeData(
            job=job,
            obs=np.asarray(obs_list, np.float32).reshape(steps, -1),
            pixels=np.asarray(pix_list, np.uint8) if pix_list else None,
            actions=np.asarray(act_list, np.float32).reshape(steps, dim),
            log_probs=np.asarray(lp_list, np.float32),
            values=np.asarray(val_list, np.float32),
            rewards=np.asarray(rew_list, np.float32),
            final_value=final_value,
            terminated=terminated,
            truncated=not terminated,
            success=bool(task.success),
            fault=task.fault or "",
            policy_steps=steps,
            physics_steps=int(task.stats[STAT_PHYSICS_STEPS]),
        )

    def _inject(self, kind: str, action: np.ndarray) -> np.ndarray:
        if kind == "nan_action":
            return np.full_like(action, np.nan)
        if kind == "divergence":
            self.env.physics.data.qvel[:] = 1e10
            return action
        raise ValueError(f"unknown fault injection '{kind}'")


def _worker(cfg_yaml: str, conn) -> None:
    """An episode worker process: runs the jobs its parent sends until ``None`` or EOF.

    It ignores SIGTERM, SIGINT and SIGUSR2: Slurm (on requeue, preemption, time limit) and a
    terminal (Ctrl-C) signal every process of a job, and the parent decides what a signal
    means (checkpoint, requeue, stop). It ends quietly when its parent is gone (EOF on the
    pipe, or a broken pipe when it sends).
    """
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGUSR2):
        signal.signal(signum, signal.SIG_IGN)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cfg = OmegaConf.create(cfg_yaml)
    runner = EpisodeRunner(cfg)
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the parent closed the pipe or died
            return
        if message is None:
            return
        kind, payload = message
        try:
            if kind == "weights":
                runner.load_weights(payload)
                continue
            reply = ("ok", runner.run(payload))
        except Exception:  # reported to the learner, which raises
            reply = ("error", traceback.format_exc())
        try:
            conn.send(reply)
        except OSError:  # BrokenPipeError, ConnectionResetError: the parent died
            return
        except Exception:  # the result could not be pickled: reported to the learner
            conn.send(("error", traceback.format_exc()))


class EpisodePool:
    """Runs lists of episode jobs on ``workers`` processes (0: in this process).

    Jobs are handed out one at a time to whichever worker is free (episodes differ in
    length), and results come back in the order of the jobs, whichever process ran them.
    """

    def __init__(self, cfg: DictConfig, workers: int) -> None:
        self._local: EpisodeRunner | None = None
        self._conns = []
        self._procs = []
        if workers <= 0:
            self._local = EpisodeRunner(cfg)
            return
        context = mp.get_context("spawn")
        cfg_yaml = OmegaConf.to_yaml(cfg, resolve=True)
        for _ in range(workers):
            parent, child = context.Pipe()
            proc = context.Process(target=_worker, args=(cfg_yaml, child), daemon=True)
            proc.start()
            self._conns.append(parent)
            self._procs.append(proc)

    @property
    def workers(self) -> int:
        return len(self._procs)

    def run(self, weights: dict, jobs: list[EpisodeJob]) -> list[EpisodeData]:
        """Run ``jobs`` with the model ``weights``."""
        if self._local is not None:
            self._local.load_weights(weights)
            return [self._local.run(job) for job in jobs]
        from multiprocessing.connection import wait

        for conn in self._conns:
            conn.send(("weights", weights))
        results: list[EpisodeData | None] = [None] * len(jobs)
        busy: dict = {}  # connection -> index of the job it runs
        pending = iter(range(len(jobs)))

        def dispatch(conn) -> None:
            index = next(pending, None)
            if index is not None:
                conn.send(("job", jobs[index]))
                busy[conn] = index

        for conn in self._conns:
            dispatch(conn)
        while busy:
            for conn in wait(list(busy)):
                proc = self._procs[self._conns.index(conn)]
                try:
                    status, payload = conn.recv()
                except EOFError:
                    raise RuntimeError(
                        f"episode worker {proc.pid} died (exit {proc.exitcode})"
                    ) from None
                if status != "ok":
                    raise RuntimeError(f"episode worker failed:\n{payload}")
                results[busy.pop(conn)] = payload
                dispatch(conn)
        return results  # type: ignore[return-value]

    def close(self) -> None:
        for conn in self._conns:
            with contextlib.suppress(BrokenPipeError, OSError):
                conn.send(None)
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        self._conns, self._procs = [], []
