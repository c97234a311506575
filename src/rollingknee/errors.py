"""The package's exceptions: one base class, subclasses that carry the offending value."""

from __future__ import annotations

from typing import Any

__all__ = [
    "GaitFileError",
    "InvalidStepError",
    "IpoptInterrupted",
    "ParameterError",
    "ReductionError",
    "RollingKneeError",
    "UnreachableError",
    "UrdfError",
    "ViewerError",
]


class RollingKneeError(Exception):
    """Base class of every error this package raises on purpose.

    The CLI prints ``str(error)`` on one line and exits non-zero, without a traceback.
    """


class ParameterError(RollingKneeError, ValueError):
    """A parameter (robot file field, CLI option, function argument) is out of its valid range."""

    def __init__(self, field: str, value: Any, valid: str, source: str | None = None) -> None:
        self.field = field
        self.value = value
        self.valid = valid
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field} = {value!r} is invalid; expected {valid}")


class UnreachableError(RollingKneeError):
    """The inverse geometric model has no solution (target out of the leg's reach)."""

    def __init__(self, what: str, distance_m: float, reach_min_m: float, reach_max_m: float):
        self.what = what
        self.distance_m = distance_m
        self.reach = (reach_min_m, reach_max_m)
        super().__init__(
            f"{what}: hip-to-ankle distance {distance_m:.4f} m is unreachable; "
            f"the leg reaches [{reach_min_m:.4f}, {reach_max_m:.4f}] m"
        )


class UrdfError(RollingKneeError):
    """A URDF file or text cannot be used as a rolling-knee biped."""


class GaitFileError(RollingKneeError):
    """A gait or study result file is missing, truncated, corrupt or of a foreign schema."""


class ViewerError(RollingKneeError):
    """The viewer cannot start (meshcat server failed) or the gait cannot be animated."""


class ReductionError(RollingKneeError):
    """A robot of example-robot-data cannot be reduced to the planar biped (one-line message)."""


class InvalidStepError(UnreachableError):
    """An optimizer asked for parameters that are no step (the IGM cannot reach them); raised
    inside an optimizer's callback so that it shortens its step."""

    def __init__(self, message: str = "the IGM cannot reach this step") -> None:
        RollingKneeError.__init__(self, message)


class IpoptInterrupted(KeyboardInterrupt):
    """KeyboardInterrupt during an IPOPT solve; ``best`` is the best point evaluated so far
    (a ``(x, fun, violation)`` tuple, or None), ``nfev`` the evaluations made."""

    def __init__(self, best: Any, nfev: int) -> None:
        where = "no point" if best is None else f"best f={best.fun:.6g} (viol {best.violation:.1e})"
        super().__init__(f"IPOPT interrupted after {nfev} evaluations; {where}")
        self.best, self.nfev = best, nfev

    @property
    def best_x(self) -> Any:
        """x of the best point, or None if nothing was evaluated."""
        return None if self.best is None else self.best.x
