"""Typed configuration: the schemas, composing and validating a config, folder names.

- :mod:`rfl.config.schemas`: the dataclass schemas of ``conf/`` (the root :class:`RflConfig`
  and one per group); a schema that is also a runtime parameter object is that object.
- :mod:`rfl.config.compose`: the ConfigStore registration, :func:`compose_config` (Hydra
  outside an app), the options of a group.
- :mod:`rfl.config.validation`: :func:`validate`, every range and geometry check, raising
  :class:`rfl.errors.ConfigError` naming the key, before any simulation.
- :mod:`rfl.config.naming`: run and sweep-job folder names (Hydra resolvers).
- :mod:`rfl.config.docs`: the reference page ``docs/config.md`` (``python -m rfl.config``);
  not imported here, as it reads the sweep launcher's schema.
"""

from __future__ import annotations

from rfl.config.compose import (
    CONF_DIR,
    check_trainable,
    compose_config,
    group_options,
    register_configs,
    reject_schema_choices,
)
from rfl.config.naming import default_run_dir, run_dirname, sweep_subdir
from rfl.config.schemas import (
    GROUP_SCHEMAS,
    ControllerConfig,
    CurriculumConfig,
    EvaluateConfig,
    ExperimentConfig,
    FaultInjectionConfig,
    FsmConfig,
    ModelConfig,
    ObservationConfig,
    PolicyConfig,
    PPOConfig,
    ResidualConfig,
    RflConfig,
    ScaleConfig,
    StdPair,
    UncertaintyConfig,
    VariantConfig,
    WorldConfig,
    to_schema,
)
from rfl.config.validation import reject_added_keys, residual_scale_bounds, validate

__all__ = [
    "CONF_DIR",
    "GROUP_SCHEMAS",
    "ControllerConfig",
    "CurriculumConfig",
    "EvaluateConfig",
    "ExperimentConfig",
    "FaultInjectionConfig",
    "FsmConfig",
    "ModelConfig",
    "ObservationConfig",
    "PPOConfig",
    "PolicyConfig",
    "ResidualConfig",
    "RflConfig",
    "ScaleConfig",
    "StdPair",
    "UncertaintyConfig",
    "VariantConfig",
    "WorldConfig",
    "check_trainable",
    "compose_config",
    "default_run_dir",
    "group_options",
    "register_configs",
    "reject_added_keys",
    "reject_schema_choices",
    "residual_scale_bounds",
    "run_dirname",
    "sweep_subdir",
    "to_schema",
    "validate",
]
