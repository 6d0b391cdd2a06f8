"""The paper's mechanism (Fig. 1b): action residuals are resisted, feedback residuals are not.

In ``move_to_preinsert`` the policy applies one constant residual, sized to shift the tcp
1 cm sideways (world +y):

- ``joint_feedback``: d_q = J^+ (-1 cm y) at the pre-insert pose: the controller believes
  the tcp is 1 cm short of its set-point and moves the real peg 1 cm;
- ``pose_feedback``: dx = (0, -1 cm, 0, 0, 0, 0), the same through FK/IK;
- ``wrench``: w = K_y * 1 cm, the force that would hold a 1 cm offset against the
  controller's nominal stiffness K_y (1500 N/m: 15 N);
- ``effort``: tau = J^T w, the same as joint torques.

The state machine is made to hold the pre-insert pose (its goal tolerance is set to zero
and its timeout to 6 s), and the tcp's settled sideways displacement against a zero-residual
run is read 5 s after the motion ended, for both controllers; the table is in
docs/residual.md and the test ``tests/residual/test_mechanism.py`` checks it.

Usage: ``python experiments/mechanism.py`` (prints the table).
"""

from __future__ import annotations

import numpy as np

SHIFT_M = 0.01
MODES = ("effort", "wrench", "joint_feedback", "pose_feedback")


def _run(controller: str, mode: str, action: np.ndarray | None, settle_s: float) -> np.ndarray:
    from rfl.config import compose_config
    from rfl.sim import build_env

    residual = "none" if action is None else mode
    cfg = compose_config(
        [
            f"controller={controller}",
            "uncertainty=none",
            f"residual={residual}",
            "residual.states=[move_to_preinsert]",
            "fsm.pose_tol_m=1e-9",
            "fsm.timeouts_s.move_to_preinsert=20.0",
            "world.time_limit_s=20.0",
        ]
    )
    env = build_env(cfg)
    timestep = env.reset()
    task = env.task
    end_s = task.fsm.preinsert_motion_s + settle_s
    zero = np.zeros(env.action_spec().shape)
    while env.physics.data.time < end_s and not timestep.last():
        timestep = env.step(zero if action is None else action)
    return env.physics.named.data.site_xpos["panda/peg/tcp"].copy()


def residual_actions(controller: str) -> dict[str, np.ndarray]:
    """The constant action (in [-1, 1]^d) of each mode that asks for the 1 cm shift."""
    from rfl.config import compose_config
    from rfl.control.kinematics import PandaKinematics
    from rfl.sim import build_env
    from rfl.sim.task import HOME_Q_RAD

    cfg = compose_config([f"controller={controller}", "uncertainty=none", "residual=none"])
    env = build_env(cfg)
    env.reset()
    fsm = env.task.fsm
    kin = PandaKinematics(cfg.world.peg_length_m)
    q_pre = kin.ik(fsm.preinsert_pos_m, fsm.preinsert_rot, HOME_Q_RAD, max_iters=200)
    jac = kin.jacobian(q_pre)
    stiffness_y = float(cfg.controller.stiffness[1])
    wrench = np.array([0.0, stiffness_y * SHIFT_M, 0.0, 0.0, 0.0, 0.0])
    feedback_pose = np.array([0.0, -SHIFT_M, 0.0, 0.0, 0.0, 0.0])
    d_q = np.linalg.pinv(jac) @ feedback_pose
    scales = {m: np.asarray(compose_config([f"residual={m}"]).residual.scale) for m in MODES}
    return {
        "effort": (jac.T @ wrench) / scales["effort"],
        "wrench": wrench / scales["wrench"],
        "joint_feedback": d_q / scales["joint_feedback"],
        "pose_feedback": feedback_pose / scales["pose_feedback"],
    }


def settled_displacements(controller: str, settle_s: float = 5.0) -> dict[str, float]:
    """Sideways (world y) displacement of the tcp in m, per mode, after ``settle_s``."""
    actions = residual_actions(controller)
    baseline = _run(controller, "none", None, settle_s)
    out = {}
    for mode in MODES:
        action = actions[mode]
        if np.any(np.abs(action) > 1.0):
            raise ValueError(f"{mode}: the 1 cm action {action} exceeds the action bounds")
        out[mode] = float(_run(controller, mode, action, settle_s)[1] - baseline[1])
    return out


def main() -> None:
    print(f"settled sideways tcp displacement for a residual sized for {SHIFT_M * 100:.0f} cm")
    print(f"{'mode':<16}{'impedance':>12}{'adaptive':>12}")
    results = {c: settled_displacements(c) for c in ("impedance", "adaptive")}
    for mode in MODES:
        row = "".join(f"{results[c][mode] * 1e3:>9.2f} mm" for c in ("impedance", "adaptive"))
        print(f"{mode:<16}{row}")


if __name__ == "__main__":
    main()
