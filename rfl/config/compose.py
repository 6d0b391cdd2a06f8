"""Composing the config outside a Hydra app, the ConfigStore registration, group options.

:func:`compose_config` is what tests, benchmarks and scripts call; ``rfl.run`` and
``rfl.evaluate`` compose through ``@hydra.main`` after :func:`register_configs`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from rfl.config.naming import default_run_dir, sweep_subdir
from rfl.config.schemas import GROUP_SCHEMAS, EvaluateConfig, RflConfig
from rfl.config.validation import validate
from rfl.curriculum.config import register as register_curriculum
from rfl.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
"""The ``conf/`` folder of a source checkout (an editable install keeps it next to rfl/)."""


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore and rfl's resolvers (idempotent)."""
    if not OmegaConf.has_resolver("rfl_subdir"):
        OmegaConf.register_new_resolver("rfl_subdir", sweep_subdir)
    if not OmegaConf.has_resolver("rfl_run_dir"):
        OmegaConf.register_new_resolver("rfl_run_dir", default_run_dir)
    cs = ConfigStore.instance()
    cs.store(name="rfl_schema", node=RflConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    for group, schema in GROUP_SCHEMAS.items():
        cs.store(group=group, name=f"{group}_schema", node=schema)
    register_curriculum(cs)


def compose_config(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with Hydra overrides, outside a Hydra app.

    Args:
        overrides: Hydra override strings, e.g. ``["uncertainty=position", "seed=3"]``.
        config_name: the primary config file in ``conf/``.

    Returns:
        The composed config, validated with :func:`rfl.config.validation.validate`.
    """
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=list(overrides or []))
    validate(cfg)
    return cfg


def group_options(group: str) -> list[str]:
    """The options of config group ``group``: its files ``conf/<group>/<option>.yaml``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def reject_schema_choices(choices: Any) -> None:
    """Raise :class:`ConfigError` for a group set to its schema (``residual=residual_schema``).

    The schemas are stored in their groups so that the option files can extend them, which
    makes Hydra accept them as options; they hold only the schema's defaults.

    Args:
        choices: ``hydra.runtime.choices``, group -> chosen option.
    """
    for group, option in dict(choices or {}).items():
        if isinstance(option, str) and option.endswith("_schema") and "/" not in str(group):
            raise ConfigError(
                str(group),
                f"'{option}' is the group's schema, not an option; options: "
                f"{', '.join(group_options(str(group)))}",
            )


def check_trainable(cfg: DictConfig) -> None:
    """A config ``rfl.run`` can train: it has a policy (``residual`` other than none)."""
    if cfg.residual.name == "none":
        modes = ", ".join(o for o in group_options("residual") if o != "none")
        raise ConfigError(
            "residual",
            f"residual=none is the controller alone: it has no policy to train "
            f"(python -m rfl.evaluate runs it); choose one of {modes}",
        )
