"""A cached free-space prefix: an episode's motion before the fixture is restored, not simulated.

Every episode starts the same way: composer's reset puts the arm at ``HOME_Q_RAD``, the
controller and the state machine reset, and the state machine moves the peg through free
space to the pre-insert pose (``move_to_preinsert``, ~1850 physics steps, computed from the
*nominal* hole pose only), then down until it touches the fixture (``find_contact``,
another ~550-900). The policy does not act there. The episode's one random draw, the hole
pose, moves only the fixture, which can change the arm's motion only through a contact.
Up to the last state in which no contact can happen, the motion is therefore the same for
every hole pose, bit for bit, and :class:`PrefixCache` restores it instead of simulating it.

Recording (the first episode of an environment that can use the cache): the episode is
simulated as always. After each control step in ``move_to_preinsert`` or ``find_contact``
(while the policy does not act and the episode goes on) the cache keeps a snapshot: the
physics state (``mj_getState``, every component: ``mjSTATE_INTEGRATION``) and the sensor
readings (those of the acceleration stage come from the step before), every array of the
controller's state (set-point filter, adaptive terms, torque history), the state machine's
attributes, and the task's episode counters (statistics, physics steps per state, buffer
flag, torque-rate history, trace rows). The torques of those steps (from the trace) are
then replayed from the reset state in a scratch ``mjData`` in the kernel's step order
(``mj_step2`` then ``mj_step1``). Every snapshot must be met bit for bit; the replay is cut
at its first contact of any kind (``ncon > 0``; the recording's own fixture, or anything
else) and only the snapshots before it are kept; and the episode's random state must not
have moved. From the replay the cache keeps each moving geom that can collide with the
fixture as an oriented box (its ``geom_aabb``) in every state, and the world boxes that
enclose them over each control period.

Restoring (a later episode, in :meth:`~rfl.sim.insertion.InsertionEnvironment.reset_to_policy`):
composer's reset has sampled and placed the hole as always (the same random draws). The
cache finds the states whose moving boxes all stay more than :data:`CLEARANCE_M` from the
box around the fixture's geoms at this pose (MuJoCo makes a contact only within the geoms'
margin, 0 here, so none can occur there) and the control steps after which the tcp is more
than the success radius plus :data:`CLEARANCE_M` from this episode's goal (composer's
reward is 0 there), and restores the latest snapshot up to which both hold throughout:
by induction over the steps, the simulated episode would have reached exactly that state.
It sets the state, runs ``mj_step1`` (positions, contacts and position and velocity
sensors for this episode's fixture pose; the arm's are a function of the state), copies
the acceleration-stage sensor readings and the rest back, and returns the control steps it
replaced. Step counters come from the snapshot, so physics steps are counted as if
simulated. Where no snapshot qualifies, the episode is simulated.

The cache is off (:attr:`PrefixCache.off_reason`) where the policy acts in
``move_to_preinsert`` (``residual.states``: its actions, drawn with the episode's noise,
drive the prefix, and fault injection acts at the policy's third step), where a composer
observable is enabled (its buffers would not see the prefix), where the fixture has a plane,
when a recording check fails, and with the environment variable ``RFL_PREFIX_CACHE=0`` (to
compare runs with and without it).
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from rfl.control.fsm import State
from rfl.sim import loop
from rfl.sim.task import SUCCESS_RADIUS_M

CLEARANCE_M = 1e-3
"""Margin of the contact and success-radius checks, m (MuJoCo's contact margin here is 0)."""

ENV_SWITCH = "RFL_PREFIX_CACHE"
"""Environment variable: ``0`` turns the cache off in every environment built after it."""

MAX_ATTEMPTS = 3
"""Recordings without a usable snapshot before the cache gives up for that environment."""

PREFIX_STATES = frozenset({State.MOVE_TO_PREINSERT, State.FIND_CONTACT})
"""The states whose control steps are snapshotted."""

_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
_FSM_STATIC = frozenset({"cfg", "_kin"})
"""State-machine attributes that are configuration, not episode state."""
_BOX_SIGNS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)


def _controller_arrays(state) -> list[np.ndarray]:
    """Every array of a controller state (nested named tuples of arrays), in a fixed order."""
    arrays = []
    for value in state:
        if isinstance(value, np.ndarray):
            arrays.append(value)
        else:
            arrays.extend(_controller_arrays(value))
    return arrays


@dataclass
class _Snapshot:
    """The episode state after one control step (see the module docstring)."""

    physics: np.ndarray  # mj_getState(mjSTATE_INTEGRATION)
    sensordata: np.ndarray
    controller: list[np.ndarray]
    fsm: dict
    task: dict
    trace_row: int
    control_steps: int
    physics_steps: int


@dataclass
class _Prefix:
    """The validated snapshots and what the per-episode checks need."""

    snapshots: list[_Snapshot]
    trace: np.ndarray  # (physics steps, N_TRACE): the rows up to the last snapshot
    box_center: np.ndarray  # (periods, geoms, 3) world boxes around the moving geoms, m
    box_half: np.ndarray  # (periods, geoms, 3)
    obb_center: np.ndarray  # (states, geoms, 3) each moving geom's oriented box, m
    obb_rot: np.ndarray  # (states, geoms, 3, 3) its axes in the world
    obb_half: np.ndarray  # (geoms, 3) its half sizes, m
    period: np.ndarray  # (states,) the control period of each state
    tcp: np.ndarray  # (snapshots, 3) tcp position at each snapshot, m
    physics_steps: np.ndarray  # (snapshots,) physics steps done at each snapshot


class PrefixCache:
    """Record the prefix once per environment, then restore it where that is exact.

    Args:
        task: the :class:`~rfl.sim.insertion.InsertionTask` it belongs to.
    """

    def __init__(self, task) -> None:
        self._task = task
        self.off_reason: str | None = None
        if os.environ.get(ENV_SWITCH, "1") == "0":
            self.off_reason = f"{ENV_SWITCH}=0"
        elif State.MOVE_TO_PREINSERT in task.policy_states and task.residual.dim > 0:
            self.off_reason = "the policy acts in move_to_preinsert"
        self._prefix: _Prefix | None = None
        self._geometry: tuple | None = None
        self._acc_index: np.ndarray | None = None
        self._attempts = 0
        self.restored = 0
        """Episodes restored so far (for tests and benchmarks)."""
        self.restored_steps = 0
        """Physics steps those episodes did not simulate."""

    @property
    def ready(self) -> bool:
        """Validated snapshots are held."""
        return self._prefix is not None and self.off_reason is None

    # ---- geometry ---------------------------------------------------------------------------

    def _collision_geometry(self, physics) -> tuple:
        """(fixture body id, fixture box centre and half size in its frame, moving geom ids)."""
        if self._geometry is not None:
            return self._geometry
        model = physics.model.ptr
        body = int(physics.bind(self._task.hole.body).element_id)
        fixture = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
        if any(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE for g in fixture):
            self.off_reason = "the fixture has a plane geom"
        corners = []
        for g in fixture:
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[g])
            local = model.geom_aabb[g, :3] + _BOX_SIGNS * model.geom_aabb[g, 3:]
            corners.append(model.geom_pos[g] + local @ rot.reshape(3, 3).T)
        corners = np.concatenate(corners)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        moving = [
            g
            for g in range(model.ngeom)
            if model.body_weldid[model.geom_bodyid[g]] != 0
            and (
                model.npair > 0
                or any(
                    (model.geom_contype[g] & model.geom_conaffinity[f])
                    or (model.geom_contype[f] & model.geom_conaffinity[g])
                    for f in fixture
                )
            )
        ]
        margin = float(np.max(model.geom_margin)) if model.ngeom else 0.0
        self._geometry = (body, (lo + hi) / 2, (hi - lo) / 2 + margin, np.array(moving, int))
        return self._geometry

    # ---- recording --------------------------------------------------------------------------

    def recorder(self, env) -> _Recorder | None:
        """A recorder for this episode (call right after the reset), or None."""
        task = self._task
        rows = task._trace.shape[0]
        if self.off_reason is not None or self._prefix is not None:
            return None
        if rows and rows < task._max_physics_steps:  # a short user trace: not this episode
            return None
        if env.observation_spec():
            self.off_reason = "composer observables are enabled"
            return None
        self._collision_geometry(env.physics)
        if self.off_reason is not None:
            return None
        return _Recorder(self, env)

    def _snapshot(self, env, control_steps: int) -> _Snapshot:
        task = self._task
        model, data = env.physics.model.ptr, env.physics.data.ptr
        state = np.empty(mujoco.mj_stateSize(model, _STATE_SPEC))
        mujoco.mj_getState(model, data, state, _STATE_SPEC)
        fsm = {k: v for k, v in vars(task.fsm).items() if k not in _FSM_STATIC}
        return _Snapshot(
            physics=state,
            sensordata=data.sensordata.copy(),
            controller=[a.copy() for a in _controller_arrays(task.controller.state)],
            fsm=copy.deepcopy(fsm),
            task={
                "_buffered": task._buffered,
                "_robot_tau_prev": task._robot_tau_prev.copy(),
                "stats": task.stats.copy(),
                "state_steps": task.state_steps.copy(),
            },
            trace_row=task._trace_row,
            control_steps=control_steps,
            physics_steps=int(task.stats[loop.STAT_PHYSICS_STEPS]),
        )

    def _validate(self, env, reset_data, snapshots, trace, tcp) -> _Prefix | None:
        """Replay the recorded torques from the reset state; the snapshots it confirms."""
        model = env.physics.model.ptr
        if model.nu != loop.N_ARM or reset_data.ncon:
            return None
        if any(s.trace_row != s.physics_steps for s in snapshots):
            return None
        moving = self._collision_geometry(env.physics)[3]
        first = loop.TRACE_COLUMNS.index("tau_cmd1")
        data = mujoco.MjData(model)
        mujoco.mj_copyData(data, model, reset_data)
        state = np.empty(mujoco.mj_stateSize(model, _STATE_SPEC))
        positions = [data.geom_xpos[moving]]  # every state from the reset on: (S, G, 3)
        rotations = [data.geom_xmat[moving]]  # (S, G, 9)
        kept: list[_Snapshot] = []
        step = 0
        for snap in snapshots:
            contact = False
            while step < snap.physics_steps:
                data.ctrl[:] = trace[step, first : first + loop.N_ARM]
                mujoco.mj_step2(model, data)
                mujoco.mj_step1(model, data)
                step += 1
                if data.ncon or data.warning.number.any():
                    contact = True
                    break
                positions.append(data.geom_xpos[moving])
                rotations.append(data.geom_xmat[moving])
            if contact:
                break
            mujoco.mj_getState(model, data, state, _STATE_SPEC)
            if not (
                np.array_equal(state, snap.physics)
                and np.array_equal(data.sensordata, snap.sensordata)
            ):
                self.off_reason = "the replayed prefix differs from the simulated one"
                return None
            kept.append(snap)
        if not kept:
            return None  # a contact at once: try again with the next episode
        n_states = kept[-1].physics_steps + 1
        rot = np.asarray(rotations[:n_states]).reshape(n_states, len(moving), 3, 3)
        half = model.geom_aabb[moving, 3:].copy()
        local_center = model.geom_aabb[moving, :3]
        center = np.asarray(positions[:n_states]) + np.einsum("sgij,gj->sgi", rot, local_center)
        extent = np.einsum("sgij,gj->sgi", np.abs(rot), half)
        # The world boxes around each geom's boxes over each control period (state 0, the
        # reset, in the first).
        period_steps = int(self._task.physics_steps_per_period)
        period = np.maximum(np.arange(n_states) - 1, 0) // period_steps
        starts = np.flatnonzero(np.diff(period, prepend=-1))
        lo = np.minimum.reduceat(center - extent, starts, axis=0)
        hi = np.maximum.reduceat(center + extent, starts, axis=0)
        return _Prefix(
            snapshots=kept,
            trace=trace[: kept[-1].physics_steps].copy(),
            box_center=(lo + hi) / 2,
            box_half=(hi - lo) / 2,
            obb_center=center,
            obb_rot=rot,
            obb_half=half,
            period=period,
            tcp=np.asarray(tcp[: len(kept)]),
            physics_steps=np.array([s.physics_steps for s in kept]),
        )

    # ---- restoring --------------------------------------------------------------------------

    def _acc_sensordata(self, model) -> np.ndarray:
        """Indices of ``sensordata`` that the acceleration stage computes (mj_step2)."""
        if self._acc_index is None:
            index = [
                np.arange(model.sensor_adr[i], model.sensor_adr[i] + model.sensor_dim[i])
                for i in range(model.nsensor)
                if model.sensor_needstage[i] == mujoco.mjtStage.mjSTAGE_ACC
            ]
            self._acc_index = np.concatenate(index) if index else np.zeros(0, int)
        return self._acc_index

    def _clear_states(self, physics) -> np.ndarray:
        """Whether each recorded state is clear of the fixture at this pose, (states,) bool.

        Per control period, the world box around each geom in the fixture's frame
        (centre R^T (c - p), half sizes |R^T| h); where that is not clear, each state's
        oriented boxes instead.
        """
        prefix = self._prefix
        assert prefix is not None
        body, center, half, _ = self._collision_geometry(physics)
        data = physics.data.ptr
        pos = data.xpos[body]
        rot = data.xmat[body].reshape(3, 3)
        local = (prefix.box_center - pos) @ rot
        extent = prefix.box_half @ np.abs(rot)
        close = (np.abs(local - center) - extent - half).max(axis=-1) <= CLEARANCE_M
        clear = np.ones(len(prefix.period), bool)
        if close.any():
            states, geoms = np.nonzero(close[prefix.period])
            local = (prefix.obb_center[states, geoms] - pos) @ rot
            axes = np.einsum("ji,njk->nik", rot, prefix.obb_rot[states, geoms])  # R^T R_g
            extent = np.einsum("nij,nj->ni", np.abs(axes), prefix.obb_half[geoms])
            gap = (np.abs(local - center) - extent - half).max(axis=-1)
            clear[states[gap <= CLEARANCE_M]] = False
        return clear

    def _latest_exact(self, physics) -> _Snapshot | None:
        """The latest snapshot that this episode's simulation would reach exactly."""
        prefix = self._prefix
        assert prefix is not None
        clear = self._clear_states(physics)
        blocked = np.flatnonzero(~clear)
        first_close = blocked[0] if blocked.size else len(clear)  # states before it: clear
        goal = physics.bind(self._task.hole.goal_site).xpos
        near = np.linalg.norm(prefix.tcp - goal, axis=1) <= SUCCESS_RADIUS_M + CLEARANCE_M
        first_near = np.flatnonzero(near)
        usable = int(np.searchsorted(prefix.physics_steps, first_close))  # steps < first_close
        if first_near.size:
            usable = min(usable, int(first_near[0]))
        return prefix.snapshots[usable - 1] if usable else None

    def restore(self, env) -> int:
        """After ``env.reset()``: restore the latest exact snapshot for this episode.

        Returns:
            The control steps replaced (0: nothing restored, simulate from the reset).
        """
        if not self.ready or env.observation_spec():
            return 0
        snap = self._latest_exact(env.physics)
        if snap is None:
            return 0
        prefix = self._prefix
        assert prefix is not None
        task = self._task
        model, data = env.physics.model.ptr, env.physics.data.ptr
        mujoco.mj_setState(model, data, snap.physics, _STATE_SPEC)
        mujoco.mj_step1(model, data)
        late = self._acc_sensordata(model)  # read before the next mj_step2 recomputes them
        data.sensordata[late] = snap.sensordata[late]
        arrays = _controller_arrays(task.controller.state)
        for target, saved in zip(arrays, snap.controller, strict=True):
            np.copyto(target, saved)
        for key, value in copy.deepcopy(snap.fsm).items():
            setattr(task.fsm, key, value)
        task._buffered = snap.task["_buffered"]
        np.copyto(task._robot_tau_prev, snap.task["_robot_tau_prev"])
        np.copyto(task.stats, snap.task["stats"])
        np.copyto(task.state_steps, snap.task["state_steps"])
        task.command.clear()
        task.fault = None
        task.success = False
        rows = min(task._trace.shape[0], snap.trace_row)
        task._trace[:rows] = prefix.trace[:rows]
        task._trace_row = rows
        self.restored += 1
        self.restored_steps += snap.physics_steps
        return snap.control_steps


class _Recorder:
    """Follows the first episode's prefix (``after_step`` after every control step)."""

    def __init__(self, cache: PrefixCache, env) -> None:
        self._cache = cache
        self._env = env
        task = cache._task
        physics = env.physics
        self._reset_data = mujoco.MjData(physics.model.ptr)
        mujoco.mj_copyData(self._reset_data, physics.model.ptr, physics.data.ptr)
        self._random_state = env.random_state.get_state()
        self._user_trace = task._trace
        if task._trace.shape[0] == 0:  # the replay needs the prefix's torques
            task._trace = np.zeros((task._max_physics_steps, loop.N_TRACE))
        self._snapshots: list[_Snapshot] = []
        self._tcp: list[np.ndarray] = []
        self.done = False

    def after_step(self, timestep, control_steps: int) -> None:
        if self.done:
            return
        env, task = self._env, self._cache._task
        if task.fsm.state in PREFIX_STATES and not timestep.last() and not task.policy_active:
            self._snapshots.append(self._cache._snapshot(env, control_steps))
            self._tcp.append(task._views["tcp_pos"].copy())
            return
        self.done = True
        if self._snapshots:
            self._finish()
        if task._trace is not self._user_trace:
            task._trace = self._user_trace
            task._trace_row = 0

    def _finish(self) -> None:
        cache, env = self._cache, self._env
        random_state = env.random_state.get_state()
        if not all(
            np.array_equal(a, b) for a, b in zip(random_state, self._random_state, strict=True)
        ):
            cache.off_reason = "the episode's random state moved before the fixture"
            return
        trace = cache._task._trace
        prefix = cache._validate(env, self._reset_data, self._snapshots, trace, self._tcp)
        cache._prefix = prefix
        cache._attempts += 1
        if prefix is None and cache.off_reason is None and cache._attempts >= MAX_ATTEMPTS:
            cache.off_reason = f"no usable snapshot in {MAX_ATTEMPTS} recordings"
