"""Table I of the paper (adaptive domain randomisation parameters), read from ``conf/``.

:func:`table1_data` gives the initial, evaluation and increment stds of each uncertainty
setting (``conf/uncertainty/*.yaml``) and the curriculum's success-rate bounds
(``conf/curriculum/adaptive.yaml``, :func:`curriculum_bounds`); :func:`rfl.analysis.figures.table1`
draws it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import OmegaConf

from rfl.analysis.schema import UNCERTAINTY_ORDER, ResultsError
from rfl.curriculum.config import DEFAULT_LOWER, DEFAULT_UPPER

SUCCESS_RATE_BOUNDS: tuple[float, float] = (DEFAULT_LOWER, DEFAULT_UPPER)
"""The curriculum lowers the difficulty below 0.6 and raises it above 0.7 (Table I); used
when ``conf/curriculum/adaptive.yaml`` gives no ``lower``/``upper``."""

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
"""The ``conf/`` folder of a source checkout, as ``rfl.config.CONF_DIR`` (not imported from
there: reading two YAML files should not need the simulator)."""


def curriculum_bounds(conf_dir: str | Path = CONF_DIR) -> tuple[float, float]:
    """The adaptive curriculum's success-rate bounds ``(lower, upper)``.

    Read from ``<conf_dir>/curriculum/adaptive.yaml`` (keys ``lower``, ``upper``); the
    paper's :data:`SUCCESS_RATE_BOUNDS` when that file or those keys are absent.
    """
    path = Path(conf_dir) / "curriculum" / "adaptive.yaml"
    if not path.is_file():
        return SUCCESS_RATE_BOUNDS
    cfg = OmegaConf.load(path)
    lower, upper = cfg.get("lower"), cfg.get("upper")
    if lower is None or upper is None:
        return SUCCESS_RATE_BOUNDS
    return float(lower), float(upper)


def table1_data(
    conf_dir: str | Path | None = None,
    uncertainties: Sequence[str] = UNCERTAINTY_ORDER,
    success_bounds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Table I (adaptive domain randomisation parameters) from ``conf/uncertainty/*.yaml``.

    Args:
        conf_dir: the config folder; default :data:`CONF_DIR`.
        uncertainties: the columns, each a file ``uncertainty/<name>.yaml`` (its ``defaults``
            key is dropped).
        success_bounds: the curriculum's success-rate bounds (lower, upper); default
            :func:`curriculum_bounds` of ``conf_dir``.

    Returns:
        Index ``(quantity, stage)``: ``("pos_std_m" | "ori_std_rad", "initial" | "eval" |
        "increment")`` and ``("success_rate_bounds", "")``; one column per uncertainty.
        Stds are floats (m, rad); the bounds are ``(lower, upper)`` tuples.
    """
    conf = Path(conf_dir) if conf_dir is not None else CONF_DIR
    bounds = success_bounds if success_bounds is not None else curriculum_bounds(conf)
    index = [
        (quantity, stage)
        for quantity in ("pos_std_m", "ori_std_rad")
        for stage in ("initial", "eval", "increment")
    ] + [("success_rate_bounds", "")]
    columns: dict[str, list[Any]] = {}
    for name in uncertainties:
        path = conf / "uncertainty" / f"{name}.yaml"
        if not path.is_file():
            raise ResultsError(f"uncertainty config '{path}' does not exist")
        cfg = OmegaConf.to_container(OmegaConf.load(path))
        if not isinstance(cfg, dict):
            raise ResultsError(f"uncertainty config '{path}' is not a mapping")
        cfg.pop("defaults", None)
        try:
            values: list[Any] = [
                float(cfg[stage][axis])
                for axis in ("pos", "ori")
                for stage in ("initial", "eval", "increment")
            ]
        except (KeyError, TypeError) as exc:
            raise ResultsError(f"uncertainty config '{path}' lacks {exc}") from exc
        columns[name] = [*values, tuple(bounds)]
    return pd.DataFrame(
        columns, index=pd.MultiIndex.from_tuples(index, names=["quantity", "stage"])
    )
