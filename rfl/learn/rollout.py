"""Episodes for the learner: one worker process per core, each running whole episodes.

An *episode job* names a logical environment (a training env under its curriculum, or an
evaluation env at the fixed ``eval`` difficulty), an episode index, the hole-pose stds and
whether the policy acts deterministically. Every random draw of the episode comes from
seeds derived from ``(cfg.seed, env_id, episode index)``: the hole pose (the composer
environment's ``random_state`` is re-seeded before each reset) and the policy's action noise
(a ``torch.Generator``). An episode's result therefore does not depend on which worker ran
it or what ran before, so runs are reproducible and resumable from counters alone.

An episode runs through the one episode loop of rfl (:func:`rfl.sim.episode.run_episode`,
also that of ``rfl.evaluate`` and ``policy=checkpoint``) with :class:`RolloutPolicy`, which
steps the model once per policy step outside TorchRL (the recurrent model in one numba
kernel, :mod:`rfl.learn.policy_kernel`; TorchRL's module path on the same weights costs about
twice as much as the plain torch step, ``python -m rfl.bench --only policy_step``). The
learner replays the recorded episodes through TorchRL's modules (:mod:`rfl.learn.ppo`).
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

from rfl.cores import TORCH_THREADS
from rfl.learn.agent import ModelPolicy
from rfl.learn.models import HeldNoise, make_model
from rfl.learn.observations import ObservationBuilder
from rfl.learn.policy_kernel import MODE_MEAN, MODE_SAMPLE, MODE_ZERO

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


class RolloutPolicy(ModelPolicy):
    """The policy of an episode job: the job's actions, and the records the learner needs.

    ``train`` jobs sample (:class:`~rfl.learn.gaussian.HeldNoise` from the episode's noise
    seed), ``eval`` jobs take the mean, ``zero_policy`` jobs send zeros (the model still
    steps, so its values are recorded). Per policy step it keeps the observation, the raw
    action, its log-probability and the value (:class:`EpisodeData`).
    """

    def __init__(self, model, builder: ObservationBuilder, hold_steps: int) -> None:
        super().__init__(model, builder)
        self.hold_steps = hold_steps
        self.start(EpisodeJob(EVAL, 0, 0, 0.0, 0.0), 0)

    def start(self, job: EpisodeJob, noise_seed: int) -> None:
        """Before the episode of ``job``: its exploration noise, empty records."""
        self.job = job
        self.noise = HeldNoise(self.hold_steps, torch.Generator().manual_seed(noise_seed))
        self.steps = 0
        self.obs: list[np.ndarray] = []
        self.pixels: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.log_probs: list[float] = []
        self.values: list[float] = []

    def action_mode(self) -> int:
        if self.job.zero_policy:
            return MODE_ZERO
        return MODE_MEAN if self.job.split == EVAL else MODE_SAMPLE

    def draw_noise(self):
        return self.noise.draw(self._like)

    def record(self, obs, raw, log_p, value) -> None:
        self.obs.append(obs["observation"])
        if "pixels" in obs:
            self.pixels.append(obs["pixels"])
        self.actions.append(raw)
        self.log_probs.append(log_p)
        self.values.append(value)

    def __call__(self, timestep) -> np.ndarray:
        action = super().__call__(timestep)
        self.steps += 1
        if self.job.inject and self.steps == 3:
            action = self._inject(self.job.inject, action)
        return action

    def _inject(self, kind: str, action: np.ndarray) -> np.ndarray:
        if kind == "nan_action":
            return np.full_like(action, np.nan)
        if kind == "divergence":
            self.env.physics.data.qvel[:] = 1e10
            return action
        raise ValueError(f"unknown fault injection '{kind}'")


class EpisodeRunner:
    """Runs episode jobs on one controlled-insertion environment with a local model copy,
    through the episode loop of ``rfl.evaluate`` (:func:`rfl.sim.episode.run_episode`)."""

    def __init__(self, cfg: DictConfig) -> None:
        from rfl.sim import build_env

        torch.set_num_threads(TORCH_THREADS)
        self.cfg = cfg
        self.env = build_env(cfg)
        self.action_dim = int(self.env.action_spec().shape[0])
        self.builder = ObservationBuilder(cfg, cfg.observation.name)
        self.model = make_model(cfg, self.action_dim)
        self.model.eval()
        self.policy = RolloutPolicy(self.model, self.builder, int(cfg.model.noise_hold_steps))

    def load_weights(self, state_dict: dict) -> None:
        self.model.load_state_dict(state_dict)

    def run(self, job: EpisodeJob) -> EpisodeData:
        from rfl.sim.episode import run_episode

        env = self.env
        hole_seed, noise_seed = episode_seeds(int(self.cfg.seed), job.env_id, job.episode)
        env.random_state.seed(hole_seed)
        env.task.set_uncertainty(job.pos_std_m, job.ori_std_rad)
        policy = self.policy
        policy.start(job, noise_seed)
        result = run_episode(env, job.episode, int(self.cfg.seed), policy=policy)
        steps = result.policy_steps
        # Time limit: bootstrap from the value of the last observation.
        final_value = policy.value() if steps and not result.terminated else 0.0
        return EpisodeData(
            job=job,
            obs=np.asarray(policy.obs, np.float32).reshape(steps, -1),
            pixels=np.asarray(policy.pixels, np.uint8) if policy.pixels else None,
            actions=np.asarray(policy.actions, np.float32).reshape(steps, self.action_dim),
            log_probs=np.asarray(policy.log_probs, np.float32),
            values=np.asarray(policy.values, np.float32),
            rewards=np.asarray(result.rewards, np.float32),
            final_value=final_value,
            terminated=result.terminated,
            truncated=not result.terminated,
            success=bool(result.row["success"]),
            fault=str(result.row["fault"]),
            policy_steps=steps,
            physics_steps=int(result.row["physics_steps"]),
        )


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
            if proc.is_alive():  # workers ignore SIGTERM (the parent decides): SIGKILL
                proc.kill()
                proc.join(timeout=5)
        self._conns, self._procs = [], []
