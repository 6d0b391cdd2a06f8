"""numba's on-disk cache does not go stale when a cached kernel's callees change."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rfl.control import impedance
from rfl.sim import loop, sector_cull

CALLEE = """
import numba

@numba.njit(cache=True)
def step(x):
    return x + {increment}
"""

CALLER = """
import numba
import numpy as np

import callee
from callee import step
from rfl.control.jit_cache import recompile_if_stale, source_crc

CRC = source_crc(callee)

@numba.njit(cache=True)
def kernel(x):
    return 2.0 * step(x)

@numba.njit(cache=True)
def probe(out):
    out[0] = CRC

{guard}
print(kernel(1.0))
"""

GUARD = "recompile_if_stale(probe, np.array([CRC]), (kernel, probe))"


def _run(folder: Path, increment: float, guard: str) -> float:
    (folder / "callee.py").write_text(textwrap.dedent(CALLEE.format(increment=increment)))
    (folder / "caller.py").write_text(textwrap.dedent(CALLER.format(guard=guard)))
    out = subprocess.run(
        [sys.executable, "caller.py"], cwd=folder, capture_output=True, text=True, check=True
    )
    return float(out.stdout.split()[-1])


@pytest.mark.parametrize("guarded", [True, False])
def test_an_edited_callee_reaches_a_cached_caller_only_with_the_guard(tmp_path, guarded):
    guard = GUARD if guarded else ""
    assert _run(tmp_path, 1.0, guard) == 4.0
    assert _run(tmp_path, 1.0, guard) == 4.0  # from the cache
    # numba keys a cached kernel on its own file: unguarded, the old callee stays in it.
    assert _run(tmp_path, 100.0, guard) == (202.0 if guarded else 4.0)


@pytest.mark.parametrize("module", [impedance, sector_cull, loop])
def test_every_guarded_kernel_module_was_compiled_with_its_current_callees(module):
    seen = np.empty(1)
    module._frozen_callees_crc(seen)
    assert seen[0] == module._CALLEES_CRC
