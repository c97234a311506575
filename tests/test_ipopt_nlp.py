"""Tests of the IPOPT adapter (rollingknee.optim.ipopt_nlp): known optima, failures, Ctrl-C."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from rollingknee.optim.ipopt_nlp import (
    SUCCESS_STATUSES,
    Constraint,
    IpoptInterrupted,
    IpoptResult,
    ipopt_minimize,
    ipopt_minimize_joint,
)

HERE = Path(__file__).resolve().parent
HS_BOUNDS = np.tile([1.0, 5.0], (4, 1))
HS_X0 = np.array([1.0, 5.0, 5.0, 1.0])
HS_FSTAR = 17.0140173
HS_XSTAR = np.array([1.0, 4.7429994, 3.8211503, 1.3794082])


# --- problems ---------------------------------------------------------------------------------


def hs_f(x):
    return x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]


def hs_grad(x):
    s = x[0] + x[1] + x[2]
    return np.array([x[3] * (s + x[0]), x[0] * x[3], x[0] * x[3] + 1.0, x[0] * s])


def hs_g(x):
    return np.array([np.prod(x), x @ x])


def hs_jac(x):
    p = np.array([x[1] * x[2] * x[3], x[0] * x[2] * x[3], x[0] * x[1] * x[3], x[0] * x[1] * x[2]])
    return np.vstack([p, 2.0 * x])


def hs_violation(x):
    g = hs_g(x)
    return max(0.0, 1 - x.min(), x.max() - 5, 25 - g[0], abs(g[1] - 40))


HS_CONS = [
    Constraint(lambda x: hs_g(x)[:1], lambda x: hs_jac(x)[:1], 25.0, np.inf, names=("prod",)),
    Constraint(lambda x: hs_g(x)[1:], lambda x: hs_jac(x)[1:], 40.0, 40.0, names=("sumsq",)),
]


class Counted:
    """Joint HS071 evaluate recording every x it sees; optionally fails at call ``fail_at``."""

    def __init__(self, fail_at=None, exc=KeyboardInterrupt):
        self.xs, self.fail_at, self.exc = [], fail_at, exc

    def __call__(self, x):
        self.xs.append(x.copy())
        if len(self.xs) == self.fail_at:
            raise self.exc("user failure")
        return hs_f(x), hs_grad(x), hs_g(x), hs_jac(x)

    @property
    def distinct(self):
        return len({x.tobytes() for x in self.xs})


def solve_hs_joint(evaluate, **kw):
    return ipopt_minimize_joint(evaluate, HS_X0, HS_BOUNDS, [25.0, 40.0], [np.inf, 40.0], **kw)


def rosen(x):
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def rosen_grad(x):
    d = x[1:] - x[:-1] ** 2
    g = np.zeros_like(x)
    g[:-1] += -400.0 * x[:-1] * d - 2.0 * (1.0 - x[:-1])
    g[1:] += 200.0 * d
    return g


DISK = Constraint(lambda x: np.array([x @ x]), lambda x: 2.0 * x[None, :], -np.inf, 1.0)


def runs(keys):
    """Number of maximal runs of equal consecutive keys (visits of a point)."""
    return sum(1 for i, k in enumerate(keys) if i == 0 or k != keys[i - 1])


def check_kkt(res: IpoptResult, tol=1e-6):
    assert res.kkt_residual < tol
    assert res.constraint_violation < tol
    assert np.isfinite(res.inf_du) and np.isfinite(res.inf_pr)


# --- optimisation results ---------------------------------------------------------------------


def test_hs071_split():
    res = ipopt_minimize(hs_f, hs_grad, HS_X0, HS_BOUNDS, HS_CONS)
    assert res.success and res.status == "Solve_Succeeded"
    assert res.fun == pytest.approx(HS_FSTAR, abs=1e-6)
    np.testing.assert_allclose(res.x, HS_XSTAR, atol=1e-5)
    check_kkt(res)
    lam_g, lam_x = res.multipliers
    assert lam_g.shape == (2,) and lam_x.shape == (4,)
    assert lam_g[0] < 0 and lam_x[0] < 0  # active lower bounds have negative multipliers
    np.testing.assert_allclose(res.constr, hs_g(res.x))
    assert res.constr_names == ("prod", "sumsq")
    assert res.nit > 0 and res.wall_time_s > 0 and 0 < res.user_time_s < res.wall_time_s


def test_hs071_joint_matches_split():
    split = ipopt_minimize(hs_f, hs_grad, HS_X0, HS_BOUNDS, HS_CONS)
    joint = solve_hs_joint(Counted())
    assert joint.success and joint.fun == pytest.approx(HS_FSTAR, abs=1e-6)
    np.testing.assert_allclose(joint.x, split.x, atol=1e-9)
    assert joint.nit == split.nit


def test_rosenbrock_bounds_inactive():
    res = ipopt_minimize(rosen, rosen_grad, [-1.2, 1.0], [[-5, 5], [-5, 5]], max_iter=1000)
    assert res.success
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-5)
    assert res.fun < 1e-10


def test_rosenbrock_active_bound_multiplier_sign():
    # x1 <= 0.8 is active: x* = (0.8, 0.64), f* = 0.04, grad f = (-0.4, 0) so lam_x = (0.4, 0).
    res = ipopt_minimize(rosen, rosen_grad, [-1.2, 1.0], [[-5, 0.8], [-5, 5]], max_iter=1000)
    assert res.success
    np.testing.assert_allclose(res.x, [0.8, 0.64], atol=1e-6)
    assert res.fun == pytest.approx(0.04, abs=1e-7)
    np.testing.assert_allclose(res.multipliers.lam_x, [0.4, 0.0], atol=1e-5)
    check_kkt(res)


def test_rosenbrock_disk_inequality():
    # Known optimum of Rosenbrock on the unit disk (MATLAB fmincon example).
    res = ipopt_minimize(rosen, rosen_grad, [0.0, 0.0], None, [DISK])
    assert res.success
    np.testing.assert_allclose(res.x, [0.7864, 0.6177], atol=1e-4)
    assert res.fun == pytest.approx(0.045678, abs=1e-5)
    assert res.constr[0] == pytest.approx(1.0, abs=1e-7)
    assert res.multipliers.lam_g[0] > 0  # active upper bound
    check_kkt(res)


def test_scipy_constraint_accepted():
    optimize = pytest.importorskip("scipy.optimize")
    con = optimize.NonlinearConstraint(DISK.fun, -np.inf, 1.0, jac=DISK.jac)
    res = ipopt_minimize(rosen, rosen_grad, [0.0, 0.0], None, [Constraint.from_scipy(con)])
    np.testing.assert_allclose(res.x, [0.7864, 0.6177], atol=1e-4)
    with pytest.raises(TypeError, match="callable"):
        Constraint.from_scipy(optimize.NonlinearConstraint(DISK.fun, 0, 1))


def test_joint_without_constraints():
    def evaluate(x):
        return rosen(x), rosen_grad(x), np.empty(0), np.empty((0, 2))

    res = ipopt_minimize_joint(evaluate, [-1.2, 1.0], None, [], [], max_iter=1000)
    assert res.success and res.constr.shape == (0,) and res.multipliers.lam_g.shape == (0,)
    assert res.constr_names == ()
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-5)


def test_infeasible_is_not_success():
    # x1 + x2 >= 3 cannot hold inside the unit disk.
    line = Constraint(lambda x: np.array([x.sum()]), lambda x: np.ones((1, 2)), 3.0, np.inf)
    res = ipopt_minimize(rosen, rosen_grad, [0.0, 0.0], None, [DISK, line])
    assert not res.success
    assert res.status == "Infeasible_Problem_Detected"
    assert res.constraint_violation > 0.1


def test_iteration_limit():
    res = solve_hs_joint(Counted(), max_iter=3)
    assert not res.success
    assert res.status == "Maximum_Iterations_Exceeded" and res.nit == 3


def test_acceptable_level_is_distinguishable():
    res = solve_hs_joint(
        Counted(), tol=1e-30, acceptable_tol=1e-2, ipopt_options={"acceptable_iter": 2}
    )
    assert res.success and res.status == "Solved_To_Acceptable_Level"
    assert res.fun == pytest.approx(HS_FSTAR, abs=1e-2)


def test_callback_receives_iterates_and_can_stop():
    seen = []

    def callback(it):
        seen.append(it)
        return it.iteration == 3

    res = solve_hs_joint(Counted(), callback=callback)
    assert res.status == "User_Requested_Stop" and not res.success
    assert [it.iteration for it in seen] == [0, 1, 2, 3]
    assert seen[0].x.shape == (4,) and seen[0].g.shape == (2,)
    assert seen[-1].fun == pytest.approx(hs_f(seen[-1].x))


# --- evaluation cache and counting ------------------------------------------------------------


def test_joint_cache_one_evaluation_per_point():
    ev = Counted()
    res = solve_hs_joint(ev)
    assert res.success
    assert len(ev.xs) == ev.distinct == res.nfev == res.njev
    assert res.nfev <= res.nit + 3  # casadi asks for f twice per point; the cache absorbs it


def test_split_cache_calls_each_function_once_per_point():
    log = []

    def rec(name, func):
        return lambda x: (log.append((name, x.tobytes())), func(x))[1]

    con = Constraint(rec("g", hs_g), rec("jac", hs_jac), [25.0, 40.0], [np.inf, 40.0])
    res = ipopt_minimize(rec("f", hs_f), rec("grad", hs_grad), HS_X0, HS_BOUNDS, [con])
    assert res.success
    keys = [k for _, k in log]
    assert log[0] == ("g", HS_X0.tobytes())  # the probe of the constraints
    assert res.nfev == runs(keys) == len(set(keys))  # no point revisited in HS071
    for key in set(keys):
        names = [name for name, k in log if k == key]
        assert len(names) == len(set(names))  # each function at most once per point
    assert res.njev == len({k for name, k in log if name in ("grad", "jac")})


# --- interrupts and errors --------------------------------------------------------------------


def test_keyboard_interrupt_propagates_with_best_point():
    ev = Counted(fail_at=6)
    with pytest.raises(IpoptInterrupted) as info:
        solve_hs_joint(ev)
    exc = info.value
    assert isinstance(exc, KeyboardInterrupt) and exc.nfev == 6
    assert len(ev.xs) == 6  # nothing ran after the interrupt
    feasible = [x for x in ev.xs[:5] if hs_violation(x) <= 1e-6]
    best = exc.best
    assert best is not None and exc.best_x is best.x
    if feasible:
        assert best.violation <= 1e-6
        assert best.fun == pytest.approx(min(hs_f(x) for x in feasible))
    else:
        assert best.violation > 1e-6


def test_keyboard_interrupt_in_split_gradient():
    def grad(x):
        raise KeyboardInterrupt

    with pytest.raises(IpoptInterrupted) as info:
        ipopt_minimize(hs_f, grad, HS_X0, HS_BOUNDS, HS_CONS)
    assert info.value.best is not None  # f and g were evaluated before grad


def test_keyboard_interrupt_in_iteration_callback():
    def callback(it):
        if it.iteration == 2:
            raise KeyboardInterrupt

    with pytest.raises(IpoptInterrupted):
        solve_hs_joint(Counted(), callback=callback)


def test_error_in_iteration_callback_is_reraised():
    def callback(it):
        if it.iteration == 2:
            raise ZeroDivisionError("callback bug")

    with pytest.raises(ZeroDivisionError, match="callback bug"):
        solve_hs_joint(Counted(), callback=callback)


def test_real_sigint_interrupts_solve():
    def slow_rosen(x):
        time.sleep(0.002)
        return rosen(x), rosen_grad(x), np.empty(0), np.empty((0, x.size))

    # Python's own Ctrl-C handler, even if this process started with SIGINT ignored (as a
    # background job of a non-interactive shell does)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(IpoptInterrupted) as info:
            ipopt_minimize_joint(
                slow_rosen, np.full(40, -1.0), None, [], [], tol=1e-30, max_iter=100000
            )
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - t0 < 5.0
    assert info.value.best is not None and info.value.best.fun < rosen(np.full(40, -1.0))


@pytest.mark.parametrize("fail_at", [1, 4, 7])
def test_user_exception_reraised_not_success(fail_at):
    ev = Counted(fail_at=fail_at, exc=RuntimeError)
    with pytest.raises(RuntimeError, match="user failure"):
        solve_hs_joint(ev)
    assert len(ev.xs) == fail_at


def test_exception_in_line_search_trial_is_not_swallowed():
    # Plain casadi turns this into "Cutting back alpha" and may still report success.
    n_calls = [0]

    def fun(x):
        n_calls[0] += 1
        if n_calls[0] == 3:
            raise ValueError("trial point failure")
        return hs_f(x)

    with pytest.raises(ValueError, match="trial point failure"):
        ipopt_minimize(fun, hs_grad, HS_X0, HS_BOUNDS, HS_CONS)


def test_recoverable_error_shortens_step():
    ev = Counted(fail_at=3, exc=FloatingPointError)
    res = solve_hs_joint(ev, recoverable_errors=(FloatingPointError,))
    assert res.success and res.n_eval_errors == 1
    assert "FloatingPointError" in res.message
    assert res.fun == pytest.approx(HS_FSTAR, abs=1e-6)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (lambda x: (hs_f(x), hs_grad(x)[:3], hs_g(x), hs_jac(x)), r"\[grad\].*\(3,\).*\(4,\)"),
        (lambda x: (hs_f(x), hs_grad(x), hs_g(x), hs_jac(x).T), r"\[jac\].*\(4, 2\).*\(2, 4\)"),
        (lambda x: (np.array([hs_f(x)]), hs_grad(x), hs_g(x), hs_jac(x)), r"\[f\].*\(1,\)"),
        (lambda x: (hs_f(x), hs_grad(x), hs_g(x)), "4-tuple"),
        (lambda x: (None, hs_grad(x), hs_g(x), hs_jac(x)), "NoneType"),
        (lambda x: (hs_f(x), [1, [2, 3]], hs_g(x), hs_jac(x)), "ragged"),
    ],
)
def test_wrong_shapes_joint(bad, match):
    with pytest.raises((ValueError, TypeError), match=match):
        solve_hs_joint(bad)


def test_wrong_shapes_split():
    with pytest.raises(ValueError, match=r"grad returned shape \(5,\); expected shape \(4,\)"):
        ipopt_minimize(hs_f, lambda x: np.zeros(5), HS_X0, HS_BOUNDS, HS_CONS)
    bad_jac = Constraint(hs_g, lambda x: hs_jac(x)[:1], [25, 40], [np.inf, 40])
    with pytest.raises(ValueError, match=r"constraints\[0\]\.jac returned shape \(1, 4\)"):
        ipopt_minimize(hs_f, hs_grad, HS_X0, HS_BOUNDS, [bad_jac])
    bad_bounds = Constraint(hs_g, hs_jac, [25, 40, 1], np.inf)
    with pytest.raises(ValueError, match="broadcast"):
        ipopt_minimize(hs_f, hs_grad, HS_X0, HS_BOUNDS, [bad_bounds])
    bad_names = Constraint(hs_g, hs_jac, [25, 40], [np.inf, 40], names=("a",))
    with pytest.raises(ValueError, match="names has 1 entries, not 2"):
        ipopt_minimize(hs_f, hs_grad, HS_X0, HS_BOUNDS, [bad_names])


def test_invalid_inputs():
    with pytest.raises(ValueError, match=r"bounds must have shape \(4, 2\)"):
        ipopt_minimize(hs_f, hs_grad, HS_X0, HS_BOUNDS.T, HS_CONS)
    with pytest.raises(ValueError, match="invalid x bounds at index 1"):
        ipopt_minimize(hs_f, hs_grad, HS_X0, [[1, 5], [5, 1], [1, 5], [1, 5]], HS_CONS)
    with pytest.raises(ValueError, match="invalid constraint bounds"):
        ipopt_minimize_joint(Counted(), HS_X0, HS_BOUNDS, [25, 41], [np.inf, 40])


# --- casadi import ----------------------------------------------------------------------------


def run_python(code):
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=HERE, capture_output=True, text=True, check=False
    )
    return out.returncode, out.stdout + out.stderr


def test_casadi_imported_lazily():
    code, out = run_python(
        "import sys, rollingknee.optim.ipopt_nlp; print('casadi' in sys.modules)")
    assert code == 0 and out.strip() == "False"


def test_missing_casadi_gives_one_line_error():
    code, out = run_python(
        "import sys; sys.modules['casadi'] = None\n"
        "import rollingknee.optim.ipopt_nlp as ipopt_nlp\n"
        "try:\n"
        "    ipopt_nlp.ipopt_minimize(lambda x: 0.0, lambda x: 0 * x, [1.0])\n"
        "except ImportError as e:\n"
        "    print(repr(str(e)))\n"
    )
    assert code == 0
    message = eval(out.strip())
    assert "needs casadi" in message and "\n" not in message


def test_nan_gradient_is_not_success():
    def evaluate(x):
        return hs_f(x), hs_grad(x) * np.nan, hs_g(x), hs_jac(x)

    res = solve_hs_joint(evaluate)
    assert not res.success and res.status == "Invalid_Number_Detected"


def test_split_probe_at_interior_x0_is_reused():
    log = []

    def rec(func):
        return lambda x: (log.append(x.tobytes()), func(x))[1]

    x0 = np.array([0.1, 0.2])
    con = Constraint(rec(DISK.fun), rec(DISK.jac), -np.inf, 1.0)
    res = ipopt_minimize(rec(rosen), rec(rosen_grad), x0, None, [con])
    assert res.success
    assert log[:2] == [x0.tobytes()] * 2  # probe g(x0), then f(x0): IPOPT starts at x0 itself
    # IPOPT may come back to an earlier trial point (seen here once); a one-entry cache
    # evaluates it again and nfev counts that honestly.
    assert res.nfev == runs(log) >= len(set(log))


def test_callbacks_survive_garbage_collection():
    import gc

    def evaluate(x):
        gc.collect()  # casadi holds raw pointers: collected callbacks would fail here
        return hs_f(x), hs_grad(x), hs_g(x), hs_jac(x)

    res = solve_hs_joint(evaluate)
    assert res.success and res.fun == pytest.approx(HS_FSTAR, abs=1e-6)


def solve_on_bound(seen, **kw):
    """min x0 + (x1 - 0.5)^2 on [1, 2] x [-1, 1], undefined for x0 < 1: the optimum (1, 0.5)
    is on the bound, where the domain ends."""

    def fun(x):
        seen.append(x.copy())
        if x[0] < 1.0:
            raise FloatingPointError("outside the domain")
        return float(x[0] + (x[1] - 0.5) ** 2)

    def grad(x):
        return np.array([1.0, 2.0 * (x[1] - 0.5)])

    return ipopt_minimize(fun, grad, [1.5, 0.0], [[1.0, 2.0], [-1.0, 1.0]],
                          recoverable_errors=(FloatingPointError,), **kw)


def test_evaluations_stay_within_the_bounds():
    """The user functions only see points of the box, and so does the result (IPOPT's default
    bound relaxation, 1e-8, steps outside: the gait optimum has a parameter on its bound where
    the trajectory family's domain ends, and stalled on evaluation errors)."""
    seen = []
    res = solve_on_bound(seen)
    assert res.success and res.n_eval_errors == 0
    assert min(x[0] for x in seen) >= 1.0 and res.x[0] >= 1.0
    assert res.x == pytest.approx([1.0, 0.5], abs=1e-7)
    relaxed = []  # the same solve with IPOPT's default: it evaluates outside the box
    solve_on_bound(relaxed, ipopt_options={"bound_relax_factor": 1e-8})
    assert min(x[0] for x in relaxed) < 1.0


# --- the gait problem -------------------------------------------------------------------------


def test_ipopt_reaches_the_slsqp_optimum(rolling):
    """The IPOPT backend, default multistart, finds SLSQP's optimum at 0.5 m/s (to 0.1 %) with
    IPOPT's own success status and a verified KKT residual."""
    from rollingknee import GaitProblem, optimize_gait
    from rollingknee.optim.multistart import KKT_TOL

    problem = GaitProblem(rolling, 0.5)
    ref = optimize_gait(problem, optimizer="slsqp")
    res = optimize_gait(problem, optimizer="ipopt")
    assert ref.is_optimal()
    assert res.is_optimal(), res.message
    assert res.message.startswith(SUCCESS_STATUSES)
    assert res.kkt_residual is not None and res.kkt_residual <= KKT_TOL
    assert res.evaluation.criterion == pytest.approx(ref.evaluation.criterion, rel=1e-3)
