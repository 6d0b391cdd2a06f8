"""The config's dataclass schemas, registered in Hydra's ConfigStore (:mod:`rfl.config.compose`).

The YAML values live in ``conf/``; these schemas give every key its type, so a typo or an
unknown key fails when Hydra composes the config. A schema that is also a runtime parameter
object is defined once, beside or here for the code that takes it: the controller's
(:class:`rfl.control.impedance.ControllerConfig`, with
:class:`rfl.control.adaptive.AdaptiveParams`), the state machine's
(:class:`rfl.control.fsm.FsmConfig`), the curriculum's
(:class:`rfl.curriculum.config.CurriculumConfig`) and PPO's (:class:`PPOConfig`, which
:mod:`rfl.learn.ppo` takes); each checks its own ranges in ``__post_init__``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf

from rfl.control.fsm import FsmConfig
from rfl.control.impedance import ControllerConfig
from rfl.curriculum.config import CurriculumConfig
from rfl.errors import ConfigError

Schema = TypeVar("Schema")


def to_schema(schema: type[Schema], node: DictConfig) -> Schema:
    """The config node ``node`` as an instance of its dataclass ``schema`` (nested schemas
    too), built through ``__post_init__``, which checks the ranges.

    ``node`` may be typed by ``schema`` (a composed config) or plain (a config read back from
    YAML, as episode workers get it); its interpolations are resolved against its root
    first; a key ``schema`` lacks fails.

    Raises:
        rfl.errors.ConfigError: a value out of range, naming its key.
    """
    values = OmegaConf.to_container(node, resolve=True)
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), values))


@dataclass
class StdPair:
    """Standard deviations of the hole pose.

    Attributes:
        pos: of the horizontal position offset (x and y each), in m.
        ori: of the tilt (rotation vector x and y each), in rad.
    """

    pos: float = 0.0
    ori: float = 0.0


@dataclass
class UncertaintyConfig:
    """One column of the paper's Table I: curriculum start, evaluation level, increment.

    Attributes:
        name: the option (none, position, orientation, both, hardware).
        initial: the curriculum's starting stds.
        eval: the fixed difficulty of the evaluation environments.
        increment: the curriculum's step.
    """

    name: str = "none"
    initial: StdPair = field(default_factory=StdPair)
    eval: StdPair = field(default_factory=StdPair)
    increment: StdPair = field(default_factory=StdPair)


@dataclass
class WorldConfig:
    """Geometry and timing of the peg-in-hole world. Lengths in m, times in s, angles in rad."""

    peg_diameter_m: float = 0.025
    peg_length_m: float = 0.070
    peg_mass_kg: float = 0.05
    hole_diameter_m: float = 0.0258
    hole_depth_m: float = 0.040
    bore_sectors: int = 24
    fixture_half_width_m: float = 0.10
    fixture_base_thickness_m: float = 0.010
    # Centre of the fixture's upper face (the orientation pivot), world frame.
    hole_nominal_pos_m: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.10])
    physics_timestep_s: float = 0.001
    control_timestep_s: float = 0.025
    time_limit_s: float = 10.0
    camera_size_px: int = 84


@dataclass
class ResidualConfig:
    """The ``residual`` group (rfl/residual): the mode, its action scale, where it acts.

    Attributes:
        name: none, effort, wrench, joint_feedback, pose_feedback, hybrid or scratch.
        scale: per action dimension, in the mode's units (Nm, N, rad, m).
        states: state-machine states in which the policy acts.
        buffer_steps: physics steps (1 ms) of controller alone at the end of
            move_to_preinsert, before its goal check (paper §V-B).
    """

    name: str = "none"
    scale: list[float] = field(default_factory=list)
    states: list[str] = field(default_factory=lambda: ["search_hole", "insertion"])
    buffer_steps: int = 0


@dataclass
class PolicyConfig:
    """``rfl.evaluate``'s policy: zero, random, constant (``value``) or checkpoint (``path``)."""

    name: str = "zero"
    value: Any = 0.0
    path: str | None = None


@dataclass
class ObservationConfig:
    """The ``observation`` group: ``proprio`` (LSTM) or ``vision`` (CNN).

    Attributes:
        pos_scale_m: the tcp position entries are divided by this (m), then clipped to
            +-10. 1.0 (metres) is what every recorded result used; 0.01 makes the search's
            centimetres O(1) inputs like the scaled wrench.
    """

    name: str = "proprio"
    pos_scale_m: float = 1.0


@dataclass
class ModelConfig:
    """The ``model`` group (``conf/model/``): the actor-critic's sizes (rfl/learn/models.py).

    One option serves both observations: ``observation=proprio`` builds the LSTM
    actor-critic from ``hidden`` and ``lstm_hidden``, ``observation=vision`` the CNN one from
    ``latent`` and ``vision_hidden``.

    Attributes:
        hidden: the proprio encoder's width.
        lstm_hidden: the LSTM's width, shared by actor and critic (paper Fig. 4).
        latent: vision: the latent of the robot state.
        vision_hidden: vision: the actor's and critic's fully connected layers.
        init_log_std: the initial log std of the action distribution.
        privileged_critic: the critic head also reads the hidden hole pose and the elapsed
            time (rfl/learn/observations.py, PRIVILEGED_DIM); the actor never does. Off:
            the paper's shared actor-critic.
        noise_hold_steps: training episodes' exploration noise is drawn every this many
            policy steps and held between (rfl/learn/models.py, HeldNoise); 1: a fresh draw
            every step, the usual PPO.
    """

    hidden: int = 64
    lstm_hidden: int = 64
    latent: int = 64
    vision_hidden: int = 256
    init_log_std: float = -1.6
    privileged_critic: bool = False
    noise_hold_steps: int = 1


LR_SCHEDULES = ("constant", "linear")
"""The values of ``algo.lr_schedule`` (:meth:`PPOConfig.learning_rate`)."""


@dataclass
class PPOConfig:
    """The ``algo`` group: PPO's hyperparameters, the object :mod:`rfl.learn.ppo` takes.

    The paper gives none but names the implementation it used, Kostrikov's
    pytorch-a2c-ppo-acktr: the defaults are that implementation's MuJoCo command (``--lr 3e-4
    --entropy-coef 0 --value-loss-coef 0.5 --ppo-epoch 10 --num-mini-batch 32 --gamma 0.99
    --gae-lambda 0.95 --use-linear-lr-decay``) and its defaults (clip 0.2, Adam eps 1e-5, max
    grad norm 0.5, clipped value loss). ``conf/algo/ppo.yaml`` gives each value's source;
    ``docs/deviations.md`` where rfl differs. The critic warm-up (paper §V: only the critic
    learns during the first 50 episodes) is part of the budget,
    ``scale.critic_warmup_episodes``.

    Attributes:
        name: the option, ``ppo``.
        gamma: discount, 0.99.
        gae_lambda: GAE lambda, 0.95.
        clip_epsilon: surrogate (and value) clip range, 0.2.
        entropy_coef: entropy bonus, 0.0.
        value_coef: weight of the value loss in the shared-trunk loss, 0.5.
        lr: Adam learning rate, 3e-4 (at the start of training).
        lr_schedule: ``linear`` (the default, ``--use-linear-lr-decay``): the learning rate
            falls linearly from ``lr`` at the first training episode to 0 at the last (by the
            training episodes before each update, so a resumed run follows the same
            schedule); or ``constant``.
        adam_eps: Adam epsilon, 1e-5.
        max_grad_norm: global gradient-norm clip, 0.5.
        epochs: passes over the batch per update, 10.
        num_minibatches: minibatches per epoch, 32, each a set of whole sequences (columns of
            the (T, B) batch) so that the LSTM replays them from their stored initial
            states; with fewer sequences than this (16 episodes per update), one sequence
            per minibatch, as Kostrikov's recurrent generator, which never splits a sequence.
        normalize_advantages: standardise advantages over the batch's valid steps (once per
            update, over the whole batch: per-minibatch statistics over a few sequences of
            sparse rewards would be noisy).
        target_kl: stop the update after an epoch whose mean approximate KL exceeds this;
            None: never (the clip alone bounds the step).
        normalize_observations, normalize_returns: Kostrikov's ``VecNormalize``
            (:mod:`rfl.learn.normalization`), applied by the model and the trainer.
        clip_value_loss: the value loss is ``max((V - R)^2, (V_clip - R)^2)`` with ``V_clip``
            the rollout's value moved by at most ``clip_epsilon`` towards ``V`` (Kostrikov's
            ``use_clipped_value_loss``, on by default there); False: ``(V - R)^2``.
    """

    name: str = "ppo"
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    lr: float = 3e-4
    lr_schedule: str = "linear"
    adam_eps: float = 1e-5
    max_grad_norm: float = 0.5
    epochs: int = 10
    num_minibatches: int = 32
    normalize_advantages: bool = True
    target_kl: float | None = None
    normalize_observations: bool = True
    normalize_returns: bool = True
    clip_value_loss: bool = True

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ConfigError:
            return ConfigError(f"algo.{name}", f"{why}, got {getattr(self, name)!r}")

        if not 0.0 < self.gamma <= 1.0:
            raise bad("gamma", "must be in (0, 1]")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise bad("gae_lambda", "must be in [0, 1]")
        if not 0.0 < self.clip_epsilon < 1.0:
            raise bad("clip_epsilon", "must be in (0, 1)")
        for name in ("entropy_coef", "value_coef"):
            if not getattr(self, name) >= 0.0:
                raise bad(name, "must be >= 0")
        for name in ("lr", "adam_eps", "max_grad_norm"):
            if not getattr(self, name) > 0.0:
                raise bad(name, "must be > 0")
        for name in ("epochs", "num_minibatches"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise bad(name, "must be an integer >= 1")
        if self.lr_schedule not in LR_SCHEDULES:
            raise bad("lr_schedule", f"must be one of {', '.join(LR_SCHEDULES)}")
        if self.target_kl is not None and not self.target_kl > 0.0:
            raise bad("target_kl", "must be > 0 or None")

    def learning_rate(self, progress: float) -> float:
        """The learning rate of an update made at ``progress`` in [0, 1] (the fraction of
        the run's training episodes finished before it)."""
        if self.lr_schedule == "linear":
            return self.lr * (1.0 - min(max(progress, 0.0), 1.0))
        return self.lr


@dataclass
class ScaleConfig:
    """The ``scale`` group: the budget of a run (smoke: tests, quick: 2-core machine, paper).

    Attributes:
        critic_warmup_episodes: an update made before this many training episodes have
            finished trains the critic only (paper §V: 50; rfl/learn/trainer.py).
    """

    name: str = "smoke"
    train_episodes: int = 8
    eval_interval: int = 4
    eval_episodes: int = 4
    zero_shot_episodes: int = 4
    final_eval_episodes: int = 4
    critic_warmup_episodes: int = 4
    n_train_envs: int = 2
    n_eval_envs: int = 2
    workers: int | None = 1  # None: one per core this process may use (rfl.cores)
    episodes_per_update: int = 2


@dataclass
class FaultInjectionConfig:
    """Testing hooks.

    Attributes:
        nan_action_episodes: training episodes (global indices) whose third policy step
            gets a NaN action.
        divergence_episodes: training episodes whose physics diverges at the third policy
            step (joint velocities of 1e10).
        crash_seeds: seeds whose run raises RuntimeError before any simulation (tests of
            sweep failures).
    """

    nan_action_episodes: list[int] = field(default_factory=list)
    divergence_episodes: list[int] = field(default_factory=list)
    crash_seeds: list[int] = field(default_factory=list)


@dataclass
class VariantConfig:
    """The ``variant`` group: one curve of a figure, a named combination of other groups.

    A variant file (``conf/variant/<name>.yaml``, package ``_global_``) overrides groups and
    keys, e.g. ``hybrid_fixed`` = ``residual=hybrid curriculum=fixed``; sweeping ``variant``
    sweeps combinations that are not a cartesian product of groups.

    Attributes:
        name: the curve's label in metrics.csv and figures; empty: derived from the residual
            mode and the curriculum (``hybrid``, ``hybrid_fixed``).
    """

    name: str = ""


@dataclass
class ExperimentConfig:
    """The ``experiment`` group: one preset per paper figure or table (``conf/experiment``).

    Attributes:
        name: the preset (``none`` when training a single configuration).
        figure: the ``python -m rfl.plot`` figure its results make (``fig5`` ...).
        sweeps: by scale name, the sweep of ``-m`` (Hydra sweeper params: key -> comma
            list or ``range(a,b)``); the command line's own sweep values replace these.
        sweep_dir: folder of the sweep's runs, under ``results/sweeps/<scale>/``.
        sweep_subdir: a job's folder in it (``hydra.sweep.subdir``); empty: the job's
            overrides (without seed, scale, experiment), then ``seed<n>``.
        train: false for a preset that only renders (``table1``): ``rfl.run`` draws its
            figure into the run directory instead of training.
    """

    name: str = "none"
    figure: str = ""
    sweeps: dict[str, dict[str, str]] = field(default_factory=dict)
    sweep_dir: str = "adhoc"
    sweep_subdir: str = ""
    train: bool = True


@dataclass
class RflConfig:
    """The root config."""

    seed: int = 0
    world: WorldConfig = field(default_factory=WorldConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    fsm: FsmConfig = field(default_factory=FsmConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    algo: PPOConfig = field(default_factory=PPOConfig)
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    inject_faults: FaultInjectionConfig = field(default_factory=FaultInjectionConfig)
    variant: VariantConfig = field(default_factory=VariantConfig)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)


@dataclass
class EvaluateConfig(RflConfig):
    """``python -m rfl.evaluate``: the root config plus the evaluation's own keys."""

    episodes: int = 50
    trace: bool = False
    video: bool = False
    video_episodes: int = 1
    policy: PolicyConfig = field(default_factory=PolicyConfig)


GROUP_SCHEMAS: dict[str, type] = {
    "uncertainty": UncertaintyConfig,
    "controller": ControllerConfig,
    "world": WorldConfig,
    "fsm": FsmConfig,
    "residual": ResidualConfig,
    "policy": PolicyConfig,
    "observation": ObservationConfig,
    "model": ModelConfig,
    "algo": PPOConfig,
    "scale": ScaleConfig,
    "variant": VariantConfig,
    "experiment": ExperimentConfig,
}
"""The schema of each config group, stored as ``<group>/<group>_schema`` (the curriculum's
is stored by :func:`rfl.curriculum.config.register`)."""
