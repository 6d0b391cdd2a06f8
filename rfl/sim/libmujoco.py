"""MuJoCo's C stepping functions, callable from numba-compiled code.

The 1 kHz loop runs as one numba kernel per control step (DESIGN.md §6): it calls
``mj_step2`` and ``mj_step1`` of the ``libmujoco`` that ships inside the ``mujoco`` wheel,
through ctypes function pointers, on the raw ``mjModel*`` / ``mjData*`` of the Python
bindings (``MjModel._address``). No Python runs between physics steps.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco


def _load_library() -> ctypes.CDLL:
    folder = os.path.dirname(mujoco.__file__)
    candidates = sorted(glob.glob(os.path.join(folder, "libmujoco.so*"))) + sorted(
        glob.glob(os.path.join(folder, "libmujoco*.dylib"))
    )
    if not candidates:
        raise ImportError(f"no libmujoco shared library found in {folder}")
    return ctypes.CDLL(candidates[0])


_LIB = _load_library()


def _function(name: str):
    fn = getattr(_LIB, name)
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    fn.restype = None
    return fn


mj_step1 = _function("mj_step1")
"""``mj_step1(m, d)``: position- and velocity-dependent computations, sensors included."""
mj_step2 = _function("mj_step2")
"""``mj_step2(m, d)``: forces, accelerations and integration, using ``d->ctrl``."""


def addresses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """The raw ``mjModel*`` and ``mjData*`` addresses to pass to a kernel."""
    return model._address, data._address
