"""Helpers of the scripts under ``experiments/``, a few episodes at most (not their runs)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_search_gain_recovers_a_known_uneven_feedback():
    search_gain = _load("jf_learned_gain").search_gain
    rng = np.random.default_rng(0)
    d = rng.normal(0.0, 0.01, size=(2000, 2))  # m
    dx = d * np.array([-0.7, -0.2]) + rng.normal(0.0, 1e-4, size=d.shape)
    k, k_x, k_y = search_gain(np.hstack([d, dx]))
    assert abs(k_x - 0.7) < 0.01 and abs(k_y - 0.2) < 0.01
    assert 0.2 < k < 0.7  # the isotropic fit lies between the two axes
    k0, *_ = search_gain(np.hstack([d, np.zeros_like(d)]))
    assert k0 == 0.0


def test_noisy_policy_holds_each_draw_and_draws_as_before_when_not_holding():
    noisy_policy = _load("jf_exploration_noise").noisy_policy

    from types import SimpleNamespace

    idle = SimpleNamespace(task=SimpleNamespace(fsm=SimpleNamespace(state=None)))  # no search

    def actions(hold: int) -> np.ndarray:
        policy = noisy_policy(idle, 0.2, np.random.default_rng([0, 3]), [], hold)
        return np.array([policy(None) for _ in range(6)])

    iid, held = actions(1), actions(3)
    reference = np.random.default_rng([0, 3])
    assert np.array_equal(iid, np.clip(reference.normal(0.0, 0.2, (6, 7)), -1, 1))
    assert np.array_equal(held[:3], np.broadcast_to(iid[0], (3, 7)))
    assert np.array_equal(held[3:], np.broadcast_to(iid[1], (3, 7)))


def test_policy_noise_runs_a_committed_policy_both_ways_on_the_same_holes():
    compare_run = _load("policy_noise").compare_run
    run = Path(__file__).resolve().parents[1] / "results/sweeps/paper/fig7_protocol_4envs/seed1"
    rows = compare_run(run, episodes=1, pos_std_m=None, ori_std_rad=None)
    assert len(rows) == 1 and rows[0]["ori_std_rad"] == 0.08 and rows[0]["pos_std_m"] == 0.005
    assert {rows[0]["mean_success"], rows[0]["sampled_success"]} <= {0, 1}


def test_fig3_oracle_helps_only_where_the_state_machine_goes_on_from_the_peg():
    """A hole 28 mm off (seed 0's first evaluation hole): the controller's spiral misses it;
    the joint-feedback oracle carries the peg over it only under ``fsm.anchor=entry``."""
    from rfl.config import compose_config
    from rfl.sim import build_env
    from rfl.sim.episode import run_episode

    headroom = _load("fig3_headroom")
    outcome = {}
    for anchor in ("nominal", "entry"):
        cfg = compose_config(
            [
                "experiment=fig3_vision",
                "variant=joint_feedback_preinsert",
                "observation=proprio",
                f"fsm.anchor={anchor}",
            ]
        )
        env = build_env(cfg)  # Fig. 3's evaluation std, 1.6 cm
        row = run_episode(env, 0, 0, policy=headroom.oracle_policy(env, cfg, 1.0)).row
        assert abs(row["hole_dx"]) > 0.02  # outside the 12.5 mm spiral
        outcome[anchor] = (bool(row["success"]), row["fsm_error"])
    assert outcome["entry"][0], outcome
    assert outcome["nominal"] == (False, "search_hole: hole not found"), outcome
