"""BLAS on one thread: where this package's linear algebra runs.

Its matrices are tiny (9 × 9 to ~1500 × 17): a second BLAS thread brings nothing, and when the
other core is busy (a study's other worker, any other program) OpenBLAS's threads spin-wait for
it, which made SLSQP's subproblem ~25× slower here (8 ms instead of 0.3 ms per call).  A
reduction's rounding also depends on the thread count, so results would depend on the machine's
load.  SciPy's LAPACK is loaded first, so that the limit covers it too.
"""

from __future__ import annotations

__all__ = ["single_thread"]


def single_thread():
    """A context in which BLAS runs on one thread (the previous limits restored after)."""
    import scipy.linalg  # noqa: F401  (loads SciPy's BLAS/LAPACK before the limit is set)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1)
