"""The CPU kernels of numpy and OpenBLAS, fixed so that a result does not depend on the host.

OpenBLAS (built with ``DYNAMIC_ARCH``, as numpy's and SciPy's wheels are) and numpy choose their
kernels by the CPU when they load, and different kernels round differently.  An optimizer
amplifies a last-bit difference into another path: here, one default optimization took 340
evaluations with OpenBLAS's Haswell kernels and 366 with its Sandybridge ones (the same optimum
to 1e-13 relative), and a few of the studies' marginal counts (cells tied, starts agreeing) move.

:func:`pin_cpu_kernels`, called when ``rollingknee`` is imported, therefore asks for the kernels
of the x86-64-v3 level (AVX2 and FMA, every x86-64 CPU since 2013-2015) on such a CPU:
OpenBLAS's Haswell kernels (``OPENBLAS_CORETYPE``) and numpy without its AVX-512 loops
(``NPY_DISABLE_CPU_FEATURES``).  Both are read only when the libraries load, so this takes
effect only if numpy is not yet imported (a script that imports numpy first keeps its own
kernels); a value already in the environment is kept; ``ROLLINGKNEE_NATIVE_KERNELS=1`` turns it
off.  Other CPUs (without AVX2, ARM) keep their own kernels: there the last bits may differ.
"""

from __future__ import annotations

import os
import platform
import sys
from functools import lru_cache

__all__ = ["PINNED_KERNELS", "kernels_in_use", "pin_cpu_kernels"]

#: What is set (unless already set) on an x86-64-v3 CPU.
PINNED_KERNELS = {
    "OPENBLAS_CORETYPE": "Haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}


def _has_avx2_fma(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """True if the (first) CPU of ``cpuinfo`` lists the AVX2 and FMA flags."""
    try:
        with open(cpuinfo, encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {"avx2", "fma"} <= flags
    except OSError:
        pass
    return False


def pin_cpu_kernels(environ=os.environ, cpuinfo: str = "/proc/cpuinfo",
                    modules=sys.modules) -> bool:
    """Set :data:`PINNED_KERNELS` in ``environ`` where unset; True if they now apply (numpy not
    among the loaded ``modules``, an x86-64-v3 CPU by ``cpuinfo``, not turned off by
    ``ROLLINGKNEE_NATIVE_KERNELS=1``)."""
    if environ.get("ROLLINGKNEE_NATIVE_KERNELS") == "1" or "numpy" in modules:
        return False
    if not _has_avx2_fma(cpuinfo):
        return False
    for name, value in PINNED_KERNELS.items():
        environ.setdefault(name, value)
    return True


@lru_cache(maxsize=1)
def kernels_in_use() -> dict[str, object]:
    """What decides a result's last bits in this process, for the files that record it: the
    versions of Python, numpy, SciPy and Pinocchio, the kernels the BLAS libraries loaded (their
    architectures, by threadpoolctl) and the two variables of :data:`PINNED_KERNELS` as this
    process has them (None: unset; they count only if set before numpy loaded)."""
    import numpy as np
    import pinocchio as pin
    import scipy
    import scipy.linalg  # SciPy's own BLAS, loaded as the optimizer loads it
    from threadpoolctl import threadpool_info

    blas = sorted({str(i.get("architecture")) for i in threadpool_info()
                   if i.get("user_api") == "blas"})
    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "pinocchio": pin.__version__, "blas_kernels": blas,
            **{name: os.environ.get(name) for name in PINNED_KERNELS}}
