"""The training loop: PPO on the residual policy under the adaptive curriculum (paper §V).

Each *round*, the training environments (``scale.n_train_envs``, each with its own
curriculum) run one episode each with the stochastic policy; when an evaluation point is due,
the evaluation environments (``scale.n_eval_envs``) run ``scale.eval_episodes`` episodes with
the policy's mean action at the uncertainty group's ``eval`` difficulty in the same round, so
that every worker process has work; an evaluation row's ``episode`` is the number of
training episodes its policy was trained on (the row of the round's training split counts
the round's episodes too). Once ``scale.episodes_per_update`` training episodes have
accumulated, the learner makes one PPO update on them (for the first
``critic_warmup_episodes`` only the critic learns).

The first point of every curve is the controller alone: ``scale.zero_shot_episodes``
evaluation episodes with a zero action, at training episode 0; the last is the final policy,
``scale.final_eval_episodes`` evaluation episodes after the last update.

Each PPO update adds a row of its diagnostics (KL, clip fraction, losses, explained
variance, std) to ``learner.csv`` (:data:`LEARNER_COLUMNS`).

State that a resume needs (model, optimiser, curricula, counters, the table rows so far) is
checkpointed atomically after every evaluation point; everything random derives from the
seed and counters (:func:`rfl.learn.rollout.episode_seeds`), so a resumed run continues
exactly as the uninterrupted one would.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from rfl.analysis.schema import CURRICULUM_COLUMNS, DONE_FILE, METRIC_COLUMNS
from rfl.config import PPOConfig, to_schema
from rfl.cores import TORCH_THREADS, episode_workers
from rfl.curriculum import make_curriculum
from rfl.learn.batch import episode_batch
from rfl.learn.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from rfl.learn.loss import make_loss
from rfl.learn.normalization import ReturnNorm
from rfl.learn.ppo import make_optimizer, ppo_update, set_learning_rate
from rfl.learn.provenance import atomic_write_text, config_hash
from rfl.learn.rollout import (
    EVAL,
    TRAIN,
    EpisodeData,
    EpisodeJob,
    EpisodePool,
    episode_from_state,
    episode_to_state,
    make_model,
)

METRICS_COLUMNS = [*METRIC_COLUMNS, "episodes", "faults"]
"""``metrics.csv``: the columns that :mod:`rfl.analysis.loading` reads, then the number of
episodes behind each success rate and how many of them ended in a physics fault."""
LEARNER_STATS = (
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "explained_variance",
    "std",
    "grad_norm",
    "epochs",
)
"""The diagnostics of :func:`rfl.learn.ppo.ppo_update` (its ``train/<name>`` metrics) kept in
``learner.csv``."""
LEARNER_COLUMNS = ["update", "episode", "learning_steps", "actor_frozen", "lr", *LEARNER_STATS]
"""``learner.csv``: one row per PPO update, after it: its index, the training episodes and
policy steps learnt from so far, whether only the critic learnt, its learning rate
(``algo.lr_schedule``), and the update's diagnostics averaged over its minibatch steps
(:func:`rfl.learn.ppo.ppo_update`; ``std`` is the actor's mean standard deviation in action
units after the update, ``explained_variance`` that of the rollout's values on the update's
returns, before it)."""
CHECKPOINT = "checkpoint.pt"
POLICY_FILE = "policy.pt"
"""The final policy's weights (with its observation statistics), small and weights-only:
``{"config_hash", "model"}``; ``policy=checkpoint policy.path=RUN_DIR`` reads it."""
CHECKPOINT_KEYS = (
    "config_hash",
    "model",
    "optimizer",
    "curricula",
    "counters",
    "rows",
    "learner_rows",
    "pending",
    "return_norm",
    "torch_rng",
)
"""What a resumable checkpoint holds (:meth:`Trainer.save`)."""
CHECKPOINT_EVERY = 500  # training episodes; also after every evaluation point
DONE = DONE_FILE
EVAL_ENV_OFFSET = 1000
"""Evaluation environments' ids start here (their seeds never collide with training's)."""


@dataclass
class Counters:
    """Progress of a run; with the seed, everything random follows from these."""

    train_episodes: int = 0
    learning_steps: int = 0
    env_steps: int = 0
    updates: int = 0
    eval_points: int = 0
    eval_episodes: list[int] = field(default_factory=list)  # per evaluation env
    train_successes_since_eval: int = 0
    train_episodes_since_eval: int = 0
    train_faults_since_eval: int = 0
    final_eval_done: bool = False
    wall_s: float = 0.0


def variant_name(cfg: DictConfig) -> str:
    """The curve's label: ``variant.name`` if set, else the residual mode, with the
    curriculum if it is not adaptive (``hybrid``, ``hybrid_fixed``)."""
    label = OmegaConf.select(cfg, "variant.name", default="")
    if label:
        return str(label)
    name = cfg.residual.name
    return name if cfg.curriculum.name == "adaptive" else f"{name}_{cfg.curriculum.name}"


class Trainer:
    """One run: ``Trainer(cfg, run_dir).train()``.

    Args:
        cfg: the resolved root config of ``python -m rfl.run``.
        run_dir: the run's directory (metrics, curriculum, checkpoint; the caller writes
            the completion marker, :func:`rfl.run.train`, once the run's figure is drawn).
        progress: print a progress line per evaluation point to stderr.
    """

    def __init__(self, cfg: DictConfig, run_dir: Path, progress: bool = True) -> None:
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.progress = progress
        self.scale = cfg.scale
        self.ppo = to_schema(PPOConfig, cfg.algo)
        self.hash = config_hash(cfg)
        self.run_id = f"{variant_name(cfg)}-{cfg.uncertainty.name}-{self.hash[:6]}-s{cfg.seed}"
        torch.set_num_threads(TORCH_THREADS)
        self.pool = EpisodePool(cfg, episode_workers(self.scale.workers))
        from rfl.sim import build_env

        probe = build_env(cfg)
        self.action_dim = int(probe.action_spec().shape[0])
        if self.action_dim == 0:
            from rfl.errors import ConfigError

            raise ConfigError("residual.name", "residual=none has no policy to train")
        self.model = make_model(cfg, self.action_dim)
        self.optimizer = make_optimizer(self.model, self.ppo)
        self.loss = make_loss(self.model, self.ppo)  # TorchRL's ClipPPOLoss over the model
        self.return_norm = ReturnNorm(self.ppo.gamma, self.ppo.normalize_returns)
        self.curricula = [
            make_curriculum(cfg.curriculum, cfg.uncertainty, env_id)
            for env_id in range(int(self.scale.n_train_envs))
        ]
        self.counters = Counters(eval_episodes=[0] * int(self.scale.n_eval_envs))
        self.rows: list[dict] = []
        self.learner_rows: list[dict] = []
        self._pending: list[EpisodeData] = []  # training episodes not yet learnt from

    # ---- checkpoints --------------------------------------------------------------------

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT

    def save(self) -> None:
        """Write the checkpoint atomically (keeping the previous one), then its tables.

        Tensors and plain values only (:mod:`rfl.learn.checkpoint`): the model (with its
        observation statistics), optimiser, curricula, counters, table rows, the episodes
        not yet learnt from, the return statistics and torch's RNG state.
        """
        state = {
            "config_hash": self.hash,
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "curricula": [c.state_dict() for c in self.curricula],
            "counters": self.counters.__dict__.copy(),
            "rows": list(self.rows),
            "learner_rows": list(self.learner_rows),
            "pending": [episode_to_state(e) for e in self._pending],
            "return_norm": self.return_norm.state_dict(),
            "torch_rng": torch.get_rng_state(),
        }
        save_checkpoint(state, self.checkpoint_path)
        self._write_tables()

    def load(self) -> bool:
        """Resume from the checkpoint if there is one; returns whether it did.

        Raises:
            CheckpointError: it belongs to another config, or no generation is readable.
        """
        state = load_checkpoint(self.checkpoint_path, required=CHECKPOINT_KEYS)
        if state is None:
            return False
        if state["config_hash"] != self.hash:
            raise CheckpointError(
                f"{self.checkpoint_path} belongs to config {state['config_hash']}, not "
                f"{self.hash}: use another run directory"
            )
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        for curriculum, saved in zip(self.curricula, state["curricula"], strict=True):
            curriculum.load_state_dict(saved)
        self.counters = Counters(**state["counters"])
        self.rows = list(state["rows"])
        self.learner_rows = list(state["learner_rows"])
        self._pending = [episode_from_state(e) for e in state["pending"]]
        self.return_norm.load_state_dict(state["return_norm"])
        torch.set_rng_state(state["torch_rng"])
        return True

    def _write_tables(self) -> None:
        table = pd.DataFrame(self.rows, columns=METRICS_COLUMNS)
        atomic_write_text(self.run_dir / "metrics.csv", table.to_csv(index=False))
        history = [row for c in self.curricula for row in c.history_rows()]
        curriculum = pd.DataFrame(history, columns=list(CURRICULUM_COLUMNS))
        atomic_write_text(self.run_dir / "curriculum.csv", curriculum.to_csv(index=False))
        learner = pd.DataFrame(self.learner_rows, columns=LEARNER_COLUMNS)
        atomic_write_text(self.run_dir / "learner.csv", learner.to_csv(index=False))

    # ---- the loop -----------------------------------------------------------------------

    def _row(
        self, split: str, episodes: int, successes: int, faults: int, pos: float, ori: float
    ) -> dict:
        c = self.counters
        return {
            "run_id": self.run_id,
            "seed": int(self.cfg.seed),
            "config_hash": self.hash,
            "variant": variant_name(self.cfg),
            "uncertainty": self.cfg.uncertainty.name,
            "episode": c.train_episodes,
            "learning_steps": c.learning_steps,
            "env_steps": c.env_steps,
            "split": split,
            "episodes": episodes,
            "success_rate": successes / max(episodes, 1),
            "faults": faults,
            "pos_std": pos,
            "ori_std": ori,
            "wall_s": round(c.wall_s, 3),
        }

    def _eval_jobs(self, n: int, zero_policy: bool) -> list[EpisodeJob]:
        unc = self.cfg.uncertainty.eval
        jobs = []
        for k in range(n):
            env = k % len(self.counters.eval_episodes)
            jobs.append(
                EpisodeJob(
                    EVAL,
                    EVAL_ENV_OFFSET + env,
                    self.counters.eval_episodes[env],
                    float(unc.pos),
                    float(unc.ori),
                    zero_policy=zero_policy,
                )
            )
            self.counters.eval_episodes[env] += 1
        return jobs

    def _record_eval(self, results: list[EpisodeData], trained_on: int) -> None:
        """Rows for an evaluation point of the policy trained on ``trained_on`` episodes."""
        unc = self.cfg.uncertainty.eval
        c = self.counters
        row = self._row(
            EVAL,
            len(results),
            sum(r.success for r in results),
            sum(bool(r.fault) for r in results),
            float(unc.pos),
            float(unc.ori),
        )
        row["episode"] = trained_on
        self.rows.append(row)
        if c.train_episodes_since_eval:
            current = np.array([cur.current() for cur in self.curricula])
            self.rows.append(
                self._row(
                    TRAIN,
                    c.train_episodes_since_eval,
                    c.train_successes_since_eval,
                    c.train_faults_since_eval,
                    float(current[:, 0].mean()),
                    float(current[:, 1].mean()),
                )
            )
        c.train_episodes_since_eval = c.train_successes_since_eval = 0
        c.train_faults_since_eval = 0
        c.eval_points += 1
        if self.progress:
            last = next(row for row in reversed(self.rows) if row["split"] == EVAL)
            total = int(self.scale.train_episodes)
            print(
                f"[rfl.run] {self.run_id} eval after {last['episode']}/{total} training "
                f"episodes: success {last['success_rate']:.2f}, wall {c.wall_s:.0f} s",
                file=sys.stderr,
                flush=True,
            )

    def _weights(self) -> dict:
        return {k: v.detach().clone() for k, v in self.model.state_dict().items()}

    def train(self) -> pd.DataFrame:
        """Run (or resume) to ``scale.train_episodes``; returns the metrics table."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        resumed = self.load()
        if resumed and self.progress:
            print(
                f"[rfl.run] resuming at training episode {self.counters.train_episodes}",
                file=sys.stderr,
            )
        c = self.counters
        start = time.perf_counter() - c.wall_s
        try:
            if c.eval_points == 0:  # the controller alone: every curve's first point
                jobs = self._eval_jobs(int(self.scale.zero_shot_episodes), zero_policy=True)
                results = self.pool.run(self._weights(), jobs)
                c.env_steps += sum(r.physics_steps for r in results)
                c.wall_s = time.perf_counter() - start
                self._record_eval(results, trained_on=0)
                self.save()
            n_train = len(self.curricula)
            interval = int(self.scale.eval_interval)
            while c.train_episodes < int(self.scale.train_episodes):
                jobs = []
                faults = self.cfg.inject_faults
                for env_id, curriculum in enumerate(self.curricula):
                    pos, ori = curriculum.current()
                    episode = c.train_episodes // n_train
                    index = c.train_episodes + env_id
                    inject = (
                        "nan_action"
                        if index in faults.nan_action_episodes
                        else "divergence"
                        if index in faults.divergence_episodes
                        else ""
                    )
                    jobs.append(EpisodeJob(TRAIN, env_id, episode, pos, ori, inject=inject))
                eval_due = (c.train_episodes + n_train) // interval > c.train_episodes // interval
                if eval_due:
                    jobs += self._eval_jobs(int(self.scale.eval_episodes), zero_policy=False)
                trained_on = c.train_episodes
                results = self.pool.run(self._weights(), jobs)
                train = [r for r in results if r.job.split == TRAIN]
                evals = [r for r in results if r.job.split == EVAL]
                self._learn(train)
                c.env_steps += sum(r.physics_steps for r in results)
                c.wall_s = time.perf_counter() - start
                if eval_due:
                    self._record_eval(evals, trained_on)
                if eval_due or self._checkpoint_due(trained_on, c.train_episodes):
                    self.save()
            if not c.final_eval_done:  # the final policy, with as many episodes as zero-shot
                jobs = self._eval_jobs(int(self.scale.final_eval_episodes), zero_policy=False)
                results = self.pool.run(self._weights(), jobs)
                c.env_steps += sum(r.physics_steps for r in results)
                c.wall_s = time.perf_counter() - start
                c.final_eval_done = True
                self._record_eval(results, trained_on=c.train_episodes)
                self.save()
            if not (self.run_dir / POLICY_FILE).exists():
                policy = {"config_hash": self.hash, "model": self.model.state_dict()}
                save_checkpoint(policy, self.run_dir / POLICY_FILE, keep_previous=False)
        finally:
            self.pool.close()
        return pd.DataFrame(self.rows, columns=METRICS_COLUMNS)

    @staticmethod
    def _checkpoint_due(before: int, after: int) -> bool:
        """A checkpoint every CHECKPOINT_EVERY training episodes besides the evaluation
        points, so a run without them (``experiment=fig7_protocol``) resumes too."""
        return after // CHECKPOINT_EVERY > before // CHECKPOINT_EVERY

    def _learn(self, train: list[EpisodeData]) -> None:
        c = self.counters
        for result, curriculum in zip(train, self.curricula, strict=True):
            curriculum.update(result.success)
            c.train_successes_since_eval += int(result.success)
            c.train_faults_since_eval += int(bool(result.fault))
        c.train_episodes_since_eval += len(train)
        c.train_episodes += len(train)
        for result in train:  # in job order: the return statistics see them one by one
            if result.policy_steps > 0:
                result.rewards = self.return_norm.scale_episode(result.rewards)
                self._pending.append(result)
        if len(self._pending) < int(self.scale.episodes_per_update):
            return
        usable, self._pending = self._pending, []
        before = c.train_episodes - len(train)
        frozen = before < int(self.scale.critic_warmup_episodes)  # critic warm-up
        lr = self.ppo.learning_rate(before / int(self.scale.train_episodes))
        set_learning_rate(self.optimizer, lr)
        batch = episode_batch(usable, self.ppo, pixels=self.cfg.observation.name == "vision")
        generator = torch.Generator().manual_seed(int(self.cfg.seed) * 1_000_003 + c.updates)
        self.model.train()
        stats = ppo_update(
            self.model, self.optimizer, batch, self.ppo, frozen, generator=generator, loss=self.loss
        )
        self.model.eval()
        # After the update, which replayed these episodes with the statistics they ran with.
        self.model.obs_norm.update(torch.from_numpy(np.concatenate([e.obs for e in usable])))
        c.updates += 1
        c.learning_steps += sum(r.policy_steps for r in usable)
        row = {
            "update": c.updates,
            "episode": c.train_episodes,
            "learning_steps": c.learning_steps,
            "actor_frozen": bool(frozen),
            "lr": lr,
        }
        for name in LEARNER_STATS:
            row[name] = float(stats[f"train/{name}"])
        self.learner_rows.append(row)
