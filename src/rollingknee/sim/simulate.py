"""Forward simulation of the walking biped: single support, touchdown events, plastic impacts.

Each step integrates the state y = (q, v) and four running losses with SciPy's ``solve_ivp``
(DOP853, dense output) until an event ends it:

- **touchdown**: the swing heel or toe reaches ``touchdown_tol_m`` below the ground; the instant
  it crossed z = 0 is then found on the dense output (Brent, 1e-12 s); the plastic impact of
  :mod:`rollingknee.dynamics.impact` gives v⁺ and the legs change roles (world frame kept);
- the stance contact fails (:data:`STOP_REASONS`): ``foot lifts`` (F1z = 0), ``foot slips``
  (|F1x| = μ F1z), ``foot tips over heel``/``toe`` (the ZMP reaches the sole's end);
- ``fell``: the hip below ``hip_min_fraction`` of the leg length, or a knee past its stop (flexion
  below −``knee_stop_tol_rad``);
- ``no touchdown`` within ``max_step_factor`` gait step durations.

A touchdown with the landing foot pitched more than ``landing_pitch_tol_rad`` is a scuff of heel
or toe, not the flat landing the impact model describes: it ends the run (``foot scuffs``).  An
impact that would not lift the rear foot ends the run (``double support``, not modelled); so
do an impact that would pull the landing foot down (``landing foot bounces``) or whose impulse
leaves the friction cone (``foot slips``).  Every event time is a root of its own condition, so
the state at the reported time satisfies it with equality.

Losses are integrated with the state (quadratures, same accuracy): eq. 15's Σ kJ Γ², Σ cs |θ̇|,
Σ fv θ̇² on the plant's joint torques Γ and speeds, and the positive motor work Σ max(Γm θ̇, 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..blas import single_thread
from ..dynamics.impact import ImpactResult, plastic_impact
from ..errors import ParameterError
from ..gait.file import GaitFile, as_gait
from ..lazy import lazy_attr
from ..robot.layout import other_side
from .contact import ContactModel
from .controller import Controller, RobotState
from .friction import SIGN_SMOOTHING_RADPS, JointFriction
from .plant import Plant, Push, scaled_mass_biped
from .reference import GaitReference

if TYPE_CHECKING:  # the real names for the type checker; at run time, on first use
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq
else:
    solve_ivp = lazy_attr("scipy.integrate", "solve_ivp")
    brentq = lazy_attr("scipy.optimize", "brentq")

__all__ = ["CONTROLLERS", "STOP_REASONS", "SimOptions", "Simulation", "StepRecord",
           "make_controller", "simulate"]

#: Why a simulation can end before its last step.
STOP_REASONS = ("foot lifts", "foot slips", "foot tips over heel", "foot tips over toe", "fell",
                "foot scuffs", "double support", "landing foot bounces", "no touchdown",
                "integration failed", "interrupted")
CONTROLLERS = ("tracking", "replay")
_LOSSES = ("joule_J", "dry_friction_J", "viscous_J", "positive_motor_work_J")


@dataclass(frozen=True)
class SimOptions:
    """Integration and stopping settings (SI units)."""

    rtol: float = 1e-8
    atol: float = 1e-9
    sample_rate_hz: float = 250.0  #: output samples per second (plus every event)
    sign_smoothing_radps: float = SIGN_SMOOTHING_RADPS
    touchdown_tol_m: float = 1e-6
    hip_min_fraction: float = 0.5
    knee_stop_tol_rad: float = 1e-3
    landing_pitch_tol_rad: float = 0.02  #: a touchdown pitched more is a scuff, not a landing
    max_step_factor: float = 3.0
    check_contact: bool = True  #: False: the foot holds whatever the ground reaction (tests)
    touchdown: bool = True  #: False: no touchdown events (tests: free fall about the foot)
    joint_friction: bool = True  #: False: no Fv, Cs in the plant (tests: energy conservation)

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "sample_rate_hz", "sign_smoothing_radps",
                     "touchdown_tol_m", "hip_min_fraction", "knee_stop_tol_rad",
                     "landing_pitch_tol_rad", "max_step_factor"):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
                raise ParameterError(name, x, "a number > 0")


@dataclass(frozen=True)
class StepRecord:
    """One step as simulated: from a touchdown (or the start) to the next one (or the stop)."""

    index: int
    stance: str
    t_start_s: float
    t_end_s: float
    stance_sole_x_m: float
    losses_J: dict[str, float]  #: the four integrals of :data:`_LOSSES` over the step [J]
    landing_sole_x_m: float | None = None  #: None if the step did not end in a touchdown
    impact: ImpactResult | None = None

    @property
    def length_m(self) -> float | None:
        """Sole-to-sole distance of a completed step [m]."""
        if self.landing_sole_x_m is None:
            return None
        return self.landing_sole_x_m - self.stance_sole_x_m


@dataclass
class Simulation:
    """A simulation's samples, events, outcome and energy (see :mod:`.file` for the file)."""

    reference: GaitReference
    controller: Controller
    plant: Plant
    options: SimOptions
    settings: dict[str, Any]  #: the perturbations and μ, as asked
    samples: dict[str, list] = field(default_factory=dict)
    steps: list[StepRecord] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    reason: str = ""
    stop_time_s: float = 0.0
    detail: str = ""
    interrupted: bool = False
    wall_time_s: float = 0.0
    warnings: list[str] = field(default_factory=list)

    @property
    def completed_steps(self) -> int:
        return sum(s.landing_sole_x_m is not None for s in self.steps)

    @property
    def walked(self) -> bool:
        return self.reason.startswith("walked")

    def array(self, key: str) -> np.ndarray:
        return np.asarray(self.samples[key], dtype=float)

    def energy(self) -> dict[str, Any]:
        """Eq. 15 on the simulated torques and speeds over the completed steps, per metre."""
        done = [s for s in self.steps if s.length_m is not None]
        lengths = {s.index: float(s.length_m or 0.0) for s in done}
        dist = sum(lengths.values())
        tot = {k: sum(s.losses_J[k] for s in done) for k in _LOSSES}
        loss = _eq15_loss(tot)
        per_m = (lambda x: x / dist) if dist > 0 else (lambda x: None)
        g = self.reference.gait.doc
        return {
            "completed_steps": len(done),
            "distance_m": dist,
            "losses_J": tot,
            "criterion": None if dist <= 0 else 2.0 * loss / dist,
            "energy_per_meter": per_m(loss),
            "positive_motor_work_per_meter": per_m(tot["positive_motor_work_J"]),
            "gait_criterion": g.get("criterion"),
            "gait_energy_per_meter": g.get("energy_per_meter"),
            "per_step": [{"step": s.index, "length_m": lengths[s.index],
                          "duration_s": s.t_end_s - s.t_start_s,
                          "criterion": 2.0 * _eq15_loss(s.losses_J) / lengths[s.index]}
                         for s in done],
        }


def _eq15_loss(losses: dict[str, float]) -> float:
    """Eq. 15's integrand integrated [J]: Joule, dry and viscous losses (not the motor work)."""
    return losses["joule_J"] + losses["dry_friction_J"] + losses["viscous_J"]


def make_controller(name: str, reference: GaitReference, model: ContactModel,
                    friction: JointFriction, gains=None) -> Controller:
    """The controller called ``name`` (:data:`CONTROLLERS`)."""
    from .replay import Replay
    from .tracking import DEFAULT_GAINS, Tracking

    if name == "tracking":
        limits = reference.biped.params.limits()[0]
        return Tracking(reference, model, friction, gains or DEFAULT_GAINS, limits)
    if name == "replay":
        return Replay(reference, friction)
    raise ParameterError("--controller", name, " or ".join(CONTROLLERS))


def _check_fraction(name: str, x: float, lo: float, hi: float) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (lo <= x < hi):
        raise ParameterError(name, x, f"a number in [{lo:g}, {hi:g})")
    return float(x)


def simulate(gait: GaitFile | str, steps: int = 10, controller: str | Controller = "tracking",
             *, perturb_velocity: float = 0.0, mass_error: float = 0.0, push: Push | None = None,
             mu: float | None = None, gains=None, options: SimOptions | None = None,
             initial_state: tuple[np.ndarray, np.ndarray] | None = None,
             progress: bool = False) -> Simulation:
    """Simulate ``steps`` steps of the gait from its own initial state (or ``initial_state``
    = (q, v), the gait's stance foot on the ground), velocity scaled by 1 + ``perturb_velocity``,
    the plant's masses off by ``mass_error``, μ = ``mu`` (default the robot file's).  Ctrl-C
    ends it early, marked interrupted."""
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 10000:
        raise ParameterError("--steps", steps, "an integer in [1, 10000]")
    _check_fraction("--perturb-velocity", perturb_velocity, 0.0, 1.0)
    _check_fraction("--mass-error", mass_error, 0.0, 1.0)
    g = as_gait(gait, "simulate")
    ref = GaitReference.from_gait(g)
    if mu is None:
        mu = ref.biped.params.friction_coefficient
    if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not (0 < mu <= 10):
        raise ParameterError("--mu", mu, "a friction coefficient in (0, 10]")
    opts = options or SimOptions()
    plant, ctrl = _plant_and_controller(ref, opts, mass_error, push, controller, gains)
    settings = {"steps": steps, "perturb_velocity": float(perturb_velocity),
                "mass_error": float(mass_error), "friction_coefficient": float(mu),
                "push": None if push is None else push.to_dict()}
    sim = Simulation(reference=ref, controller=ctrl, plant=plant, options=opts,
                     settings=settings)
    if not g.doc.get("optimal", False) or g.doc.get("interrupted", False):
        sim.warnings.append(f"{g.path}: the gait is not a verified optimum "
                            f"(optimal={g.doc.get('optimal')}, "
                            f"interrupted={g.doc.get('interrupted')})")
    q0, v0 = (g.samples["q"][0], g.samples["v"][0]) if initial_state is None else initial_state
    q0 = np.array(q0, dtype=float)
    v0 = np.array(v0, dtype=float) * (1.0 + perturb_velocity)
    if q0.shape != (9,) or v0.shape != (9,) or not np.all(np.isfinite(np.r_[q0, v0])):
        raise ParameterError("initial_state", (q0.shape, v0.shape), "(q, v), 9 finite numbers each")
    with single_thread():
        _run(sim, float(mu), q0, v0, steps, progress)
    return sim


def _plant_and_controller(ref: GaitReference, opts: SimOptions, mass_error: float,
                          push: Push | None, controller: str | Controller, gains
                          ) -> tuple[Plant, Controller]:
    """The simulated robot (its masses off by ``mass_error``) and the controller, which keeps
    the gait's own model; both feel the gait's joint friction (none if ``opts`` says so)."""
    _, cs, fv = ref.problem.loss_coefficients
    if not opts.joint_friction:
        cs, fv = np.zeros(6), np.zeros(6)
    friction = JointFriction(fv=fv, cs=cs, smoothing_radps=opts.sign_smoothing_radps)
    nominal = ContactModel(ref.biped)
    plant_biped = scaled_mass_biped(ref.biped, mass_error)
    plant_model = nominal if plant_biped is ref.biped else ContactModel(plant_biped)
    ctrl = controller if isinstance(controller, Controller) else make_controller(
        controller, ref, nominal, friction, gains)
    return Plant(plant_model, friction, push), ctrl


def _run(sim: Simulation, mu: float, q0: np.ndarray, v0: np.ndarray, steps: int,
         progress: bool) -> None:
    """The step loop with its progress bar; Ctrl-C keeps what was simulated."""
    import time

    t0 = time.perf_counter()
    runner = _Runner(sim, mu)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=steps, desc="simulate", unit="step", leave=False, dynamic_ncols=True)
    try:
        runner.run(q0, v0, sim.reference.problem.stance, steps, bar)
    except KeyboardInterrupt:
        sim.interrupted = True
        sim.reason, sim.stop_time_s = "interrupted", runner.t_reached
        sim.detail = f"interrupted at t = {runner.t_reached:.4f} s"
    finally:
        if bar is not None:
            bar.close()
    sim.wall_time_s = time.perf_counter() - t0


class _Runner:
    """The step loop of :func:`simulate` (state between steps, samples, events)."""

    def __init__(self, sim: Simulation, mu: float) -> None:
        self.sim, self.mu = sim, mu
        self.ref, self.plant, self.ctrl = sim.reference, sim.plant, sim.controller
        self.biped = self.plant.biped
        self.t_reached = 0.0
        for key in ("t", "step", "q", "v", "a", "torque", "motor_torque", "grf", "zmp_x",
                    "phase_s", "theta_ref"):
            sim.samples[key] = []
        leg = self.biped.params.leg_length_m
        self.hip_min_m = sim.options.hip_min_fraction * leg

    # -- the state's derivatives -------------------------------------------------------------
    def _robot_state(self, t, y, stance, t_start, sole_x) -> RobotState:
        return RobotState(t=t, step_start_s=t_start, q=y[:9], v=y[9:18], stance=stance,
                          actuated=self.biped.actuated_index(stance), sole_x_m=sole_x)

    def _respond(self, state: RobotState):
        gamma_m = self.ctrl(state)
        return gamma_m, self.plant.response(state.t, state.q, state.v, state.stance,
                                            state.actuated, gamma_m)

    def run(self, q, v, stance, steps, bar) -> None:
        sim = self.sim
        t = 0.0
        for k in range(steps):
            sole_x = float(self.plant.model.terms(q, v, stance).frame_pose[0])
            end = self._step(k, t, q, v, stance, sole_x)
            if bar is not None:
                bar.update(1)
            if end is None:  # stopped
                return
            t, q, v = end
            stance = other_side(stance)
        sim.reason, sim.stop_time_s = f"walked {steps} steps", t
        sim.detail = sim.reason

    def _step(self, k, t0, q0, v0, stance, sole_x):
        opts, ref = self.sim.options, self.ref
        kj = ref.problem.loss_coefficients[0]
        fr = self.plant.friction
        memo: dict[str, Any] = {"key": None}

        def respond(t, y):
            key = (t, y[:18].tobytes())
            if memo["key"] != key:
                st = self._robot_state(t, y, stance, t0, sole_x)
                memo["key"], memo["value"] = key, (st, *self._respond(st))
            return memo["value"]

        def rhs(t, y):
            st, gamma_m, resp = respond(t, y)
            w = st.theta_dot
            losses = [kj @ resp.torque**2, fr.cs @ np.abs(w), fr.fv @ w**2,
                      float(np.maximum(gamma_m * w, 0.0).sum())]
            return np.concatenate([y[9:18], resp.a, losses])

        events, names = self._events(stance, respond, opts)
        y0 = np.concatenate([q0, v0, np.zeros(len(_LOSSES))])
        # an event only sees sign changes: a condition already violated at the start is a stop
        broken = [n for fn, n in zip(events, names) if fn(t0, y0) < 0 and n in _REASONS]
        if broken:
            reason, detail = _REASONS[broken[0]]
            return self._stop(k, stance, t0, sole_x, _Constant(y0), t0, reason,
                              detail + " at the start of the step")
        t_max = t0 + opts.max_step_factor * ref.duration_s
        sol = solve_ivp(rhs, (t0, t_max), y0, method="DOP853", rtol=opts.rtol,
                        atol=opts.atol, events=events or None, dense_output=True)
        self.t_reached = float(sol.t[-1])
        if sol.status == -1:
            return self._stop(k, stance, t0, sole_x, sol, float(sol.t[-1]), "integration failed",
                              sol.message)
        fired = [(float(te[0]), i) for i, te in enumerate(sol.t_events or []) if len(te)]
        if not fired:
            return self._stop(k, stance, t0, sole_x, sol, t_max, "no touchdown",
                              f"no touchdown within {opts.max_step_factor:g} step durations")
        t_ev, i = min(fired)
        name = names[i]
        if not name.startswith("touchdown"):
            reason, detail = _REASONS[name]
            return self._stop(k, stance, t0, sole_x, sol, t_ev, reason, detail)
        return self._touchdown(k, stance, t0, sole_x, sol, t_ev, name)

    def _events(self, stance, respond, opts: SimOptions):
        swing = other_side(stance)
        frames = (f"{swing}_heel", f"{swing}_toe")
        model, mu, f = self.plant.model, self.mu, self.biped.params.foot
        tol = opts.touchdown_tol_m
        conds: dict[str, Any] = {}
        if opts.touchdown:
            conds["touchdown heel"] = lambda t, y: model.frame_heights(y[:9], frames[:1])[0] + tol
            conds["touchdown toe"] = lambda t, y: model.frame_heights(y[:9], frames[1:])[0] + tol
        idx = self.biped.actuated_index(stance)
        knee_tol = opts.knee_stop_tol_rad
        conds["hip low"] = lambda t, y: y[1] - self.hip_min_m
        conds["stance knee"] = lambda t, y: y[idx[1]] + knee_tol
        conds["swing knee"] = lambda t, y: y[idx[4]] + knee_tol
        if opts.check_contact:
            def grf(t, y):
                return respond(t, y)[2].grf

            conds["lift"] = lambda t, y: grf(t, y)[1]
            conds["slip"] = lambda t, y: mu * grf(t, y)[1] - abs(grf(t, y)[0])
            conds["heel"] = lambda t, y: f.heel_m * grf(t, y)[1] - grf(t, y)[2]
            conds["toe"] = lambda t, y: f.toe_m * grf(t, y)[1] + grf(t, y)[2]
        events = []
        for fn in conds.values():
            fn.terminal, fn.direction = True, -1  # type: ignore[attr-defined]
            events.append(fn)
        return events, list(conds)

    # -- ends of a step ----------------------------------------------------------------------
    def _record(self, k, stance, t0, sole_x, sol, t_end) -> np.ndarray:
        """Samples of the step on the output grid up to ``t_end``; returns y(t_end)."""
        rate = self.sim.options.sample_rate_hz
        first = math.floor(t0 * rate) + 1
        grid = np.arange(first, math.ceil(t_end * rate)) / rate
        times = np.concatenate([[t0], grid[(grid > t0) & (grid < t_end)], [t_end]])
        for t in times:
            self._sample(k, stance, t0, sole_x, float(t), sol.sol(t))
        return sol.sol(t_end)

    def _sample(self, k, stance, t0, sole_x, t, y) -> None:
        s = self.sim.samples
        st = self._robot_state(t, y, stance, t0, sole_x)
        gamma_m, resp = self._respond(st)
        tau = self.ref.phase(st.hip_progress_m)
        phys = st.actuated - 3  # paper order -> the joints' fixed (configuration) order
        for key, val in (("torque", resp.torque), ("motor_torque", gamma_m),
                         ("theta_ref", self.ref.theta(tau)[0])):
            row = np.empty(6)
            row[phys] = val
            s[key].append(row.tolist())
        s["t"].append(t)
        s["step"].append(k)
        s["q"].append(y[:9].tolist())
        s["v"].append(y[9:18].tolist())
        s["a"].append(resp.a.tolist())
        s["grf"].append(resp.grf.tolist())
        s["zmp_x"].append(sole_x - resp.grf[2] / resp.grf[1] if resp.grf[1] != 0 else None)
        s["phase_s"].append(tau)

    def _losses(self, y) -> dict[str, float]:
        return dict(zip(_LOSSES, (float(x) for x in y[18:])))

    def _stop(self, k, stance, t0, sole_x, sol, t_end, reason, detail):
        y = self._record(k, stance, t0, sole_x, sol, t_end)
        self.sim.steps.append(StepRecord(k, stance, t0, t_end, sole_x, self._losses(y)))
        self._mark_stop(k, t_end, reason, detail)
        return None

    def _mark_stop(self, k: int, t: float, reason: str, detail: str) -> None:
        """The run ends at ``t`` in step ``k``: the outcome and the stop event."""
        self.sim.reason, self.sim.stop_time_s, self.sim.detail = reason, t, detail
        self.sim.events.append({"type": "stop", "t": t, "step": k, "reason": reason,
                                "detail": detail})
        self.t_reached = t

    def _touchdown(self, k, stance, t0, sole_x, sol, t_ev, name):
        swing = other_side(stance)
        frame = f"{swing}_{name.split()[1]}"
        model = self.plant.model

        def height(t):
            return float(model.frame_heights(sol.sol(t)[:9], (frame,))[0])

        # the last accepted instant with the corner above the ground, then the crossing of 0
        above = next((float(t) for t in reversed(sol.t[:-1]) if height(float(t)) > 0.0), None)
        t_hit = t_ev if above is None else brentq(height, above, t_ev, xtol=1e-12)
        y = self._record(k, stance, t0, sole_x, sol, t_hit)
        q, v = y[:9], y[9:18]
        impact = plastic_impact(self.biped, q, v, landing_side=swing)
        heights = model.frame_heights(q, (f"{swing}_heel", f"{swing}_toe"))
        landing = model.terms(q, v, swing).frame_pose
        self.sim.steps.append(StepRecord(k, stance, t0, t_hit, sole_x, self._losses(y),
                                         landing_sole_x_m=float(landing[0]), impact=impact))
        self.sim.events.append({
            "type": "touchdown", "t": t_hit, "step": k, "first_contact": frame,
            "landing_side": swing, "landing_sole_x_m": float(landing[0]),
            "landing_foot_pitch_rad": float(landing[2]),
            "landing_heel_toe_z_m": heights.tolist(),
            "contact_drift_m": float(np.hypot(*(
                model.terms(q, v, stance).frame_pose[:2] - [sole_x, 0.0]))),
            "q": q.tolist(), "v_minus": v.tolist(), "v_plus": impact.v_plus.tolist(),
            "impulse": impact.impulse.tolist(),
            "lift_off_velocity_mps": impact.lift_off_velocity_mps,
        })
        self.t_reached = t_hit
        why = self._landing_failure(impact, float(landing[2]), name, t_hit - t0)
        if why:
            self._mark_stop(k, t_hit, *why)
            return None
        # the first sample of the next step is the post-impact state
        return t_hit, q.copy(), impact.v_plus.copy()

    def _landing_failure(self, impact: ImpactResult, pitch: float, name: str,
                         into_step_s: float) -> tuple[str, str] | None:
        """(reason, detail) if this touchdown cannot be the flat landing of the model."""
        ix, iz, _ = impact.impulse
        if abs(pitch) > self.sim.options.landing_pitch_tol_rad:
            return ("foot scuffs", f"the swing {name.split()[1]} hit the ground with the foot "
                                   f"pitched {pitch:.3g} rad, {into_step_s:.4f} s into the step "
                                   "(the flat-foot impact does not apply)")
        if iz < 0:
            return "landing foot bounces", f"normal impulse {iz:.4g} N·s < 0"
        if abs(ix) > self.mu * iz:
            return "foot slips", (f"impact impulse |I_x| = {abs(ix):.4g} > μ I_z = "
                                  f"{self.mu * iz:.4g} N·s")
        if not impact.lifts_off:
            return "double support", ("the rear foot would not lift off "
                                      f"(vz {impact.lift_off_velocity_mps:.3g} m/s)")
        return None


class _Constant:
    """A stand-in for solve_ivp's solution when a step ends where it begins."""

    def __init__(self, y: np.ndarray) -> None:
        self.t = np.array([0.0])
        self._y = y

    def sol(self, t: float) -> np.ndarray:
        return self._y


_REASONS = {
    "hip low": ("fell", "the hip fell below its minimum height"),
    "stance knee": ("fell", "the stance knee hyper-extended past its stop"),
    "swing knee": ("fell", "the swing knee hyper-extended past its stop"),
    "lift": ("foot lifts", "the normal ground force F1z reached 0"),
    "slip": ("foot slips", "|F1x| reached μ F1z"),
    "heel": ("foot tips over heel", "the ZMP reached the heel"),
    "toe": ("foot tips over toe", "the ZMP reached the toe"),
}
