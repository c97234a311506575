"""Names imported on first use: SciPy's interpolation and ODE solvers cost ~0.4 s to import,
and only the profiled knees need them, so ``from rollingknee import ...`` does not pay it.

>>> from rollingknee.lazy import lazy_attr
>>> brentq = lazy_attr("scipy.optimize", "brentq")
>>> round(brentq(lambda x: x * x - 2.0, 0.0, 2.0), 6)
1.414214
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["lazy_attr"]


class _Lazy:
    """Stands for ``module.name``: calls and attribute reads import it first."""

    def __init__(self, module: str, name: str) -> None:
        self._where = (module, name)
        self._target: Any = None

    def _resolve(self) -> Any:
        if self._target is None:
            module, name = self._where
            self._target = getattr(importlib.import_module(module), name)
        return self._target

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._resolve()(*args, **kwargs)

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("_"):
            raise AttributeError(attr)
        return getattr(self._resolve(), attr)

    def __repr__(self) -> str:
        return f"<lazy {'.'.join(self._where)}>"


def lazy_attr(module: str, name: str) -> Any:
    """``module.name``, imported when first called or read."""
    return _Lazy(module, name)
