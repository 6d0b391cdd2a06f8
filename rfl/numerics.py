"""Numeric libraries' CPU-dependent kernels, and the environment that makes runs portable.

MKL (torch's BLAS), oneDNN, ATen's vectorised kernels, OpenBLAS (numpy's BLAS), numpy's own
SIMD loops, numba and glibc's libm (``sin``, ``exp``: FMA or not) choose their code by the
CPU they run on. The same seed on another CPU then differs in the last digits of a matrix
product, and soon after in its contacts and outcomes. With :data:`PORTABLE_NUMERICS_ENV` set
before Python starts, each of them runs its generic x86-64 code, so that a run should not
depend on the vector instructions of the CPU (MuJoCo's own code does not choose), at the
cost of slower linear algebra. The golden smoke-run test runs this way.
"""

from __future__ import annotations

import os
import platform
import shlex
from pathlib import Path

PORTABLE_NUMERICS_ENV: dict[str, str] = {
    "MKL_CBWR": "COMPATIBLE",  # MKL's conditional numerical reproducibility: SSE2 kernels
    "ONEDNN_MAX_CPU_ISA": "SSE41",
    "ATEN_CPU_CAPABILITY": "default",  # ATen's non-vectorised kernels
    "OPENBLAS_CORETYPE": "Prescott",  # OpenBLAS's generic x86-64 kernels
    "NUMBA_CPU_NAME": "generic",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",  # numpy's SIMD loops
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F",  # libm's sin, exp, ...
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
"""Environment variables (read when each library loads) for CPU-independent results."""


def portable_numerics() -> bool:
    """Whether this process runs with every variable of :data:`PORTABLE_NUMERICS_ENV` set."""
    return all(os.environ.get(key) == value for key, value in PORTABLE_NUMERICS_ENV.items())


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    """Print :data:`PORTABLE_NUMERICS_ENV` as shell exports, for a shell's ``eval``."""
    for key, value in PORTABLE_NUMERICS_ENV.items():
        print(f"export {key}={shlex.quote(value)}")


if __name__ == "__main__":
    main()
