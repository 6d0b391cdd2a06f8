"""Typed configuration: dataclass schemas registered in Hydra's ConfigStore, and validation.

The YAML values live in ``conf/``; these schemas give every key its type, so a typo or an
unknown key fails when Hydra composes the config. :func:`validate` then checks ranges and
geometry and raises :class:`rfl.errors.ConfigError` naming the key, before any simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from rfl.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The ``conf/`` folder of a source checkout (an editable install keeps it next to rfl/)."""


@dataclass
class StdPair:
    """Standard deviations of the hole pose: position in m (horizontal), tilt in rad."""

    pos: float = 0.0
    ori: float = 0.0


@dataclass
class UncertaintyConfig:
    """One column of the paper's Table I: curriculum start, evaluation level, increment."""

    name: str = "none"
    initial: StdPair = field(default_factory=StdPair)
    eval: StdPair = field(default_factory=StdPair)
    increment: StdPair = field(default_factory=StdPair)


@dataclass
class WorldConfig:
    """Geometry and timing of the peg-in-hole world. Lengths in m, times in s, angles in rad."""

    peg_diameter_m: float = 0.025
    peg_length_m: float = 0.070
    peg_mass_kg: float = 0.05
    hole_diameter_m: float = 0.0258
    hole_depth_m: float = 0.040
    bore_sectors: int = 24
    fixture_half_width_m: float = 0.10
    fixture_base_thickness_m: float = 0.010
    # Centre of the fixture's upper face (the orientation pivot), world frame.
    hole_nominal_pos_m: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.10])
    physics_timestep_s: float = 0.001
    control_timestep_s: float = 0.025
    time_limit_s: float = 10.0
    camera_size_px: int = 84


@dataclass
class RflConfig:
    """The root config."""

    seed: int = 0
    world: WorldConfig = field(default_factory=WorldConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="rfl_schema", node=RflConfig)
    cs.store(group="uncertainty", name="uncertainty_schema", node=UncertaintyConfig)


def compose_config(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with Hydra overrides, outside a Hydra app.

    Args:
        overrides: Hydra override strings, e.g. ``["uncertainty=position", "seed=3"]``.
        config_name: the primary config file in ``conf/``.

    Returns:
        The composed config, validated with :func:`validate`.
    """
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=list(overrides or []))
    validate(cfg)
    return cfg


def _positive(cfg: Any, key: str) -> float:
    value = OmegaConf.select(cfg, key)
    if value is None or not math.isfinite(value) or value <= 0:
        raise ConfigError(key, f"must be a positive finite number, got {value!r}")
    return float(value)


def validate(cfg: DictConfig) -> None:
    """Check ranges and geometry; raise :class:`ConfigError` naming the first bad key."""
    for group in ("initial", "eval", "increment"):
        for axis in ("pos", "ori"):
            key = f"uncertainty.{group}.{axis}"
            value = OmegaConf.select(cfg, key)
            if value is None or not math.isfinite(value) or value < 0:
                raise ConfigError(key, f"a standard deviation must be >= 0, got {value!r}")
    for key in (
        "world.peg_diameter_m",
        "world.peg_length_m",
        "world.peg_mass_kg",
        "world.hole_diameter_m",
        "world.hole_depth_m",
        "world.fixture_half_width_m",
        "world.fixture_base_thickness_m",
        "world.physics_timestep_s",
        "world.control_timestep_s",
        "world.time_limit_s",
    ):
        _positive(cfg, key)
    w = cfg.world
    if w.hole_diameter_m <= w.peg_diameter_m:
        raise ConfigError(
            "world.hole_diameter_m",
            f"the hole ({w.hole_diameter_m} m) must be wider than the peg ({w.peg_diameter_m} m)",
        )
    if w.hole_depth_m >= w.peg_length_m:
        raise ConfigError(
            "world.hole_depth_m",
            f"the hole ({w.hole_depth_m} m) must be shallower than the peg is long "
            f"({w.peg_length_m} m), or the flange would hit the fixture",
        )
    if w.fixture_half_width_m <= w.hole_diameter_m:
        raise ConfigError("world.fixture_half_width_m", "the fixture must be wider than its hole")
    if w.bore_sectors < 8:
        raise ConfigError("world.bore_sectors", f"needs at least 8 sectors, got {w.bore_sectors}")
    if w.bore_sectors % 4:
        raise ConfigError("world.bore_sectors", f"must be a multiple of 4, got {w.bore_sectors}")
    if len(w.hole_nominal_pos_m) != 3:
        raise ConfigError("world.hole_nominal_pos_m", "must be [x, y, z] in m")
    ratio = w.control_timestep_s / w.physics_timestep_s
    if abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError(
            "world.control_timestep_s",
            f"must be a whole multiple of world.physics_timestep_s, got ratio {ratio}",
        )
    if w.camera_size_px < 16:
        raise ConfigError("world.camera_size_px", f"must be >= 16, got {w.camera_size_px}")
