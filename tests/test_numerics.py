"""The portable-numerics environment: its shell exports, its detection, the CPU's name."""

from __future__ import annotations

import os
import subprocess
import sys

from rfl.numerics import PORTABLE_NUMERICS_ENV, cpu_model

PROBE = "from rfl.numerics import portable_numerics; print(portable_numerics())"


def _probe(env: dict[str, str]) -> str:
    result = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True
    )
    return result.stdout.strip()


def test_the_printed_exports_give_a_shell_the_portable_environment():
    exports = subprocess.run(
        [sys.executable, "-m", "rfl.numerics"], capture_output=True, text=True, check=True
    ).stdout
    assert exports.count("export ") == len(PORTABLE_NUMERICS_ENV)
    script = f'{exports}\n"{sys.executable}" -c "{PROBE}"'
    shell = subprocess.run(["bash", "-c", script], capture_output=True, text=True, check=True)
    assert shell.stdout.strip() == "True"


def test_portable_numerics_needs_every_variable_at_its_value():
    bare = {k: v for k, v in os.environ.items() if k not in PORTABLE_NUMERICS_ENV}
    assert _probe({**bare, **PORTABLE_NUMERICS_ENV}) == "True"
    assert _probe(bare) == "False"
    one_off = {**bare, **PORTABLE_NUMERICS_ENV, "MKL_CBWR": "AUTO"}
    assert _probe(one_off) == "False"


def test_the_cpu_has_a_name():
    assert cpu_model().strip()
