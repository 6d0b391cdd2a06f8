"""``python -m rfl.evaluate``: run N episodes of one configuration without learning.

Examples::

    python -m rfl.evaluate controller=adaptive uncertainty=both episodes=50 seed=0
    python -m rfl.evaluate uncertainty=position uncertainty.eval.pos=0.005 episodes=20
    python -m rfl.evaluate uncertainty=none episodes=1 trace=true video=true hydra.run.dir=DIR
    python -m rfl.evaluate residual=hybrid policy=constant policy.value=0.1 episodes=5

It evaluates at the chosen uncertainty group's ``eval`` difficulty and writes, into its
Hydra run directory:

- ``episodes.csv``: one row per episode (columns :data:`rfl.sim.episode.EPISODE_COLUMNS`);
- ``summary.json``: success rate and the episodes' worst penetration, torque and rate;
- ``trace.csv`` (``trace=true``): one row per physics step of every episode;
- ``video.mp4`` (``video=true``): the first episode from the overview camera.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
import numpy as np
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import CONF_DIR, register_configs, validate
from rfl.errors import ConfigError

VIDEO_SIZE_PX = (480, 640)


def evaluate(cfg: DictConfig, out_dir: Path) -> dict[str, float]:
    """Run ``cfg.episodes`` episodes and write the results into ``out_dir``."""
    from tqdm import tqdm

    from rfl.sim import build_env, loop
    from rfl.sim.episode import EPISODE_COLUMNS, run_episode
    from rfl.sim.render import CameraRenderer

    validate(cfg)
    if cfg.episodes < 1:
        raise ConfigError("episodes", f"must be >= 1, got {cfg.episodes}")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    from rfl.policies import make_policy

    env = build_env(cfg)
    policy = make_policy(cfg, env)
    rows, traces = [], []
    frames: list[np.ndarray] = []
    renderers: list[CameraRenderer] = []

    def grab() -> None:
        # Made after the reset: composer may rebuild the physics when it resets.
        if not renderers:
            renderers.append(CameraRenderer(env.physics, "overview", VIDEO_SIZE_PX))
        frames.append(renderers[0].render().copy())

    bar = tqdm(range(cfg.episodes), desc="episodes", unit="ep", file=sys.stderr)
    for episode in bar:
        result = run_episode(
            env,
            episode,
            int(cfg.seed),
            policy=policy,
            trace=cfg.trace,
            on_control_step=grab if cfg.video and episode == 0 else None,
        )
        rows.append(result.row)
        if result.trace is not None:
            table = pd.DataFrame(result.trace, columns=loop.TRACE_COLUMNS)
            table.insert(0, "episode", episode)
            traces.append(table)
        successes = sum(r["success"] for r in rows)
        bar.set_postfix(success=f"{successes}/{len(rows)}")
    episodes = pd.DataFrame(rows, columns=EPISODE_COLUMNS)
    episodes.to_csv(out_dir / "episodes.csv", index=False)
    if traces:
        pd.concat(traces).to_csv(out_dir / "trace.csv", index=False)
    for renderer in renderers:
        renderer.close()
    if frames:
        import imageio.v2 as imageio

        fps = round(1.0 / cfg.world.control_timestep_s)
        imageio.mimwrite(out_dir / "video.mp4", frames, fps=fps, macro_block_size=1)
    summary = {
        "episodes": len(episodes),
        "success_rate": float(episodes["success"].mean()),
        "max_penetration_mm": float(episodes["max_penetration_mm"].max()),
        "max_abs_torque": float(episodes["max_abs_torque"].max()),
        "max_torque_rate": float(episodes["max_torque_rate"].max()),
        "physics_warnings": int(episodes["physics_warnings"].sum()),
        "faults": int((episodes["fault"] != "").sum()),
        "pos_std": float(cfg.uncertainty.eval.pos),
        "ori_std": float(cfg.uncertainty.eval.ori),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _print_summary(cfg: DictConfig, summary: dict[str, float], out_dir: Path) -> None:
    print(
        f"controller={cfg.controller.name} residual={cfg.residual.name} "
        f"policy={cfg.policy.name} uncertainty={cfg.uncertainty.name} "
        f"(pos_std={summary['pos_std']} m, ori_std={summary['ori_std']} rad) seed={cfg.seed}"
    )
    print(f"  success rate        {summary['success_rate']:.3f} of {summary['episodes']} episodes")
    print(f"  worst penetration   {summary['max_penetration_mm']:.3f} mm")
    print(f"  largest |torque|    {summary['max_abs_torque']:.2f} Nm")
    print(f"  largest torque rate {summary['max_torque_rate']:.1f} Nm/s")
    print(f"  MuJoCo warnings     {summary['physics_warnings']}, faults {summary['faults']}")
    print(f"  wrote {out_dir}/episodes.csv")


register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        summary = evaluate(cfg, out_dir)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    _print_summary(cfg, summary, out_dir)


if __name__ == "__main__":
    main()
