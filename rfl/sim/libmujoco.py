"""MuJoCo's C stepping functions, callable from numba-compiled code.

The 1 kHz loop runs as one numba kernel per control step (docs/performance.md): it calls
``mj_step2`` and ``mj_step1`` of the ``libmujoco`` that ships inside the ``mujoco`` wheel
on the raw ``mjModel*`` / ``mjData*`` of the Python bindings (``MjModel._address``). No
Python runs between physics steps. The library is loaded into the process's symbol table
and the functions are declared as numba external functions, so kernels that call them
can be cached on disk (``cache=True``) like any other.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
from numba import types


def _library_path() -> str:
    folder = os.path.dirname(mujoco.__file__)
    candidates = sorted(glob.glob(os.path.join(folder, "libmujoco.so*"))) + sorted(
        glob.glob(os.path.join(folder, "libmujoco*.dylib"))
    )
    if not candidates:
        raise ImportError(f"no libmujoco shared library found in {folder}")
    return candidates[0]


llvm.load_library_permanently(_library_path())

_STEP_SIGNATURE = types.void(types.intp, types.intp)  # (const mjModel*, mjData*)

mj_step1 = types.ExternalFunction("mj_step1", _STEP_SIGNATURE)
"""``mj_step1(m, d)``: position- and velocity-dependent computations, sensors included."""
mj_step2 = types.ExternalFunction("mj_step2", _STEP_SIGNATURE)
"""``mj_step2(m, d)``: forces, accelerations and integration, using ``d->ctrl``."""


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """The raw ``mjModel*`` and ``mjData*`` addresses to pass to a kernel."""
    return model._address, data._address
