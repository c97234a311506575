"""Shared fixtures: HYDROïD parameters, the rolling / revolute bipeds, random single-support states.

The reference computations they rely on live in ``tests/reference.py``.
"""

from __future__ import annotations

# isort: off
import rollingknee  # noqa: F401  (before numpy: it pins the CPU kernels, rollingknee.cpu_kernels)

# isort: on
from types import SimpleNamespace

import numpy as np
import pytest
from reference import SWING, flat_stance_state, random_theta

from rollingknee.robot.biped import Biped
from rollingknee.robot.params import load_robot


# -- robots --------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def params():
    """HYDROïD, the packaged robot (r1 = r2 = 0.05 m)."""
    return load_robot()


@pytest.fixture(scope="session")
def rolling(params):
    """HYDROïD with rolling-contact knees."""
    return Biped.from_params(params, rolling=True)


@pytest.fixture(scope="session")
def revolute(params):
    """HYDROïD with revolute (hinge) knees."""
    return Biped.from_params(params, rolling=False)


@pytest.fixture(scope="session")
def rolling_asym(params):
    """Rolling knees with r1 != r2 (r2/r1 = 7/3), so that a swap of r1 and r2 shows."""
    return Biped.from_params(params.with_radii(0.03, 0.07), rolling=True)


@pytest.fixture(scope="session")
def limited(params):
    """HYDROïD with a knee torque limit (30 N·m) and a hip speed limit (6 rad/s): Ψ13-14
    non-empty."""
    import dataclasses

    knee = dataclasses.replace(params.knee, torque_limit_Nm=30.0)
    hip = dataclasses.replace(params.hip, speed_limit_radps=6.0)
    return Biped.from_params(dataclasses.replace(params, knee=knee, hip=hip))


@pytest.fixture(scope="session", params=["rolling", "rolling_asym", "revolute"])
def biped(request):
    """Each of the three model variants in turn."""
    return request.getfixturevalue(request.param)


# -- random states ---------------------------------------------------------------------------
@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def random_support_state():
    """draw(biped, rng, stance) -> (stance, theta, dtheta, ddtheta, q, v, a), single support."""

    def draw(biped: Biped, rng, stance: str | None = None):
        stance = stance or ("left", "right")[int(rng.integers(2))]
        theta = random_theta(rng, biped)
        dtheta = rng.uniform(-2.0, 2.0, 6)
        ddtheta = rng.uniform(-8.0, 8.0, 6)
        q, v, a = flat_stance_state(biped, stance, theta, dtheta, ddtheta)
        return SimpleNamespace(stance=stance, swing=SWING[stance], theta=theta, dtheta=dtheta,
                               ddtheta=ddtheta, q=q, v=v, a=a)

    return draw




# -- Ctrl-C during an optimization ---------------------------------------------------------------
@pytest.fixture
def ctrl_c_after(monkeypatch):
    """ctrl_c_after(n): the n-th gait evaluation from now on (``evaluate`` or
    ``evaluate_deferred``) raises KeyboardInterrupt."""
    from rollingknee.gait import GaitProblem

    def arm(n: int) -> None:
        calls = {"n": 0}
        evaluate, deferred = GaitProblem.evaluate, GaitProblem.evaluate_deferred

        def count() -> None:
            calls["n"] += 1
            if calls["n"] == n:
                raise KeyboardInterrupt

        def interrupting(self, params, n_samples=None, derivatives=False):
            count()
            return evaluate(self, params, n_samples, derivatives)

        def interrupting_deferred(self, params, n_samples=None):
            count()
            return deferred(self, params, n_samples)

        monkeypatch.setattr(GaitProblem, "evaluate", interrupting)
        monkeypatch.setattr(GaitProblem, "evaluate_deferred", interrupting_deferred)

    return arm


# -- one optimized gait, shared by the gait, gait-file and CLI tests ----------------------------
@pytest.fixture(scope="session")
def optimized(rolling):
    """An SLSQP-optimized gait of HYDROïD at 0.5 m/s (one start, ~3 s)."""
    from rollingknee.gait import GaitProblem
    from rollingknee.optim import optimize_gait

    return optimize_gait(GaitProblem(rolling, 0.5), starts=1)


@pytest.fixture(scope="session")
def gait_path(optimized, tmp_path_factory):
    """The optimized gait written as a gait file."""
    from rollingknee.gait.file import save_gait

    return save_gait(optimized, tmp_path_factory.mktemp("gait") / "gait.json")


@pytest.fixture(scope="session")
def small_gait_path(tmp_path_factory):
    """A small optimized gait (61 samples, one start: ~1.5 s) for the viewer tests."""
    from rollingknee.gait import GaitProblem
    from rollingknee.gait.file import save_gait
    from rollingknee.optim import optimize_gait

    biped = Biped.from_params(load_robot())
    result = optimize_gait(GaitProblem(biped, 0.5, n_samples=61), starts=1, progress=False)
    assert result.feasible
    return save_gait(result, tmp_path_factory.mktemp("small_gait") / "gait.json")
