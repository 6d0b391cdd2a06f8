"""The controlled insertion: the black-box controller and the state machine drive the world.

:class:`InsertionTask` extends :class:`~rfl.sim.task.PegInHoleTask` with the controller
stack of the config: at every 40 Hz control step the state machine reads the joint angles
and the wrist sensor and updates the controller's set-point, then one numba kernel
(:func:`rfl.sim.loop.run_period`) runs the 25 physics steps of the period with the 1 kHz
controller inside it. :class:`InsertionEnvironment` is a ``composer.Environment`` whose
substep is that kernel (the task reports one "substep" per control step), so composer's
per-substep Python path is not in the 1 kHz loop.

An episode ends when the tcp is within 5 mm of the goal (success), when the state machine
finishes (its own success or recovery), on a physics fault (a MuJoCo warning or a
non-finite state: a failure), or at the time limit.
"""

from __future__ import annotations

import numpy as np
from dm_control import composer
from dm_control.rl import control
from omegaconf import DictConfig

from rfl.config import to_schema
from rfl.control.fsm import FsmConfig, InsertionStateMachine, State
from rfl.control.impedance import CartesianImpedanceController, ControllerConfig
from rfl.control.kinematics import TCP_ROT_IN_FLANGE, PandaKinematics
from rfl.residual import NonFiniteActionError, ResidualCommand, make_residual
from rfl.sim import loop
from rfl.sim.libmujoco import addresses
from rfl.sim.panda import TORQUE_LIMITS_NM, TORQUE_RATE_LIMIT_NM_S
from rfl.sim.prefix import PrefixCache
from rfl.sim.sector_cull import SectorCull
from rfl.sim.task import HOME_Q_RAD, PegInHoleTask


def make_controller(cfg: DictConfig) -> CartesianImpedanceController:
    """The controller of ``cfg.controller`` for the peg of ``cfg.world``."""
    return CartesianImpedanceController(
        to_schema(ControllerConfig, cfg.controller),
        dt_s=cfg.world.physics_timestep_s,
        tcp_offset_m=cfg.world.peg_length_m,
    )


class InsertionTask(PegInHoleTask):
    """Peg-in-hole under the impedance controller and the insertion state machine.

    Args:
        cfg: the root config.
        pos_std_m, ori_std_rad: hole-pose stds used from the first reset on.
    """

    def __init__(self, cfg: DictConfig, pos_std_m: float = 0.0, ori_std_rad: float = 0.0):
        super().__init__(cfg.world, pos_std_m=pos_std_m, ori_std_rad=ori_std_rad)
        world = cfg.world
        self._contact_sensor = self.root_entity.mjcf_model.sensor.add(
            "contact",
            name="peg_fixture_contact",
            geom1=self.peg.shaft,
            body2=self.hole.body,
            data="found dist",
            num=1,
            reduce="mindist",
        )
        self._n_physics = round(world.control_timestep_s / world.physics_timestep_s)
        self._dt = float(world.physics_timestep_s)
        self._max_physics_steps = round(world.time_limit_s / self._dt) + self._n_physics
        self.controller = make_controller(cfg)
        self.kinematics = PandaKinematics(world.peg_length_m)
        fsm_cfg = to_schema(FsmConfig, cfg.fsm)
        self.fsm = InsertionStateMachine(
            fsm_cfg,
            nominal_hole_pos_m=self.nominal_hole_pos_m,
            hole_depth_m=world.hole_depth_m,
            kinematics=self.kinematics,
            tool_mass_kg=world.peg_mass_kg,
            flange_to_tcp_rot=TCP_ROT_IN_FLANGE,
            peg_radius_m=world.peg_diameter_m / 2,
            hole_radius_m=world.hole_diameter_m / 2,
        )
        # The residual mode, the states in which the policy acts, and its current command.
        self.residual = make_residual(cfg.residual.name, list(cfg.residual.scale))
        self.policy_states = frozenset(State.from_label(s) for s in cfg.residual.states)
        self.buffer_steps = int(cfg.residual.buffer_steps)
        self.command = ResidualCommand()
        self._buffered = False
        self._robot_tau_prev = np.zeros(loop.N_ARM)
        self._robot_limits = TORQUE_LIMITS_NM.astype(float).copy()
        self._robot_max_delta = TORQUE_RATE_LIMIT_NM_S * self._dt
        self.stats = np.zeros(loop.N_STATS)
        self.state_steps = np.zeros(len(State), dtype=np.int64)
        self.fault: str | None = None
        self.success = False
        self._trace = np.zeros((0, loop.N_TRACE))
        self._trace_row = 0
        self._kernel = None  # loop.run_period's compiled entry point, after the first call
        # The policy's observations come from rfl.learn.observations, not from composer's
        # observables, whose per-step update cost ~16% of a composer step.
        for entity in (self.panda, self.peg):
            for observable in entity.observables.as_dict().values():
                observable.enabled = False
        # The free-space prefix, restored where that is exact (rfl.sim.prefix).
        self.prefix_cache = PrefixCache(self)
        self._sector_cull_off: str | None = None  # see switch_off_sector_cull

    # ---- composer hooks -------------------------------------------------------------------

    @property
    def physics_steps_per_control_step(self) -> int:
        """One composer substep per control step: the kernel runs the physics steps."""
        return 1

    @property
    def physics_steps_per_period(self) -> int:
        """Physics steps (1 ms) per control step (25 ms)."""
        return self._n_physics

    def after_compile(self, physics, random_state) -> None:
        super().after_compile(physics, random_state)
        model, data = physics.model.ptr, physics.data.ptr
        assert list(model.jnt_qposadr[:7]) == list(range(7)), "arm joints must come first"

        def sensor_slice(name: str, size: int) -> np.ndarray:
            sensor = model.sensor(name)
            assert sensor.dim[0] * (size // sensor.dim[0]) == size
            adr = int(sensor.adr[0])
            return data.sensordata[adr : adr + size]

        self._model_ptr, self._data_ptr = addresses(model, data)
        self._views = {
            "qpos": data.qpos,
            "qvel": data.qvel,
            "ctrl": data.ctrl,
            "warnings": data.warning.number,
            "tau": sensor_slice("panda/tau1", 7),
            "contact": sensor_slice("peg_fixture_contact", 2),
            "tcp_pos": data.site_xpos[model.site("panda/peg/tcp").id],
            "tcp_xmat": data.site_xmat[model.site("panda/peg/tcp").id],
            "wrench": sensor_slice("panda/peg/wrist_force", 6),
        }
        assert (
            model.sensor("panda/peg/wrist_torque").adr[0]
            == model.sensor("panda/peg/wrist_force").adr[0] + 3
        )
        hole = self.hole
        self.sector_cull = SectorCull(
            model,
            data,
            peg_geom=physics.bind(self.peg.shaft).element_id,
            tcp_site=model.site("panda/peg/tcp").id,
            tcp_offset_m=self.controller.tcp_offset_m,
            fixture_body=physics.bind(hole.body).element_id,
            sector_geoms=[physics.bind(g).element_id for g in hole.sector_geoms],
            inner_radius_m=hole.diameter_m / 2,
            half_width_m=hole.half_width_m,
            depth_m=hole.depth_m,
        )
        if self._sector_cull_off is not None:
            self.sector_cull.switch_off(self._sector_cull_off)

    def switch_off_sector_cull(self, reason: str) -> None:
        """Send every peg-sector pair to MuJoCo's collision (:mod:`rfl.sim.sector_cull`),
        from the next control period on and after every recompilation."""
        self._sector_cull_off = reason
        self.sector_cull.switch_off(reason)

    def initialize_episode(self, physics, random_state) -> None:
        super().initialize_episode(physics, random_state)
        self.controller.reset(HOME_Q_RAD)
        self.fsm.reset(HOME_Q_RAD, 0.0)
        self.command.clear()
        self._buffered = False
        self._robot_tau_prev[:] = 0.0
        self.stats[:] = 0.0
        self.state_steps[:] = 0
        self.fault = None
        self.success = False
        self._trace_row = 0

    def action_spec(self, physics):
        """The residual policy's action, [-1, 1]^d (see :mod:`rfl.residual`)."""
        del physics
        return self.residual.action_spec()

    # ---- what the policy's observation reads (rfl.learn.observations) ------------------

    @property
    def contact_found(self) -> bool:
        """Whether the state machine has detected the first contact in this episode."""
        return self.fsm.contact_found

    @property
    def contact_pos_m(self) -> np.ndarray:
        """The tcp position (3,), world frame, m, at the first contact (before it: the start
        pose's); a view, not to be written."""
        return self.fsm.contact_pos_m

    @property
    def preinsert_pos_m(self) -> np.ndarray:
        """The pre-insert tcp position (3,), world frame, m, from the nominal hole only."""
        return self.fsm.preinsert_pos_m

    def tcp_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The controller's forward kinematics of joint angles ``q`` (7,) rad: the tcp
        position (3,), m, and orientation (3, 3), world frame (what a robot reports)."""
        return self.kinematics.fk(q)

    @property
    def policy_active(self) -> bool:
        """Whether the policy acts in the current state (``residual.states``)."""
        return self.fsm.state in self.policy_states and self.residual.dim > 0

    def before_step(self, physics, action, random_state) -> None:
        """Buffer steps if due, the state machine's tick, then the residual for the period.

        The tick comes first: an action asked for in a policy state whose tick hands over to
        a state outside ``residual.states`` is not applied (the policy acts only in its
        states).
        """
        v = self._views
        if (
            self.buffer_steps
            and not self._buffered
            and self.fsm.preinsert_check_due(physics.data.time)
        ):
            # Paper §V-B: b physics steps of controller alone (residual held, no policy
            # inference) before the state machine checks the pre-insert goal.
            self._buffered = True
            self.run_physics(physics, self.buffer_steps)
        setpoint = self.fsm.tick(physics.data.time, v["qpos"][:7].copy(), v["wrench"][:3].copy())
        if setpoint is not None:
            self.controller.set_target(setpoint)
        if self.policy_active and action is not None and len(action):
            try:
                self.residual.split(action, self.command)
            except NonFiniteActionError:
                self.command.clear()
                self.fault = "non-finite action"
        else:
            self.command.clear()

    def run_physics(self, physics, n_steps: int | None = None) -> None:
        """Run the physics steps of one control period (``n_steps``, default 25).

        Raises:
            dm_control.rl.control.PhysicsError: a MuJoCo warning or a non-finite state;
                ``self.fault`` says which. Composer then ends the episode as a failure.
        """
        if self.fsm.finished or self.fault is not None:
            return
        n = self._n_physics if n_steps is None else n_steps
        c = self.command
        v = self._views
        state = int(self.fsm.state)
        args = (
            self._model_ptr,
            self._data_ptr,
            v["qpos"],
            v["qvel"],
            v["ctrl"],
            float(physics.data.time),
            v["warnings"],
            v["tau"],
            v["contact"],
            v["tcp_pos"],
            v["tcp_xmat"],
            v["wrench"],
            self.controller.state,
            c.feedback_mode,
            c.effort_mode,
            c.d_q,
            c.d_pose,
            c.d_tau,
            c.d_wrench,
            self.controller.tcp_offset_m,
            self._robot_tau_prev,
            self._robot_limits,
            self._robot_max_delta,
            n,
            self._dt,
            self.stats,
            self._trace,
            self._trace_row,
            state,
            self.sector_cull.arrays,
        )
        if self._kernel is None:  # the first call resolves the types, later ones skip that
            status, done, self._trace_row = loop.run_period(*args)
            self._kernel = loop.entry_point(loop.run_period, args)
        else:
            status, done, self._trace_row = self._kernel(*args)
        self.state_steps[state] += done
        if status != loop.STATUS_OK:
            self.fault = {
                loop.STATUS_WARNING: "mujoco warning",
                loop.STATUS_NONFINITE: "non-finite state",
            }[status]
            raise control.PhysicsError(f"physics fault in {self.fsm.state.label}: {self.fault}")

    def get_reward(self, physics) -> float:
        reward = super().get_reward(physics)
        if reward > 0:
            self.success = True
        return reward

    def should_terminate_episode(self, physics) -> bool:
        return self.success or self.fsm.finished or self.fault is not None

    # ---- traces ---------------------------------------------------------------------------

    def start_trace(self, max_steps: int | None = None) -> None:
        """Record one row per physics step (columns :data:`rfl.sim.loop.TRACE_COLUMNS`).

        Call after ``env.reset()``; ``max_steps`` defaults to the episode's time limit.
        """
        rows = self._max_physics_steps if max_steps is None else max_steps
        self._trace = np.zeros((rows, loop.N_TRACE))
        self._trace_row = 0

    def trace(self) -> np.ndarray:
        """The rows recorded since the episode started, shape (steps, N_TRACE)."""
        return self._trace[: self._trace_row].copy()


class InsertionEnvironment(composer.Environment):
    """A composer environment whose one substep per control step is the 1 kHz kernel.

    ``step`` advances one control step (25 ms). :meth:`reset_to_policy` and
    :meth:`step_to_policy` are the policy's view: they step the controller alone through
    the states in which the policy does not act, so every call is one policy step.
    :meth:`reset_to_policy` restores the cached end of ``move_to_preinsert`` where that gives
    the same episode bit for bit (:mod:`rfl.sim.prefix`); ``reset`` and ``step`` always
    simulate.
    """

    def reset_to_policy(self):
        """Reset, then run the controller alone until the policy's first state (or the end).

        Returns:
            (timestep, control steps taken, the restored prefix's included).
        """
        return self.advance_to_policy(self.reset())

    def advance_to_policy(self, timestep):
        """From ``reset``'s ``timestep``: run the controller alone to the policy's first state.

        Restores the cached prefix where that is exact for this episode, else simulates it
        (recording it the first time). Call it right after ``reset`` (a trace started in
        between gets the restored rows).

        Returns:
            (timestep, control steps taken, the restored prefix's included).

        Raises:
            ValueError: the episode has already been stepped.
        """
        if self.physics.data.time != 0.0 or not timestep.first():
            raise ValueError("advance_to_policy must follow reset() directly")
        cache = self._task.prefix_cache
        steps = cache.restore(self)
        recorder = None if steps else cache.recorder(self)
        return self._advance(timestep, 0.0, steps=steps, recorder=recorder)

    def step_to_policy(self, action):
        """Apply ``action`` for one control step, then run to the policy's next state.

        Returns:
            (timestep with the reward summed over the control steps, control steps taken).
        """
        timestep = self.step(action)
        return self._advance(timestep, timestep.reward or 0.0, steps=1)

    def _advance(self, timestep, reward: float, steps: int = 0, recorder=None):
        zero = np.zeros(self.action_spec().shape)
        while not timestep.last() and not self._task.policy_active:
            timestep = self.step(zero)
            reward += timestep.reward or 0.0
            steps += 1
            if recorder is not None:
                recorder.after_step(timestep, steps)
        return timestep._replace(reward=reward), steps

    def _substep(self, action) -> None:
        self._hooks.before_substep(self._physics_proxy, action, self._random_state)
        self._task.run_physics(self._physics_proxy)
        self._hooks.after_substep(self._physics_proxy, self._random_state)
