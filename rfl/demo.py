"""``python -m rfl.demo``: a controller-free demo of the world, written to a results folder.

It builds the world from the embedded default config, samples a few hole poses at the
``eval`` difficulty, renders each from the hand camera (84x84, as the policy sees it) and
from the overview camera, runs the contact probe, and writes into ``--out``:

- ``scene.png``: the figure (overview and hand camera, one row per sampled hole pose);
- ``hole_poses.csv``: the sampled hole offsets (m) and tilts (rad);
- ``contact.json``: the contact measurements of ``rfl.sim.contact_probe``;
- ``config.yaml``: the resolved config.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from omegaconf import OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)


def main(argv: list[str] | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from rfl.config import compose_config
    from rfl.learn.observations import HAND_CAMERA
    from rfl.sim import build_env
    from rfl.sim.contact_probe import press
    from rfl.sim.render import CameraRenderer

    parser = argparse.ArgumentParser(prog="python -m rfl.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/demo", help="output folder (created)")
    parser.add_argument("--episodes", type=int, default=3, help="hole poses to render")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. uncertainty=position")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")

    cfg = compose_config(args.overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = build_env(cfg, raw_torque=True)
    rows, images = [], []
    for episode in range(args.episodes):
        env.reset()
        pose = env.task.hole_pose
        rows.append(
            {
                "episode": episode,
                "hole_dx": pose.offset_m[0],
                "hole_dy": pose.offset_m[1],
                "hole_rx": pose.tilt_rad[0],
                "hole_ry": pose.tilt_rad[1],
            }
        )
        hand = CameraRenderer(env.physics, HAND_CAMERA, cfg.world.camera_size_px)
        overview = CameraRenderer(env.physics, "overview", 320)
        images.append((overview.render().copy(), hand.render().copy()))
        hand.close()
        overview.close()
        print(f"[rfl.demo] episode {episode + 1}/{args.episodes} rendered", file=sys.stderr)
    pd.DataFrame(rows).to_csv(out / "hole_poses.csv", index=False)

    print("[rfl.demo] contact probe ...", file=sys.stderr)
    measurements = {
        "aligned_20N_side_2N": asdict(
            press(cfg.world, force_n=20.0, lateral_force_n=2.0, start_height_m=-0.002)
        ),
        "off_axis_2mm_50N": asdict(
            press(cfg.world, offset_xy_m=(0.002, 0.0), force_n=50.0, lateral_free=False)
        ),
    }
    (out / "contact.json").write_text(json.dumps(measurements, indent=2))
    (out / "config.yaml").write_text(OmegaConf.to_yaml(cfg))

    fig, axes = plt.subplots(len(images), 2, figsize=(8.5, 3.6 * len(images)), squeeze=False)
    for row, ((over, hand), info) in enumerate(zip(images, rows, strict=True)):
        axes[row, 0].imshow(over)
        axes[row, 0].set_title(
            f"overview: dx={info['hole_dx'] * 1e3:+.1f} mm, dy={info['hole_dy'] * 1e3:+.1f} mm, "
            f"tilt=({info['hole_rx']:+.3f}, {info['hole_ry']:+.3f}) rad",
            fontsize=7,
        )
        axes[row, 1].imshow(hand, interpolation="nearest")
        axes[row, 1].set_title("hand camera, 84x84 px", fontsize=8)
        for ax in axes[row]:
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "scene.png", dpi=110)
    plt.close(fig)
    print(f"[rfl.demo] wrote {out}/scene.png, hole_poses.csv, contact.json, config.yaml")
    return out


if __name__ == "__main__":
    main()
