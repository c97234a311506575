"""Gait optimizers: a registry of backends (one module each) and the multi-start driver.

>>> from rollingknee.optim import available_optimizers
>>> "nelder-mead" in available_optimizers()
True
"""

from __future__ import annotations

import importlib.util

from ..errors import ParameterError
from .backend import BackendRun, Objective, OptimizerBackend
from .result import OptimizationResult
from .scipy_backend import NelderMead, Slsqp, SlsqpFiniteDifference

__all__ = [
    "BACKENDS",
    "DEFAULT_OPTIMIZER",
    "DEFAULT_STARTS",
    "OPTIMIZERS",
    "BackendRun",
    "Objective",
    "OptimizationResult",
    "OptimizerBackend",
    "available_optimizers",
    "get_backend",
    "optimize_gait",
    "parameter_bounds",
]

#: name -> backend class, filled by the imports above (a backend whose library is missing is
#: simply not registered).
BACKENDS: dict[str, type[OptimizerBackend]] = {}


def _register(cls: type[OptimizerBackend], *aliases: str) -> None:
    for name in (cls.name, *aliases):
        BACKENDS[name] = cls


_register(Slsqp)
_register(SlsqpFiniteDifference)
_register(NelderMead)
if importlib.util.find_spec("casadi") is not None:  # IPOPT comes with the casadi wheel
    from .ipopt_backend import Ipopt

    _register(Ipopt)

#: The default: SLSQP on the exact derivatives, the backend that reaches the lowest criterion
#: fastest on the benchmark (benchmarks/run.py; README, Benchmarks).
DEFAULT_OPTIMIZER = "slsqp"
#: The names the CLI offers (``choices=``), default first.
OPTIMIZERS = tuple(dict.fromkeys([DEFAULT_OPTIMIZER, *BACKENDS]))


def available_optimizers() -> tuple[str, ...]:
    """Names of the installed backends, the default first."""
    return OPTIMIZERS


def get_backend(name: str) -> OptimizerBackend:
    """The backend called ``name``; an unknown or uninstalled one gets a one-line error that
    lists the available ones."""
    if name not in BACKENDS:
        raise ParameterError("optimizer", name, "one of " + ", ".join(OPTIMIZERS))
    return BACKENDS[name]()


from .multistart import (  # noqa: E402  (needs the registry)
    DEFAULT_STARTS,
    optimize_gait,
    parameter_bounds,
)
