"""The contact measurements of docs/world.md ("Contact parameters and measurements").

Presses the peg into the bore on the probe carriage of :mod:`rfl.sim.contact_probe` (the
same peg and fixture entities as the task): an aligned peg at 20 N with 2 N against the
wall, and a peg 2 mm off the axis at 50 N; prints the worst penetration, the tip depths and
the MuJoCo warnings. The same measurements are tests (``tests/sim/test_contact.py``).

Usage: ``python experiments/contact_probe.py [overrides ...]`` (Hydra overrides of the
``world`` group, e.g. ``world.bore_sectors=16``).
"""

from __future__ import annotations

import argparse

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.sim.contact_probe import press


def main(argv: list[str] | None = None) -> None:
    """Print the contact measurements reported in docs/world.md."""
    from rfl.config import compose_config

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. world.bore_sectors=16")
    args = parser.parse_args(argv)
    world = compose_config(args.overrides).world
    aligned = press(world, force_n=20.0, lateral_force_n=2.0, start_height_m=-0.002)
    off_axis = press(world, offset_xy_m=(0.002, 0.0), force_n=50.0, lateral_free=False)
    rows = [
        (
            "aligned peg at 20 N, 2 N against the wall: worst penetration",
            f"{aligned.max_penetration_m * 1e3:.3f} mm",
        ),
        (
            "aligned peg at 20 N: tip depth / bore depth",
            f"{aligned.tip_depth_m * 1e3:.2f} / {aligned.bore_depth_m * 1e3:.1f} mm",
        ),
        ("2 mm off axis at 50 N: tip depth", f"{off_axis.tip_depth_m * 1e3:.3f} mm"),
        ("2 mm off axis at 50 N: worst penetration", f"{off_axis.max_penetration_m * 1e3:.3f} mm"),
        ("MuJoCo warnings (both runs)", str(aligned.warnings + off_axis.warnings)),
    ]
    for label, value in [("measurement", "value"), *rows]:
        print(f"{label:<64}{value:>16}")


if __name__ == "__main__":
    main()
