"""``python -m rfl.evaluate``: run N episodes of one configuration without learning.

Examples::

    python -m rfl.evaluate controller=adaptive uncertainty=both episodes=50 seed=0
    python -m rfl.evaluate uncertainty=position uncertainty.eval.pos=0.005 episodes=20
    python -m rfl.evaluate uncertainty=none episodes=1 trace=true video=true hydra.run.dir=DIR
    python -m rfl.evaluate episodes=10 video=true video_episodes=3   # the first 3 episodes
    python -m rfl.evaluate residual=hybrid policy=constant policy.value=0.1 episodes=5

It evaluates at the chosen uncertainty group's ``eval`` difficulty and writes, into its
Hydra run directory (``outputs/evaluate/<date>/<time>/`` unless ``hydra.run.dir`` is given;
the summary's last lines name it and every file):

- ``episodes.csv``: one row per episode (columns :data:`rfl.sim.episode.EPISODE_COLUMNS`);
- ``summary.json``: success rate and the episodes' worst penetration, torque and rate;
- ``trace.csv`` (``trace=true``): one row per physics step of every episode;
- ``video.mp4`` (``video=true``): the first episode from the overview camera, 40 fps;
  with ``video_episodes=N`` also ``video_ep1.mp4`` ... for the next N - 1 episodes.

Exit status: 0 done, 1 failed, 2 a config error (one line naming the key).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import CONF_DIR, register_configs, reject_schema_choices, validate
from rfl.errors import ConfigError, exit_if_config_error, run_app

VIDEO_SIZE_PX = (480, 640)


def video_path(out_dir: Path, episode: int) -> Path:
    """Episode ``episode``'s video: ``video.mp4`` for the first, ``video_ep<k>.mp4`` after."""
    return out_dir / ("video.mp4" if episode == 0 else f"video_ep{episode}.mp4")


class _Recorder:
    """Frames of one episode from the overview camera, streamed into its mp4 file."""

    def __init__(self, env, path: Path, fps: int) -> None:
        self.env, self.path, self.fps = env, path, fps
        self.renderer = self.writer = None

    def grab(self) -> None:
        import imageio.v2 as imageio

        from rfl.sim.render import CameraRenderer

        if self.renderer is None:  # made after the reset (composer builds the physics then)
            self.renderer = CameraRenderer(self.env.physics, "overview", VIDEO_SIZE_PX)
            self.writer = imageio.get_writer(self.path, fps=self.fps, macro_block_size=1)
        self.writer.append_data(self.renderer.render())

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.renderer is not None:
            self.renderer.close()


def evaluate(cfg: DictConfig, out_dir: Path) -> dict[str, float]:
    """Run ``cfg.episodes`` episodes and write the results into ``out_dir``.

    Returns:
        The summary (also ``summary.json``), with ``files``: the paths written.
    """
    from tqdm import tqdm

    from rfl.sim import build_env, loop
    from rfl.sim.episode import EPISODE_COLUMNS, run_episode

    validate(cfg)
    if cfg.episodes < 1:
        raise ConfigError("episodes", f"must be >= 1, got {cfg.episodes}")
    if cfg.video and not 1 <= cfg.video_episodes <= cfg.episodes:
        raise ConfigError(
            "video_episodes", f"must be in [1, episodes={cfg.episodes}], got {cfg.video_episodes}"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    from rfl.policies import make_policy

    env = build_env(cfg)
    policy = make_policy(cfg, env)
    rows, traces, videos = [], [], []
    fps = round(1.0 / cfg.world.control_timestep_s)
    bar = tqdm(range(cfg.episodes), desc="episodes", unit="ep", file=sys.stderr)
    for episode in bar:
        recorder = None
        if cfg.video and episode < cfg.video_episodes:
            recorder = _Recorder(env, video_path(out_dir, episode), fps)
            videos.append(recorder.path)
        try:
            result = run_episode(
                env,
                episode,
                int(cfg.seed),
                policy=policy,
                trace=cfg.trace,
                on_control_step=recorder.grab if recorder is not None else None,
            )
        finally:
            if recorder is not None:
                recorder.close()
        rows.append(result.row)
        if result.trace is not None:
            table = pd.DataFrame(result.trace, columns=loop.TRACE_COLUMNS)
            table.insert(0, "episode", episode)
            traces.append(table)
        successes = sum(r["success"] for r in rows)
        bar.set_postfix(success=f"{successes}/{len(rows)}")
    episodes = pd.DataFrame(rows, columns=EPISODE_COLUMNS)
    episodes.to_csv(out_dir / "episodes.csv", index=False)
    files = [out_dir / "config.yaml", out_dir / "episodes.csv"]
    if traces:
        pd.concat(traces).to_csv(out_dir / "trace.csv", index=False)
        files.append(out_dir / "trace.csv")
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
    return {**summary, "files": [*files, out_dir / "summary.json", *videos]}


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
    print(f"  output directory    {out_dir}")
    for path in summary["files"]:
        print(f"  wrote {path}")


register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        reject_schema_choices(HydraConfig.get().runtime.choices)
        summary = evaluate(cfg, out_dir)
    except Exception as error:
        exit_if_config_error(error)
        raise
    _print_summary(cfg, summary, out_dir)


if __name__ == "__main__":
    run_app(main)
