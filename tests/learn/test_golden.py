"""The golden smoke run: a fixed-seed training run's tables, pinned to the last digit.

The default config (joint space hybrid, adaptive controller, both uncertainties) at
``scale=smoke`` with ``curriculum.window=2`` (so that the curricula move within 8 episodes),
seed 0. Its ``metrics.csv``, ``learner.csv`` and ``curriculum.csv``, every column but the
wall clock, must equal the files in ``tests/golden/`` exactly. An exact optimisation or a
refactor leaves them as they are; a change that alters a result regenerates them in the same
commit and says why::

    RFL_UPDATE_GOLDEN=1 python -m pytest tests/learn/test_golden.py

The run is a child process started with :data:`rfl.numerics.PORTABLE_NUMERICS_ENV`, so that
its tables do not depend on the CPU's BLAS, vector and ``libm`` kernels (masking further CPU
features leaves them unchanged). They do depend on the package versions, which is why
``pyproject.toml`` pins the numerical stack.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from rfl.numerics import PORTABLE_NUMERICS_ENV

GOLDEN_DIR = Path(__file__).resolve().parents[1] / "golden"
GOLDEN_OVERRIDES = ["residual=hybrid", "scale=smoke", "curriculum.window=2", "seed=0"]
TABLES = ("metrics.csv", "learner.csv", "curriculum.csv")
WALL_CLOCK_COLUMNS = frozenset({"wall_s"})
GOLDEN_RUN = """
import sys
from pathlib import Path
from rfl.config import compose_config
from rfl.run import train
cfg = compose_config(sys.argv[2:])
assert cfg.controller.name == "adaptive" and cfg.uncertainty.name == "both"
train(cfg, Path(sys.argv[1]), progress=False)
"""


def _deterministic(path: Path) -> str:
    table = pd.read_csv(path)
    table = table[[c for c in table.columns if c not in WALL_CLOCK_COLUMNS]]
    return table.to_csv(index=False)


@pytest.mark.slow
def test_the_golden_smoke_run_reproduces_its_tables_exactly(tmp_path):
    env = {**os.environ, **PORTABLE_NUMERICS_ENV}
    command = [sys.executable, "-c", GOLDEN_RUN, str(tmp_path / "run"), *GOLDEN_OVERRIDES]
    subprocess.run(command, env=env, check=True, timeout=600)
    produced = {name: _deterministic(tmp_path / "run" / name) for name in TABLES}
    assert len(pd.read_csv(tmp_path / "run" / "curriculum.csv")) > 0
    if os.environ.get("RFL_UPDATE_GOLDEN"):
        GOLDEN_DIR.mkdir(exist_ok=True)
        for name, text in produced.items():
            (GOLDEN_DIR / name).write_text(text)
    for name, text in produced.items():
        expected = (GOLDEN_DIR / name).read_text()
        assert text == expected, (
            f"{name} differs from tests/golden/{name}: a change altered the results of the "
            "golden run (see this module's docstring)"
        )
