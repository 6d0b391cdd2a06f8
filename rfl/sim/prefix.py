"""A cached free-space prefix: the end of ``move_to_preinsert`` restored, not simulated.

Every episode starts the same way: composer's reset puts the arm at ``HOME_Q_RAD``, the
controller and the state machine reset, and the state machine moves the peg through free
space to the pre-insert pose, computed from the *nominal* hole pose only: ~1850 physics
steps (of ~3000-6000) in which the policy does not act. The episode's one random draw, the
hole pose, moves only the fixture, which can change the arm's motion only through a
contact. Where no contact can happen in that motion, its end state is the same for every
hole pose, bit for bit, and :class:`PrefixCache` restores it instead of simulating it.

Recording (the first episode of an environment that can use the cache): the episode is
simulated as always. The state after its last control step in ``move_to_preinsert`` (the
*cut*) is kept: a copy of the whole ``mjData``, every array of the controller's state
(set-point filter, adaptive terms, torque history), the state machine's attributes, the
task's episode counters (statistics, physics steps per state, buffer flag, torque-rate
history) and trace rows. The prefix's torques (from the trace) are then replayed from the
reset state in a scratch ``mjData`` with the kernel's step order (``mj_step2`` then
``mj_step1``). The replay must end bit-identical to the cut, with no contact at all
(``ncon == 0``) in any state from the reset on, and the episode's random state must not
have moved; otherwise the cache stays off. From the replay the cache keeps, per control
period, the world box around each moving geom that can collide with the fixture (their
``geom_aabb`` boxes at every physics step).

Restoring (a later episode, in :meth:`~rfl.sim.insertion.InsertionEnvironment.reset_to_policy`):
composer's reset has sampled and placed the hole as always (the same random draws). The
cache checks that no moving geom's box comes within :data:`CLEARANCE_M` of the box around
the fixture's geoms at this pose (MuJoCo makes a contact only within the geoms' margin,
0 here, so none can occur) and that the tcp is never within the success radius (plus
:data:`CLEARANCE_M`) of this episode's goal at the end of a prefix control step (composer's
reward is 0 throughout). By induction over the steps the simulated prefix would then be
the recorded one. It copies the cut back, runs ``mj_step1`` (positions, contacts and sensors
for this episode's fixture pose; the arm's are a function of the state, unchanged), and
returns the control steps it replaced. Step counters come from the cut, so physics steps
are counted as if simulated. Otherwise the episode is simulated.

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
"""Recordings with a contact in the prefix (its own hole pose too close) before the cache
gives up for that environment."""

_FSM_STATIC = frozenset({"cfg", "_kin"})
"""State-machine attributes that are configuration, not episode state."""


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

    data: mujoco.MjData
    controller: list[np.ndarray]
    fsm: dict
    task: dict
    trace_row: int
    control_steps: int


@dataclass
class _Cut:
    """A validated cut and what the per-episode checks need."""

    snapshot: _Snapshot
    trace: np.ndarray  # (physics steps, N_TRACE): the prefix's rows
    box_center: np.ndarray  # (periods, geoms, 3) world boxes around the moving geoms, m
    box_half: np.ndarray  # (periods, geoms, 3)
    obb_center: np.ndarray  # (states, geoms, 3) each moving geom's oriented box, m
    obb_rot: np.ndarray  # (states, geoms, 3, 3) its axes in the world
    obb_half: np.ndarray  # (geoms, 3) its half sizes, m
    chunk: np.ndarray  # (states,) the period of each state
    tcp: np.ndarray  # (control steps, 3) tcp position after each prefix control step, m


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
        self._cut: _Cut | None = None
        self._geometry: tuple | None = None
        self._attempts = 0
        self.restored = 0
        """Episodes restored so far (for tests and benchmarks)."""

    @property
    def ready(self) -> bool:
        """A validated cut is held."""
        return self._cut is not None and self.off_reason is None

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
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        for g in fixture:
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, model.geom_quat[g])
            local = model.geom_aabb[g, :3] + signs * model.geom_aabb[g, 3:]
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
        if self.off_reason is not None or self._cut is not None:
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
        physics = env.physics
        data = mujoco.MjData(physics.model.ptr)
        mujoco.mj_copyData(data, physics.model.ptr, physics.data.ptr)
        fsm = {k: v for k, v in vars(task.fsm).items() if k not in _FSM_STATIC}
        return _Snapshot(
            data=data,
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
        )

    def _validate(self, env, reset_data, snap: _Snapshot, trace, tcp) -> _Cut | None:
        """Replay the prefix's torques from the reset state; the cut if every check holds."""
        physics = env.physics
        model = physics.model.ptr
        n_steps = int(snap.task["stats"][loop.STAT_PHYSICS_STEPS])
        if snap.trace_row != n_steps or model.nu != loop.N_ARM or reset_data.ncon:
            return None
        moving = self._collision_geometry(physics)[3]
        first = loop.TRACE_COLUMNS.index("tau_cmd1")
        data = mujoco.MjData(model)
        mujoco.mj_copyData(data, model, reset_data)
        positions = [data.geom_xpos[moving]]  # every state from the reset on: (S, G, 3)
        rotations = [data.geom_xmat[moving]]  # (S, G, 9)
        for step in range(n_steps):
            data.ctrl[:] = trace[step, first : first + loop.N_ARM]
            mujoco.mj_step2(model, data)
            mujoco.mj_step1(model, data)
            if data.ncon or data.warning.number.any():
                return None  # a contact: try again with the next episode
            positions.append(data.geom_xpos[moving])
            rotations.append(data.geom_xmat[moving])
        cut = snap.data
        for name in ("qpos", "qvel", "act", "qacc_warmstart", "ctrl", "sensordata", "time"):
            if not np.array_equal(getattr(data, name), getattr(cut, name)):
                self.off_reason = f"the replayed prefix differs from the simulated one ({name})"
                return None
        # Each geom's local box as an oriented box in the world, per state, and the world
        # boxes that enclose them over each control period (state 0, the reset, in the first).
        rot = np.asarray(rotations).reshape(len(rotations), len(moving), 3, 3)
        half = model.geom_aabb[moving, 3:].copy()
        center = np.asarray(positions) + np.einsum("sgij,gj->sgi", rot, model.geom_aabb[moving, :3])
        extent = np.einsum("sgij,gj->sgi", np.abs(rot), half)
        period = int(self._task.physics_steps_per_period)
        chunk = np.maximum(np.arange(len(center)) - 1, 0) // period
        starts = np.flatnonzero(np.diff(chunk, prepend=-1))
        lo = np.minimum.reduceat(center - extent, starts, axis=0)
        hi = np.maximum.reduceat(center + extent, starts, axis=0)
        return _Cut(
            snapshot=snap,
            trace=trace[:n_steps].copy(),
            box_center=(lo + hi) / 2,
            box_half=(hi - lo) / 2,
            obb_center=center,
            obb_rot=rot,
            obb_half=half,
            chunk=chunk,
            tcp=np.asarray(tcp),
        )

    # ---- restoring --------------------------------------------------------------------------

    def _clear_of_fixture(self, physics) -> bool:
        """No moving geom's box within CLEARANCE_M of the fixture's box at this pose, and
        the tcp never within the success radius + CLEARANCE_M of the goal."""
        cut = self._cut
        assert cut is not None
        body, center, half, _ = self._collision_geometry(physics)
        data = physics.data.ptr
        pos = data.xpos[body]
        rot = data.xmat[body].reshape(3, 3)
        # Per period, the world box around each geom, in the fixture's frame: R^T (c - p),
        # half sizes |R^T| h. Where that is not clear, each state's oriented box instead.
        local = (cut.box_center - pos) @ rot
        extent = cut.box_half @ np.abs(rot)
        close = (np.abs(local - center) - extent - half).max(axis=-1) <= CLEARANCE_M
        if close.any():
            states, geoms = np.nonzero(close[cut.chunk])
            local = (cut.obb_center[states, geoms] - pos) @ rot
            axes = np.einsum("ji,njk->nik", rot, cut.obb_rot[states, geoms])  # R^T R_g
            extent = np.einsum("nij,nj->ni", np.abs(axes), cut.obb_half[geoms])
            if not np.all((np.abs(local - center) - extent - half).max(axis=-1) > CLEARANCE_M):
                return False
        goal = physics.bind(self._task.hole.goal_site).xpos
        return bool(np.all(np.linalg.norm(cut.tcp - goal, axis=1) > SUCCESS_RADIUS_M + CLEARANCE_M))

    def restore(self, env) -> int:
        """After ``env.reset()``: restore the cut if that is exact for this episode.

        Returns:
            The control steps replaced (0: nothing restored, simulate the prefix).
        """
        if not self.ready or env.observation_spec() or not self._clear_of_fixture(env.physics):
            return 0
        cut = self._cut
        assert cut is not None
        snap = cut.snapshot
        task = self._task
        physics = env.physics
        model, data = physics.model.ptr, physics.data.ptr
        mujoco.mj_copyData(data, model, snap.data)
        mujoco.mj_step1(model, data)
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
        rows = min(task._trace.shape[0], len(cut.trace))
        task._trace[:rows] = cut.trace[:rows]
        task._trace_row = rows
        self.restored += 1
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
        self._last: _Snapshot | None = None
        self._tcp: list[np.ndarray] = []
        self.done = False

    def after_step(self, timestep, control_steps: int) -> None:
        if self.done:
            return
        env, task = self._env, self._cache._task
        if task.fsm.state == State.MOVE_TO_PREINSERT and not timestep.last():
            self._last = self._cache._snapshot(env, control_steps)
            self._tcp.append(task._views["tcp_pos"].copy())
            return
        if task.fsm.state != State.MOVE_TO_PREINSERT and self._last is not None:
            self._finish()
        self._stop()

    def _finish(self) -> None:
        cache, env = self._cache, self._env
        snap = self._last
        assert snap is not None
        random_state = env.random_state.get_state()
        same_draws = all(
            np.array_equal(a, b) for a, b in zip(random_state, self._random_state, strict=True)
        )
        if not same_draws:
            cache.off_reason = "the episode's random state moved in move_to_preinsert"
            return
        trace = cache._task._trace
        cache._cut = cache._validate(env, self._reset_data, snap, trace, self._tcp)
        cache._attempts += 1
        if cache._cut is None and cache.off_reason is None and cache._attempts >= MAX_ATTEMPTS:
            cache.off_reason = f"a contact in move_to_preinsert in {MAX_ATTEMPTS} recordings"

    def _stop(self) -> None:
        self.done = True
        task = self._cache._task
        if task._trace is not self._user_trace:
            task._trace = self._user_trace
            task._trace_row = 0
