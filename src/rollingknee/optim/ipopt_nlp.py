"""Minimise NumPy-defined NLPs with IPOPT (through casadi) using exact first derivatives.

Problem: ``min f(x)`` subject to ``bounds[:, 0] <= x <= bounds[:, 1]`` and ``lb <= g(x) <= ub``.
The Hessian of the Lagrangian is approximated by IPOPT's L-BFGS ("limited-memory").

* :func:`ipopt_minimize`: scipy-style separate callbacks (``fun``, ``grad``, :class:`Constraint`).
* :func:`ipopt_minimize_joint`: one ``evaluate(x) -> (f, grad, g, jac)`` for user code that
  computes everything in a single pass.

User functions are called only at points within the x bounds: IPOPT's ``bound_relax_factor``
is 0 here (its default, 1e-8, relaxes every bound by 1e-8·max(1, |bound|) and so evaluates, and
returns, points just outside the box, where user code is often undefined: an optimum on a bound
then meets an evaluation error at every step). ``ipopt_options`` can set it back.

User code sits behind a one-entry cache keyed on the bytes of ``x``: IPOPT's separate requests
for f, grad f, g and jac g at one point (casadi asks for f twice per point) cost one user
evaluation. casadi is imported lazily, on the first solve.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import IpoptInterrupted

FloatArray = NDArray[np.float64]
Evaluate = Callable[[FloatArray], tuple[Any, Any, Any, Any]]

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
# casadi reports a KeyboardInterrupt raised inside a Python callback as this IPOPT status.
_INTERRUPT_STATUS = "NonIpopt_Exception_Thrown"
_MESSAGES = {
    "Solve_Succeeded": "optimal solution found (tol reached)",
    "Solved_To_Acceptable_Level": "solved to acceptable level (acceptable_tol reached)",
    "Infeasible_Problem_Detected": "converged to a point of local infeasibility",
    "Maximum_Iterations_Exceeded": "maximum number of iterations exceeded",
    "User_Requested_Stop": "stopped by the iteration callback",
    "Search_Direction_Becomes_Too_Small": "search direction became too small",
    "Restoration_Failed": "restoration phase failed",
    "Invalid_Number_Detected": "NaN or inf in a function value or derivative",
}
_COMPONENTS = ("f", "grad", "g", "jac")


@dataclass(frozen=True)
class Constraint:
    """Constraint ``lb <= fun(x) <= ub`` with dense Jacobian ``jac(x)`` of shape (m, n).

    ``lb``/``ub`` are arrays of shape (m,) or scalars (broadcast); ``±np.inf`` marks a missing
    side and ``lb == ub`` an equality. ``fun`` is called once at ``x0`` to learn m. ``names``
    optionally labels the m rows (see ``IpoptResult.constr_names``).
    """

    fun: Callable[[FloatArray], ArrayLike]
    jac: Callable[[FloatArray], ArrayLike]
    lb: ArrayLike
    ub: ArrayLike
    names: Sequence[str] | None = None

    @classmethod
    def from_scipy(cls, con: Any) -> Constraint:
        """Convert a ``scipy.optimize.NonlinearConstraint`` whose ``jac`` is a callable."""
        if not callable(con.jac):
            raise TypeError("NonlinearConstraint.jac must be a callable returning a dense array")
        return cls(con.fun, con.jac, con.lb, con.ub)


class Multipliers(NamedTuple):
    """Final multipliers; negative at an active lower bound, positive at an active upper one."""

    lam_g: FloatArray
    lam_x: FloatArray


class BestPoint(NamedTuple):
    """Best point evaluated: lowest f among feasible points, else least constraint violation."""

    x: FloatArray
    fun: float
    violation: float


@dataclass(frozen=True)
class IpoptIterate:
    """What the per-iteration ``callback`` receives."""

    iteration: int
    x: FloatArray
    fun: float
    g: FloatArray


@dataclass(frozen=True)
class IpoptResult:
    """Outcome of a solve; all values except ``inf_pr``/``inf_du`` are evaluated at ``x``.

    ``success`` is True for both SUCCESS_STATUSES; ``status`` tells them apart.
    ``kkt_residual`` is the unscaled stationarity error ``max|grad f + jac^T lam_g + lam_x|``
    at ``x`` with IPOPT's final multipliers (complementarity not included). ``inf_pr`` and
    ``inf_du`` are IPOPT's last logged values: max constraint violation and scaled dual
    infeasibility of its internal (slack) formulation. ``constraint_violation`` is the max
    violation of the x bounds and of ``lb <= g <= ub``. ``nfev`` counts user evaluations
    (points; a point left and revisited counts again), ``njev`` those with derivatives.
    ``wall_time_s`` covers solver construction, the solve and the final evaluation;
    ``user_time_s`` the time spent inside user functions. ``constr_names`` labels ``constr``.
    """

    x: FloatArray
    fun: float
    success: bool
    status: str
    message: str
    nit: int
    nfev: int
    njev: int
    constraint_violation: float
    kkt_residual: float
    inf_pr: float
    inf_du: float
    multipliers: Multipliers
    constr: FloatArray
    wall_time_s: float
    user_time_s: float
    n_eval_errors: int
    constr_names: tuple[str, ...]


class _Box(NamedTuple):
    """Bounds on x and on g."""

    xl: FloatArray
    xu: FloatArray
    gl: FloatArray
    gu: FloatArray

    def violation(self, x: FloatArray, g: FloatArray) -> float:
        """Max bound violation of x and g (0 if feasible, inf if g is not finite)."""
        if not np.all(np.isfinite(g)):
            return float("inf")
        parts = (self.xl - x, x - self.xu, self.gl - g, g - self.gu)
        return float(max(0.0, *(np.max(p, initial=0.0) for p in parts)))


@dataclass(frozen=True)
class _Settings:
    tol: float
    max_iter: int
    acceptable_tol: float | None
    print_level: int
    callback: Callable[[IpoptIterate], Any] | None
    linear_solver: str
    ipopt_options: dict[str, Any] | None


def _casadi() -> Any:
    """Import casadi, or raise a one-line ImportError."""
    try:
        import casadi
    except ImportError as exc:
        raise ImportError(f"ipopt_nlp needs casadi (pip install casadi): {exc}") from None
    return casadi


def _as_float_array(value: Any, shape: tuple[int, ...] | None, label: str) -> FloatArray:
    """Return ``value`` as a float64 array of ``shape`` (None: any 1-D), else raise clearly."""
    try:
        arr = np.asarray(value)
    except ValueError as exc:  # ragged nested sequences
        raise TypeError(f"{label} returned a ragged {type(value).__name__}: {exc}") from None
    if arr.dtype.kind not in "biuf":  # np.asarray(None, float) would be a silent NaN
        raise TypeError(f"{label} returned {type(value).__name__} of {arr.dtype}, not reals")
    arr = arr.astype(np.float64, copy=False)
    if (shape is None and arr.ndim != 1) or (shape is not None and arr.shape != shape):
        want = "a 1-D array" if shape is None else f"shape {shape}"
        raise ValueError(f"{label} returned shape {arr.shape}; expected {want}")
    return arr


class _Oracle:
    """User evaluations behind a one-entry cache, with error and best-point bookkeeping."""

    def __init__(self, box: _Box, feas_tol: float, recoverable: tuple[type[BaseException], ...]):
        self.box, self.n, self.m = box, box.xl.size, box.gl.size
        self.feas_tol, self.recoverable = feas_tol, recoverable
        self.nfev = self.njev = self.n_eval_errors = 0
        self.user_time = 0.0
        self.error: BaseException | None = None
        self.last_eval_error: BaseException | None = None
        self.best: BestPoint | None = None
        self._key: bytes | None = None
        self._x = np.empty(0)
        self._store: dict[str, FloatArray] = {}
        self._best_done = False
        self.names = tuple(f"g[{i}]" for i in range(self.m))

    def serve(self, x: FloatArray, what: str) -> FloatArray:
        """``value`` for casadi: any exception is recorded, then aborts IPOPT at once."""
        if self.error is not None:
            raise KeyboardInterrupt  # casadi turns this into an immediate IPOPT abort
        try:
            return self.value(x, what)
        except BaseException as exc:
            self.error = exc
            raise KeyboardInterrupt from None

    def value(self, x: FloatArray, what: str) -> FloatArray:
        """Component ``what`` ("f", "grad", "g" or "jac") at ``x``, evaluated if not cached."""
        key = x.tobytes()
        if key != self._key:
            self._key, self._x, self._store, self._best_done = key, x.copy(), {}, False
        if what not in self._store:
            self._evaluate(what)
            self._record_best()
        return self._store[what]

    def record_error(self, exc: BaseException) -> None:
        """Remember an exception from user code run outside ``serve``."""
        self.error = self.error or exc

    def _evaluate(self, what: str) -> None:
        """Store at least ``what`` at ``self._x`` (subclass hook)."""
        raise NotImplementedError

    def _call(self, func: Callable[[FloatArray], Any]) -> Any:
        t0 = time.perf_counter()
        try:
            return func(self._x.copy())
        finally:
            self.user_time += time.perf_counter() - t0

    def _fail(self, exc: BaseException, whats: Sequence[str]) -> None:
        """Record a recoverable error: NaN values make IPOPT cut its step back."""
        self.n_eval_errors += 1
        self.last_eval_error = exc
        shapes = {"f": (), "grad": (self.n,), "g": (self.m,), "jac": (self.m, self.n)}
        self._store.update({w: np.full(shapes[w], np.nan) for w in whats})

    def _record_best(self) -> None:
        g = self._store.get("g", np.empty(0) if self.m == 0 else None)
        if self._best_done or "f" not in self._store or g is None:
            return
        self._best_done = True
        fun = float(self._store["f"])
        viol = self.box.violation(self._x, g)
        if np.isfinite(fun) and np.isfinite(viol) and _better(fun, viol, self.best, self.feas_tol):
            self.best = BestPoint(self._x.copy(), fun, viol)


def _better(fun: float, viol: float, best: BestPoint | None, tol: float) -> bool:
    """Feasible beats infeasible; then lower f (feasible) or lower violation (infeasible)."""
    if best is None:
        return True
    feasible, best_feasible = viol <= tol, best.violation <= tol
    if feasible != best_feasible:
        return feasible
    return fun < best.fun if feasible else viol < best.violation


class _JointOracle(_Oracle):
    """Oracle over ``evaluate(x) -> (f, grad, g, jac)``; one call fills every component."""

    def __init__(self, evaluate: Evaluate, box: _Box, feas_tol: float, recoverable: tuple):
        super().__init__(box, feas_tol, recoverable)
        self._fn = evaluate

    def _evaluate(self, what: str) -> None:
        self.nfev += 1
        self.njev += 1
        try:
            out = self._call(self._fn)
        except self.recoverable as exc:
            self._fail(exc, _COMPONENTS)
            return
        if not isinstance(out, Sequence) or len(out) != 4:
            raise TypeError("evaluate(x) must return a 4-tuple (f, grad, g, jac)")
        shapes = ((), (self.n,), (self.m,), (self.m, self.n))
        for what_i, value, shape in zip(_COMPONENTS, out, shapes):
            self._store[what_i] = _as_float_array(value, shape, f"evaluate(x)[{what_i}]")


class _SplitOracle(_Oracle):
    """Oracle over separate ``fun``, ``grad`` and constraint callbacks, each called lazily."""

    def __init__(
        self,
        fun: Callable,
        grad: Callable,
        constraints: Sequence[Constraint],
        x0: FloatArray,
        xl: FloatArray,
        xu: FloatArray,
        feas_tol: float,
        recoverable: tuple,
    ):
        self._fun, self._grad, self._cons = fun, grad, list(constraints)
        t0 = time.perf_counter()
        g0 = [
            _as_float_array(c.fun(x0.copy()), None, f"constraints[{i}].fun")
            for i, c in enumerate(self._cons)
        ]
        probe_time = time.perf_counter() - t0
        self._sizes = [g.size for g in g0]
        gl, gu = _constraint_bounds(self._cons, self._sizes)
        super().__init__(_Box(xl, xu, gl, gu), feas_tol, recoverable)
        self.user_time = probe_time
        self.names = _row_names(self._cons, self._sizes)
        if g0:  # the probe of the constraints at x0 is evaluation 1; its values stay cached
            self.nfev, self._key, self._x = 1, x0.tobytes(), x0.copy()
            self._store = {"g": np.concatenate(g0)}

    def _evaluate(self, what: str) -> None:
        if not self._store:
            self.nfev += 1
        if what in ("grad", "jac") and not {"grad", "jac"} & self._store.keys():
            self.njev += 1
        try:
            self._store[what] = self._compute(what)
        except self.recoverable as exc:
            self._fail(exc, (what,))

    def _compute(self, what: str) -> FloatArray:
        if what == "f":
            return _as_float_array(self._call(self._fun), (), "fun")
        if what == "grad":
            return _as_float_array(self._call(self._grad), (self.n,), "grad")
        pieces = []
        for i, (con, size) in enumerate(zip(self._cons, self._sizes)):
            func, shape = (con.fun, (size,)) if what == "g" else (con.jac, (size, self.n))
            pieces.append(_as_float_array(self._call(func), shape, f"constraints[{i}].{what}"))
        if what == "g":
            return np.concatenate([np.empty(0), *pieces])
        return np.vstack([np.empty((0, self.n)), *pieces])


def _row_names(cons: Sequence[Constraint], sizes: Sequence[int]) -> tuple[str, ...]:
    """Row labels: the constraint's ``names`` if given, else "c{i}[{j}]"."""
    names: list[str] = []
    for i, (con, size) in enumerate(zip(cons, sizes)):
        if con.names is not None and len(con.names) != size:
            raise ValueError(f"constraints[{i}].names has {len(con.names)} entries, not {size}")
        names += (
            [str(s) for s in con.names]
            if con.names is not None
            else [f"c{i}[{j}]" for j in range(size)]
        )
    return tuple(names)


def _constraint_bounds(cons: Sequence[Constraint], sizes: Sequence[int]) -> tuple:
    """Stacked (lb, ub) of the constraints, each broadcast to its size."""
    lows, highs = [np.empty(0)], [np.empty(0)]
    for i, (con, size) in enumerate(zip(cons, sizes)):
        try:
            lows.append(np.broadcast_to(np.asarray(con.lb, dtype=np.float64), (size,)))
            highs.append(np.broadcast_to(np.asarray(con.ub, dtype=np.float64), (size,)))
        except ValueError:
            raise ValueError(f"constraints[{i}]: lb/ub do not broadcast to ({size},)") from None
    return _check_bounds(np.concatenate(lows), np.concatenate(highs), "constraint")


def _check_bounds(low: FloatArray, high: FloatArray, label: str) -> tuple:
    """Reject NaN, lb > ub, lb = +inf and ub = -inf (casadi calls those ill-posed)."""
    bad = np.isnan(low) | np.isnan(high) | (low > high) | (low == np.inf) | (high == -np.inf)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"invalid {label} bounds at index {i}: [{low[i]}, {high[i]}]")
    return low.copy(), high.copy()


def _x_bounds(x0: ArrayLike, bounds: ArrayLike | None) -> tuple:
    """(x0, xl, xu) as float arrays, validated."""
    x = np.array(x0, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"x0 must be a non-empty 1-D array, got shape {x.shape}")
    if bounds is None:
        return x, np.full(x.size, -np.inf), np.full(x.size, np.inf)
    box = np.asarray(bounds, dtype=np.float64)
    if box.shape != (x.size, 2):
        raise ValueError(f"bounds must have shape ({x.size}, 2), got {box.shape}")
    return (x, *_check_bounds(box[:, 0], box[:, 1], "x"))


def _serve(oracle: _Oracle, what: str, arg: Any, res: Any) -> int:
    """Write ``oracle`` component ``what`` at x = ``arg[0]`` into casadi's buffer ``res[0]``."""
    x = np.frombuffer(arg[0], dtype=np.float64)  # casadi's memory: valid during the call only
    if res[0] is not None:
        out = np.frombuffer(res[0], dtype=np.float64)
        out[:] = np.ravel(oracle.serve(x, what), order="F")  # casadi is column-major
    return 0


class _ValueMixin:
    """casadi Function x (n x 1) -> oracle component ``what`` (rows x 1), exact Jacobian.

    Mixed into a casadi.Callback subclass by ``_callback_types``. casadi keeps only raw
    pointers to Callback objects, so the Jacobian callbacks are kept in ``keep_alive``.
    """

    def __init__(self, name: str, oracle: _Oracle, what: str, jac_what: str, rows: int):
        super().__init__()  # casadi.Callback.__init__
        self.oracle, self.what, self.jac_what, self.rows = oracle, what, jac_what, rows
        self.keep_alive: list[Any] = []
        self.construct(name, {})  # type: ignore[attr-defined]

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> Any:
        return _casadi().Sparsity.dense(self.oracle.n, 1)

    def get_sparsity_out(self, i: int) -> Any:
        return _casadi().Sparsity.dense(self.rows, 1)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: Any, res: Any) -> int:
        return _serve(self.oracle, self.what, arg, res)

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name: str, inames: list, onames: list, opts: dict) -> Any:
        jac = _callback_types()[1](name, self, inames, onames, opts)
        self.keep_alive.append(jac)
        return jac


class _JacobianMixin:
    """Dense Jacobian (rows x n) of a ``_ValueMixin``; inputs are x and the unused output."""

    def __init__(self, name: str, value: _ValueMixin, inames: list, onames: list, opts: dict):
        super().__init__()
        self.oracle, self.what, self.rows = value.oracle, value.jac_what, value.rows
        self.inames, self.onames = inames, onames
        # opts carries casadi's "derivative_of"
        self.construct(name, opts)  # type: ignore[attr-defined]

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return self.inames[i]

    def get_name_out(self, i: int) -> str:
        return self.onames[i]

    def get_sparsity_in(self, i: int) -> Any:
        sparsity = _casadi().Sparsity
        return sparsity.dense(self.oracle.n, 1) if i == 0 else sparsity(self.rows, 1)

    def get_sparsity_out(self, i: int) -> Any:
        return _casadi().Sparsity.dense(self.rows, self.oracle.n)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: Any, res: Any) -> int:
        return _serve(self.oracle, self.what, arg, res)


class _IterationMixin:
    """casadi ``iteration_callback`` running the user's callback; a nonzero output stops."""

    def __init__(self, oracle: _Oracle, user: Callable[[IpoptIterate], Any]):
        super().__init__()
        self.oracle, self.user, self.count = oracle, user, 0
        self.construct("iteration_callback", {})  # type: ignore[attr-defined]

    def get_n_in(self) -> int:
        return _casadi().nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return _casadi().nlpsol_out(i)

    def get_sparsity_in(self, i: int) -> Any:
        n, m = self.oracle.n, self.oracle.m
        rows = {"x": n, "lam_x": n, "f": 1, "g": m, "lam_g": m}.get(_casadi().nlpsol_out(i), 0)
        return _casadi().Sparsity.dense(rows, 1)

    def eval(self, arg: list) -> list:
        it = IpoptIterate(self.count, _vec(arg[0]), float(arg[1]), _vec(arg[2]))
        self.count += 1
        try:
            return [1.0 if self.user(it) else 0.0]
        except BaseException as exc:  # casadi would swallow it: record it and stop
            self.oracle.record_error(exc)
            return [1.0]


@functools.cache
def _callback_types() -> tuple[type, type, type]:
    """Return the casadi.Callback classes (made lazily, as casadi is imported lazily)."""
    base = _casadi().Callback
    value, jacobian, iteration = (
        type(mixin.__name__.strip("_").replace("Mixin", ""), (mixin, base), {})
        for mixin in (_ValueMixin, _JacobianMixin, _IterationMixin)
    )
    return value, jacobian, iteration


def _vec(dm: Any) -> FloatArray:
    return np.array(dm, dtype=np.float64).reshape(-1)


def _solver_options(s: _Settings) -> dict[str, Any]:
    opts: dict[str, Any] = {
        "print_time": False,
        # an evaluation failure is expected (it makes IPOPT shorten its step): counted in
        # n_eval_errors, not printed on every occurrence
        "show_eval_warnings": False,
        "ipopt.sb": "yes",
        "ipopt.print_level": s.print_level,
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.tol": s.tol,
        "ipopt.max_iter": s.max_iter,
        "ipopt.linear_solver": s.linear_solver,
        # iterates stay within the x bounds (module docstring)
        "ipopt.bound_relax_factor": 0.0,
    }
    if s.acceptable_tol is not None:
        opts["ipopt.acceptable_tol"] = s.acceptable_tol
    opts.update({f"ipopt.{k}": v for k, v in (s.ipopt_options or {}).items()})
    return opts


def _build_solver(oracle: _Oracle, settings: _Settings) -> tuple[Any, list[Any]]:
    """Return the casadi nlpsol and the callbacks it uses (keep them alive while it runs)."""
    ca = _casadi()
    Value, _, Iteration = _callback_types()
    x = ca.MX.sym("x", oracle.n)
    keep = [Value("f", oracle, "f", "grad", 1)]
    nlp = {"x": x, "f": keep[0](x)}
    if oracle.m:
        keep.append(Value("g", oracle, "g", "jac", oracle.m))
        nlp["g"] = keep[-1](x)
    opts = _solver_options(settings)
    if settings.callback is not None:
        keep.append(Iteration(oracle, settings.callback))
        opts["iteration_callback"] = keep[-1]
    return ca.nlpsol("ipopt_nlp", "ipopt", nlp, opts), keep


def _raise_if_aborted(oracle: _Oracle, status: str) -> None:
    """Re-raise what a user callback raised (casadi swallows it); Ctrl-C as IpoptInterrupted."""
    err = oracle.error
    if err is None and status == _INTERRUPT_STATUS:
        err = KeyboardInterrupt()  # raised in casadi-facing code outside the oracle's guard
    if err is None:
        return
    if isinstance(err, KeyboardInterrupt):
        raise IpoptInterrupted(oracle.best, oracle.nfev) from err
    if hasattr(err, "add_note"):
        err.add_note(f"(raised in a user callback; IPOPT aborted after {oracle.nfev} evaluations)")
    raise err


def _last(stats: dict, key: str) -> float:
    values = stats.get("iterations", {}).get(key, [])
    return float(values[-1]) if len(values) else float("nan")


def _run(oracle: _Oracle, x0: FloatArray, settings: _Settings) -> IpoptResult:
    """Solve and assemble the result; fun, constr and kkt_residual are evaluated at the final x."""
    _callback_types()  # import casadi before the clock starts
    t0 = time.perf_counter()
    solver, keep_alive = _build_solver(oracle, settings)
    box = oracle.box
    sol = solver(x0=x0, lbx=box.xl, ubx=box.xu, lbg=box.gl, ubg=box.gu)
    stats = solver.stats()
    del keep_alive
    _raise_if_aborted(oracle, stats["return_status"])
    x, lam_x, lam_g = _vec(sol["x"]), _vec(sol["lam_x"]), _vec(sol["lam_g"])
    f, grad, g, jac = (oracle.value(x, what) for what in _COMPONENTS)
    status = str(stats["return_status"])
    message = f"{status}: {_MESSAGES.get(status, 'see the IPOPT documentation')}"
    if oracle.n_eval_errors:
        message += f"; {oracle.n_eval_errors} recoverable evaluation errors, last: "
        message += repr(oracle.last_eval_error)
    return IpoptResult(
        x=x,
        fun=float(f),
        success=status in SUCCESS_STATUSES,
        status=status,
        message=message,
        nit=int(stats["iter_count"]),
        nfev=oracle.nfev,
        njev=oracle.njev,
        constraint_violation=box.violation(x, g),
        kkt_residual=float(np.max(np.abs(grad + jac.T @ lam_g + lam_x), initial=0.0)),
        inf_pr=_last(stats, "inf_pr"),
        inf_du=_last(stats, "inf_du"),
        multipliers=Multipliers(lam_g, lam_x),
        constr=g,
        wall_time_s=time.perf_counter() - t0,
        user_time_s=oracle.user_time,
        n_eval_errors=oracle.n_eval_errors,
        constr_names=oracle.names,
    )


def ipopt_minimize(
    fun: Callable[[FloatArray], float],
    grad: Callable[[FloatArray], ArrayLike],
    x0: ArrayLike,
    bounds: ArrayLike | None = None,
    constraints: Sequence[Constraint] = (),
    *,
    tol: float = 1e-8,
    max_iter: int = 500,
    acceptable_tol: float | None = None,
    print_level: int = 0,
    callback: Callable[[IpoptIterate], Any] | None = None,
    linear_solver: str = "mumps",
    feas_tol: float = 1e-6,
    recoverable_errors: tuple[type[BaseException], ...] = (),
    ipopt_options: dict[str, Any] | None = None,
) -> IpoptResult:
    """Minimise ``fun`` subject to ``bounds`` (n, 2) and ``constraints`` with IPOPT.

    Each user function runs at most once per visit of a point (one-entry cache); the
    constraint functions are called once at ``x0`` to learn their sizes. ``callback`` gets an
    :class:`IpoptIterate` per iteration and stops the solve by returning True. Exceptions of
    the ``recoverable_errors`` types make IPOPT shorten its step (counted in
    ``n_eval_errors``); any other exception aborts the solve and is re-raised, a
    KeyboardInterrupt as :class:`IpoptInterrupted` carrying the best point so far.
    ``feas_tol`` is the violation up to which a point counts as feasible for that best point.
    ``ipopt_options`` are extra IPOPT options (without the "ipopt." prefix).
    """
    x, xl, xu = _x_bounds(x0, bounds)
    oracle = _SplitOracle(fun, grad, constraints, x, xl, xu, feas_tol, tuple(recoverable_errors))
    settings = _Settings(
        tol, max_iter, acceptable_tol, print_level, callback, linear_solver, ipopt_options
    )
    return _run(oracle, x, settings)


def ipopt_minimize_joint(
    evaluate: Evaluate,
    x0: ArrayLike,
    bounds: ArrayLike | None,
    lb: ArrayLike,
    ub: ArrayLike,
    *,
    tol: float = 1e-8,
    max_iter: int = 500,
    acceptable_tol: float | None = None,
    print_level: int = 0,
    callback: Callable[[IpoptIterate], Any] | None = None,
    linear_solver: str = "mumps",
    feas_tol: float = 1e-6,
    recoverable_errors: tuple[type[BaseException], ...] = (),
    ipopt_options: dict[str, Any] | None = None,
) -> IpoptResult:
    """Minimise with one ``evaluate(x) -> (f, grad (n,), g (m,), jac (m, n))`` per point.

    ``lb``/``ub`` (shape (m,), one of them may be a scalar) bound g; m may be 0. ``evaluate``
    runs once per distinct x and ``nfev`` counts those runs. The keywords are as for
    :func:`ipopt_minimize`.
    """
    x, xl, xu = _x_bounds(x0, bounds)
    low, high = np.atleast_1d(np.asarray(lb, np.float64)), np.atleast_1d(np.asarray(ub, np.float64))
    try:
        low, high = (np.array(b) for b in np.broadcast_arrays(low, high))
    except ValueError:
        raise ValueError(f"lb/ub shapes {low.shape} and {high.shape} do not broadcast") from None
    if low.ndim != 1:
        raise ValueError(f"lb/ub must be 1-D, got shape {low.shape}")
    box = _Box(xl, xu, *_check_bounds(low, high, "constraint"))
    oracle = _JointOracle(evaluate, box, feas_tol, tuple(recoverable_errors))
    settings = _Settings(
        tol, max_iter, acceptable_tol, print_level, callback, linear_solver, ipopt_options
    )
    return _run(oracle, x, settings)
