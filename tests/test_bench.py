"""python -m rfl.bench runs and writes its named figures (no timing is asserted)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rfl.bench import main


@pytest.mark.slow
def test_bench_writes_a_json_object_of_named_figures(tmp_path, capsys):
    out = tmp_path / "bench.json"
    main(["--only", "physics", "render", "--out", str(out)])
    data = json.loads(out.read_text())
    figures = data["figures"]
    assert set(figures) == {
        "mj_step_us",
        "composer_substep_us",
        "composer_substep_ratio",
        "render_hand_camera_ms",
        "render_frame_buffer_ratio",
    }
    assert all(value > 0 for value in figures.values())
    assert figures["composer_substep_ratio"] == pytest.approx(
        figures["composer_substep_us"] / figures["mj_step_us"]
    )
    assert "mj_step_us" in capsys.readouterr().out  # the printed table


def test_unknown_bench_group_is_refused():
    with pytest.raises(SystemExit):
        main(["--only", "warp-drive"])


def test_paper_and_quick_runs_count_training_and_evaluation_episodes():
    from rfl.benchmarks.projection import episodes_per_run, sweep_runs
    from rfl.config import compose_config

    assert episodes_per_run(compose_config(["scale=paper"]).scale) == 16000 + 40 * 40 + 50 + 50
    assert episodes_per_run(compose_config(["scale=quick"]).scale) == 6000 + 24 * 20 + 50 + 50
    assert sweep_runs("fig5_contact", "paper") == 40 * 3 * 7


def test_projections_follow_their_formulas():
    from rfl.benchmarks.projection import projections

    figures = projections(0.3, 0.05, 0.5, 2.0)
    assert figures["paper_fig5_runs"] == 840
    paper_run_s = (0.3 - 0.05 * 0.5) * 17700 + 0.05 * 16000  # PPO only after training episodes
    assert figures["paper_fig5_node_hours_64"] == pytest.approx(paper_run_s * 840 / 64 / 3600)
    expected_s = (0.3 - 0.05 * 0.5) * 6580 / 2.0 + 0.05 * 6000
    assert figures["quick_run_minutes_2cores"] == pytest.approx(expected_s / 60)


def test_breakdown_rows_are_exclusive_and_add_up_to_the_total():
    from rfl.benchmarks.breakdown import CPU, ROWS, rows_from_timers

    train = {
        "kernel_free": 2.0, "kernel_contact": 4.0, "steps_free": 1000.0,
        "steps_contact": 1000.0, "env": 7.5, "observation": 0.5, "policy": 1.0,
        "episode": 9.5, "transfer": 0.1, "episodes": 4.0, CPU + "kernel_free": 1.0,
    }  # fmt: skip
    worker = {"train": train, "eval": {"episode": 3.0, "transfer": 0.05}}
    learner = {"ppo": 2.0, "checkpoint": 0.2, "transfer": 0.15}
    rows = rows_from_timers(20.0, worker, learner, controller_s=1e-3)
    assert [key for key, _ in ROWS] == list(rows)
    assert rows["controller"] == pytest.approx(2.0)  # 1 ms x 2000 steps
    assert rows["physics_free"] == pytest.approx(1.0) and rows["physics_contact"] == 3.0
    assert rows["python_control_step"] == pytest.approx(1.5)  # env less the kernel
    assert rows["episode_loop"] == pytest.approx(0.5)
    assert rows["transfer"] == pytest.approx(0.3)
    assert sum(rows.values()) == pytest.approx(20.0)
    cpu = rows_from_timers(5.0, worker, learner, controller_s=1e-4, clock=CPU)
    assert cpu["physics_free"] == pytest.approx(1.0 - 0.1) and cpu["ppo"] == 0.0
    assert sum(cpu.values()) == pytest.approx(5.0)


def test_vision_renders_one_frame_per_policy_step_and_restores_the_renderer():
    from rfl.benchmarks.replay import SHORT_RUN_OVERRIDES
    from rfl.benchmarks.vision import VISION_OVERRIDES, _frames_per_policy_step
    from rfl.config import compose_config
    from rfl.sim.render import CameraRenderer

    render = CameraRenderer.render
    cfg = compose_config([*VISION_OVERRIDES, *SHORT_RUN_OVERRIDES])
    assert _frames_per_policy_step(cfg) == 1.0
    assert CameraRenderer.render is render


def test_parallel_figures_are_nan_on_one_core(monkeypatch):
    import math

    from rfl.benchmarks import parallel

    monkeypatch.setattr(parallel, "available_cores", lambda: (0,))
    figures = parallel.parallel(None)
    assert set(figures) == {
        "parallel_ceiling", "sweep_layout_speedup", "sweep_layout_speedup_with_startup",
        "sweep_job_s_1core", "sweep_job_s_2cores",
    }  # fmt: skip
    assert all(math.isnan(v) for v in figures.values())


def test_parallel_layouts_make_the_same_runs():
    from rfl.benchmarks.parallel import SWEEP_RUN_OVERRIDES
    from rfl.config import compose_config
    from rfl.learn.provenance import config_hash

    one = compose_config([*SWEEP_RUN_OVERRIDES, "seed=0", "scale.workers=1"])
    two = compose_config([*SWEEP_RUN_OVERRIDES, "seed=0", "scale.workers=2"])
    assert config_hash(one) == config_hash(two)  # the same run, whatever the layout
    assert one.scale.n_train_envs == 4 and one.scale.episodes_per_update == 16


@pytest.mark.slow
def test_ppo_bench_shares_add_up():
    from rfl.benchmarks.ppo import ppo

    figures = ppo(None)
    per_episode, rollout = (
        figures["ppo_s_per_train_episode"],
        figures["ppo_rollout_s_per_train_episode"],
    )
    assert per_episode == pytest.approx(figures["ppo_update_s"] / 16)
    assert figures["ppo_share_of_training"] == pytest.approx(per_episode / (per_episode + rollout))
    assert 0.0 < figures["ppo_share_of_training"] < 1.0


def test_the_replay_reference_ends_in_the_episodes_own_state():
    """The ratios' reference simulates the same physics: the rollout of an episode's
    recorded torques reaches the episode's final state bit for bit."""
    import mujoco
    from mujoco import rollout

    from rfl.benchmarks.replay import record_episode
    from rfl.config import compose_config
    from rfl.sim import build_env

    env = build_env(compose_config(["uncertainty=none"]))
    initial, control, episode_s = record_episode(env)
    model = env.physics.model.ptr
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    final = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, env.physics.data.ptr, final, spec)
    states, _ = rollout.rollout(model, mujoco.MjData(model), initial[None], control[None])
    assert control.shape == (states.shape[1], 7) and episode_s > 0
    np.testing.assert_array_equal(states[0, -1], final)


@pytest.mark.slow
def test_a_training_runs_replay_is_that_runs_physics(tmp_path):
    """``train_episode_ratio``'s reference replays every episode of the timed run: as many
    physics steps and episodes, each ending in its episode's own state."""
    import rfl.sim.episode as episode_module
    from rfl.benchmarks.replay import record_training_run, replay_recorded
    from rfl.config import compose_config
    from rfl.learn.trainer import Trainer

    small = ["scale.train_episodes=4", "scale.eval_episodes=2", "scale.zero_shot_episodes=2"]
    small.append("scale.final_eval_episodes=2")
    cfg = compose_config(["scale=smoke", "scale.workers=0", *small, "uncertainty=both"])
    trainer = Trainer(cfg, tmp_path, progress=False)
    trainer.train()
    original = episode_module.run_episode
    replay = replay_recorded(record_training_run(cfg))
    assert episode_module.run_episode is original  # the recording hook is gone
    counters = trainer.counters
    assert replay.steps == counters.env_steps
    assert replay.episodes == counters.train_episodes + sum(counters.eval_episodes)
    assert replay.max_qpos_deviation == 0.0 and replay.seconds > 0


class _RowMixingModel:
    """A stand-in for ``model.step`` whose rows depend on the other rows (a batch mean)."""

    def initial_state(self, batch: int):
        import torch

        return (torch.zeros(batch, 2), torch.zeros(batch, 2))

    def step(self, obs, state):
        h = obs[:, :2] + state[0] + obs[:, :2].mean(dim=0, keepdim=True)
        return h, h, h[:, 0], (h, state[1])


def test_batch_rows_identical_detects_rows_that_depend_on_each_other():
    import torch

    from rfl.benchmarks.policy_step import _batch_rows_identical
    from rfl.config import compose_config
    from rfl.learn.models import make_model

    obs = torch.randn(5, 3, 4, generator=torch.Generator().manual_seed(0))
    assert not _batch_rows_identical(_RowMixingModel(), obs)
    assert _batch_rows_identical(_RowMixingModel(), obs[:, :1])  # a batch of one
    cfg = compose_config([])
    model = make_model(cfg, len(cfg.residual.scale)).eval()
    one = torch.randn(5, 1, model.obs_dim, generator=torch.Generator().manual_seed(1))
    assert _batch_rows_identical(model, one)


def test_overrides_may_follow_the_group_names():
    from rfl.bench import parse_args

    args = parse_args(
        ["--only", "breakdown", "vision", "experiment=fig3_vision", "--out", "b.json"]
    )
    assert (args.only, args.overrides, args.out) == (
        ["breakdown", "vision"],
        ["experiment=fig3_vision"],
        "b.json",
    )
    assert parse_args(["--out=b.json", "--", "seed=3"]).overrides == ["seed=3"]


def test_an_out_path_with_an_equals_sign_is_not_an_override():
    from rfl.bench import parse_args

    args = parse_args(["--only", "learn", "--out", "runs/seed=3.json", "scale=smoke"])
    assert (args.out, args.overrides) == ("runs/seed=3.json", ["scale=smoke"])
