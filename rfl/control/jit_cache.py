"""A guard for numba's on-disk cache against constants it froze from other files.

numba compiles the module-level arrays and floats a jitted function reads into its machine
code, and ``cache=True`` keeps that code on disk keyed on the *function's own* source file
only. Constants defined elsewhere (the joint limits and tcp frame of :mod:`rfl.panda_spec`,
the chain read from the MJCF) can therefore change without invalidating the cache, and the
cached kernels would silently keep the old values; so can the jitted functions they call
from other files (numba does not track a cached function's callees: a kernel that calls the
controller would go on running the controller it was compiled with after an edit of
``rfl/control/impedance.py``). :func:`recompile_if_stale` compares what a jitted probe sees
with the current values (among them a :func:`source_crc` of the callees' files) and
recompiles the kernels when they differ. Each module whose kernels call jitted code of other
files runs it at import, after the imports of its callees (which guard their own kernels
first): ``rfl/control/kinematics.py``, ``rfl/control/impedance.py``,
``rfl/sim/sector_cull.py``, ``rfl/sim/loop.py``.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType

import numpy as np


def source_crc(*sources: ModuleType | Path) -> float:
    """CRC-32 of the modules' source files (and of other files, given as paths), as a float
    (exact: below 2**32)."""
    crc = 0
    for source in sources:
        path = source if isinstance(source, Path) else Path(source.__file__)
        crc = zlib.crc32(path.read_bytes(), crc)
    return float(crc)


def recompile_if_stale(
    probe: Callable[[np.ndarray], None], expected: np.ndarray, kernels: Iterable
) -> bool:
    """Recompile ``kernels`` if the compiled ``probe`` froze other constants than ``expected``.

    Args:
        probe: a jitted function of the kernels' module that writes the module constants as
            its compiled code sees them into its argument, a float64 array of
            ``expected``'s size.
        expected: the same constants as the Python module has them now, 1-D float64.
        kernels: the module's jitted functions (``probe`` included); each is recompiled,
            which drops its overloads and flushes its cache entry.

    Returns:
        True if the cache was stale and the kernels were recompiled.
    """
    seen = np.empty(expected.shape[0])
    probe(seen)
    if np.array_equal(seen, expected):
        return False
    for kernel in kernels:
        kernel.recompile()
    return True
