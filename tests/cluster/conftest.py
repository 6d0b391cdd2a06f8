"""The ``slurm_cluster`` fixture: a single-node Slurm (``tests/cluster/slurm_local.sh``).

Tests marked ``slurm`` use it. Where no Slurm can be started (its packages are missing, the
user is not root) they skip with the reason, except in CI (``CI=true``), where they fail.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).with_name("slurm_local.sh")


def _script(command: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(SCRIPT), command], capture_output=True, text=True, env=env, timeout=300
    )


@pytest.fixture(scope="session")
def slurm_cluster() -> dict[str, str]:
    """The environment (``SLURM_CONF`` set) of a running single-node Slurm.

    Started here unless it runs already (``.ci/run`` starts it); stopped at the end only if
    started here."""
    env = dict(os.environ)
    was_up = _script("status", env).returncode == 0
    if not was_up:
        started = _script("start", env)
        if started.returncode != 0:
            reason = f"no Slurm could be started: {started.stderr.strip()[-500:]}"
            if os.environ.get("CI") == "true":
                pytest.fail(f"{reason} (in CI the slurm tests must run)")
            pytest.skip(reason)
    conf = _script("env", env).stdout.strip().removeprefix("export SLURM_CONF=")
    env["SLURM_CONF"] = conf
    try:
        yield env
    finally:
        if not was_up:
            _script("stop", env)
