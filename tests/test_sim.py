"""Forward simulation: contact dynamics against a second formulation, energy, tracking, stops."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from reference import sole_jacobian
from scipy.interpolate import BPoly

from rollingknee.dynamics.support import single_support
from rollingknee.errors import ParameterError
from rollingknee.gait.file import load_gait
from rollingknee.sim import (
    ContactModel,
    Controller,
    GaitReference,
    SimOptions,
    parse_push,
    scaled_mass_biped,
    simulate,
    solve_constrained,
)
from rollingknee.sim.file import JOINT_NAMES, load_simulation, save_simulation
from rollingknee.sim.reference import QuinticHermite


# -- the contact terms and the constrained dynamics ------------------------------------------------
def test_drift_term_is_the_derivative_of_the_contact_velocity(biped, rng, random_support_state):
    """J̇_c v from the classical acceleration = d/dt (J_c(q) v) at fixed v (central FD)."""
    model = ContactModel(biped)
    for _ in range(5):
        s = random_support_state(biped, rng)
        h = 1e-6
        Jp = model.terms(s.q + h * s.v, s.v, s.stance).J
        Jm = model.terms(s.q - h * s.v, s.v, s.stance).J
        fd = (Jp - Jm) @ s.v / (2 * h)
        np.testing.assert_allclose(model.terms(s.q, s.v, s.stance).Jdot_v, fd, atol=1e-6)


def test_forward_dynamics_agrees_with_inverse_dynamics(biped, rng, random_support_state):
    """The KKT solution (a, λ) for random torques: RNEA(q, v, a) = Sᵀ Γ + J_cᵀ λ, the contact
    holds (J_c a + J̇_c v = 0), and the package's closed-form inverse dynamics of that motion
    gives back the same Γ and ground wrench."""
    model = ContactModel(biped)
    data = biped.model.createData()
    for _ in range(5):
        s = random_support_state(biped, rng)
        idx = biped.actuated_index(s.stance)
        gamma = rng.uniform(-30, 30, 6)
        force = np.zeros(9)
        force[idx] = gamma
        terms = model.terms(s.q, s.v, s.stance)
        a, lam = solve_constrained(terms, force)
        rnea = pin.rnea(biped.model, data, s.q, s.v, a)
        np.testing.assert_allclose(rnea, force + terms.J.T @ lam, atol=1e-8)
        np.testing.assert_allclose(terms.J @ a + terms.Jdot_v, 0.0, atol=1e-9)
        dyn = single_support(biped, s.stance, s.q[None], s.v[None], a[None])
        np.testing.assert_allclose(dyn.torque[0], gamma, atol=1e-7)
        np.testing.assert_allclose(dyn.grf[0], lam, atol=1e-7)


def test_quintic_hermite_is_scipys_interpolant(rng):
    x = np.sort(rng.uniform(0, 1, 12))
    y, dy, ddy = (rng.normal(size=(12, 3)) for _ in range(3))
    mine = QuinticHermite(x, y, dy, ddy)
    ref = BPoly.from_derivatives(x, np.stack([y, dy, ddy], axis=1), extrapolate=True)
    for t in np.concatenate([rng.uniform(-0.1, 1.1, 30), x]):
        val, d1, d2 = mine(float(t))
        np.testing.assert_allclose(val, ref(t), atol=1e-9)
        np.testing.assert_allclose(d1, ref(t, 1), atol=1e-7)
        np.testing.assert_allclose(d2, ref(t, 2), atol=1e-5)


def test_reference_is_the_gaits_motion(gait_path, rng):
    ref = GaitReference.from_gait(gait_path)
    taus = rng.uniform(0, ref.duration_s, 15)
    m = ref.problem.family.motion(ref.problem, ref.params, np.sort(taus) / ref.duration_s)
    for k, tau in enumerate(np.sort(taus)):
        th, dth, ddth = ref.theta(float(tau))
        np.testing.assert_allclose(th, m.theta[k], atol=1e-11)
        np.testing.assert_allclose(dth, m.theta_dot[k], atol=1e-9)
        np.testing.assert_allclose(ddth, m.theta_ddot[k], atol=1e-6)
    # the phase inverts the hip's progress
    for tau in taus:
        x = float(ref._hip_x(float(tau))[0][0])
        assert ref.phase(x) == pytest.approx(tau, abs=1e-9)


# -- physics of the simulation ------------------------------------------------------------
class _Zero(Controller):
    name = "zero"

    def __call__(self, state):
        return np.zeros(6)

    def to_dict(self):
        return {"name": self.name}


def test_no_torque_no_friction_conserves_energy(gait_path):
    """Falling about the held stance foot with no motor torque and no friction: kinetic +
    potential energy constant to 1e-6 relative (the integrator and the contact are right)."""
    opts = SimOptions(check_contact=False, touchdown=False, joint_friction=False,
                      knee_stop_tol_rad=10.0, hip_min_fraction=0.01, max_step_factor=0.6)
    sim = simulate(gait_path, steps=1, controller=_Zero(), options=opts)
    biped = sim.plant.biped
    q, v = sim.array("q"), sim.array("v")
    energy = np.array([sum(biped.energy(qi, vi)) for qi, vi in zip(q, v)])
    kinetic = np.array([biped.energy(qi, vi)[0] for qi, vi in zip(q, v)])
    assert kinetic.max() - kinetic.min() > 1.0  # it really moved [J]
    assert np.ptp(energy) / np.abs(energy).max() < 1e-6


@pytest.fixture(scope="module")
def tracked(gait_path):
    return simulate(gait_path, steps=10)


def test_tracking_walks_the_gait(tracked, gait_path):
    """Unperturbed: 10 steps, the gait's joint angles within 1e-4 rad at every sample, its
    criterion (eq. 15 on the simulated Γ and θ̇) within 0.5 %, and its impact."""
    sim, gait = tracked, load_gait(gait_path)
    assert sim.walked and sim.completed_steps == 10, sim.detail
    ref = sim.reference
    starts = {s.index: s.t_start_s for s in sim.steps}
    q, t, step = sim.array("q"), sim.array("t"), sim.array("step").astype(int)
    stances = {s.index: s.stance for s in sim.steps}
    for i in range(0, len(t), 7):
        idx = sim.plant.biped.actuated_index(stances[step[i]])
        th = ref.theta(t[i] - starts[step[i]])[0]
        assert np.abs(q[i, idx] - th).max() < 1e-4
    e = sim.energy()
    assert e["criterion"] == pytest.approx(gait["criterion"], rel=5e-3)
    first = sim.events[0]
    assert first["type"] == "touchdown"
    np.testing.assert_allclose(first["impulse"], gait.impact["impulse"], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(first["v_plus"], gait.impact["v_plus"], rtol=1e-6, atol=1e-8)
    assert first["t"] == pytest.approx(gait["step_duration"], abs=1e-7)


def _start_errors(sim):
    """Largest |θ − θ_g(0)| and |θ̇ − θ̇_g(0)| at each step start (paper order) [rad, rad/s]."""
    th0, dth0, _ = sim.reference.theta(0.0)
    out = []
    t, step = sim.array("t"), sim.array("step").astype(int)
    q, v = sim.array("q"), sim.array("v")
    for s in sim.steps:
        i = int(np.flatnonzero(step == s.index)[0])
        idx = sim.plant.biped.actuated_index(s.stance)
        assert t[i] == s.t_start_s
        out.append(max(np.abs(q[i, idx] - th0).max(), np.abs(v[i, idx] - dth0).max()))
    return np.array(out)


def test_tracking_returns_to_the_gait_after_a_velocity_error(gait_path):
    sim = simulate(gait_path, steps=10, perturb_velocity=0.1)
    assert sim.walked, sim.detail
    err = _start_errors(sim)
    assert err[-1] < 0.1 * err[0]


def _reason_holds(sim) -> None:
    """The reported stop reason is true of the state at the stop time."""
    reason = sim.reason
    last = sim.events[-1]
    assert last["type"] == "stop" and last["t"] == sim.stop_time_s
    grf, q = sim.array("grf")[-1], sim.array("q")[-1]
    mu = sim.settings["friction_coefficient"]
    foot = sim.plant.biped.params.foot
    touch = [e for e in sim.events if e["type"] == "touchdown"]
    if reason == "foot slips" and not (touch and touch[-1]["t"] == sim.stop_time_s):
        assert abs(grf[0]) >= mu * grf[1] - 1e-6
    elif reason == "foot lifts":
        assert grf[1] <= 1e-6
    elif reason == "foot tips over heel":
        assert grf[2] >= foot.heel_m * grf[1] - 1e-6
    elif reason == "foot tips over toe":
        assert -grf[2] >= foot.toe_m * grf[1] - 1e-6
    elif reason == "landing foot bounces":
        assert touch[-1]["impulse"][1] < 0
    elif reason == "double support":
        assert touch[-1]["lift_off_velocity_mps"] < 0
    elif reason == "foot scuffs":
        assert abs(touch[-1]["landing_foot_pitch_rad"]) > sim.options.landing_pitch_tol_rad
    elif reason == "fell":
        stance = sim.steps[-1].stance
        idx = sim.plant.biped.actuated_index(stance)
        tol = sim.options.knee_stop_tol_rad
        hip_min = sim.options.hip_min_fraction * sim.plant.biped.params.leg_length_m
        assert q[1] <= hip_min + 1e-9 or min(q[idx[1]], q[idx[4]]) <= -tol + 1e-9
    else:
        pytest.fail(f"unexpected stop: {reason} ({sim.detail})")


def test_open_loop_replay_drifts_and_says_why(gait_path):
    sim = simulate(gait_path, steps=30, controller="replay", perturb_velocity=0.01)
    assert not sim.walked, "the open-loop gait should not survive a 1 % velocity error"
    _reason_holds(sim)


def test_slippery_floor_slips_where_the_gait_needs_more(gait_path):
    """μ below what the gait's ground reaction needs: 'foot slips' between the last gait sample
    inside the cone and the first one outside."""
    gait = load_gait(gait_path)
    grf, t = gait.samples["grf"], gait.samples["t"]
    ratio = np.abs(grf[:, 0]) / grf[:, 1]
    mu = 0.5 * (ratio[0] + ratio.max()) if ratio.argmax() > 0 else 0.9 * ratio.max()
    mu = float(min(mu, 0.99 * ratio.max()))
    k = int(np.argmax(ratio > mu))
    sim = simulate(gait_path, steps=2, mu=mu)
    assert sim.reason == "foot slips"
    _reason_holds(sim)
    if k == 0:
        assert sim.stop_time_s == 0.0
    else:
        assert t[k - 1] < sim.stop_time_s <= t[k] + 1e-9
    g = sim.array("grf")[:-1]
    assert np.all(np.abs(g[:, 0]) <= mu * g[:, 1] + 1e-9)


def test_mass_error_scales_the_plant(rolling):
    heavy = scaled_mass_biped(rolling, 0.05)
    assert heavy.total_mass_kg == pytest.approx(1.05 * rolling.total_mass_kg, rel=1e-12)
    M0, M1 = rolling.mass_matrix(np.zeros(9)), heavy.mass_matrix(np.zeros(9))
    np.testing.assert_allclose(M1, 1.05 * M0, rtol=1e-12, atol=1e-12)
    assert scaled_mass_biped(rolling, 0.0) is rolling


@pytest.mark.parametrize("text, force, start, duration", [
    ("30N@0.4s", 30.0, 0.4, 0.1), ("-20N@1s/0.2s", -20.0, 1.0, 0.2), (" 5 N @ 0 s ", 5, 0, 0.1)])
def test_push_syntax(text, force, start, duration):
    p = parse_push(text)
    assert (p.force_N, p.start_s, p.duration_s) == (force, start, duration)
    assert p.force(start) == force and p.force(start + duration) == 0.0


@pytest.mark.parametrize("text", ["30@0.4s", "N@1s", "30N", "30N@-1s", "30N@1s/0s"])
def test_push_syntax_errors(text):
    with pytest.raises(ParameterError):
        parse_push(text)


@pytest.mark.parametrize("kwargs, field", [
    ({"steps": 0}, "--steps"), ({"perturb_velocity": -0.1}, "--perturb-velocity"),
    ({"mass_error": 1.5}, "--mass-error"), ({"mu": 0.0}, "--mu"), ({"mu": "a"}, "--mu")])
def test_bad_arguments_name_the_option(gait_path, kwargs, field):
    with pytest.raises(ParameterError) as exc:
        simulate(gait_path, **kwargs)
    assert exc.value.field == field


# -- the file ----------------------------------------------------------------------
def test_simulation_file_is_self_describing_and_true(tracked, tmp_path):
    """From the file alone: the dynamics balance at the samples (the file's URDF, RNEA), and
    its criterion is eq. 15 on its own samples."""
    from rollingknee.gait.file import file_knee
    from rollingknee.robot.biped import Biped
    from rollingknee.robot.params import robot_from_dict

    path = save_simulation(tracked, tmp_path / "sim.json")
    f = load_simulation(path)
    doc = f.doc
    assert doc["schema"] == "rollingknee.sim/1" and doc["outcome"]["walked"]
    assert doc["platform"]["numpy"] == np.__version__ and doc["platform"]["blas_kernels"]
    assert doc["columns"]["torque"] == JOINT_NAMES
    biped = Biped.from_urdf_xml(doc["urdf_xml"], robot_from_dict(doc["robot"]),
                                knee=file_knee(doc))
    s = f.samples
    data = biped.model.createData()
    names = list(doc["columns"]["q"])
    for i in range(0, len(s["t"]), 97):
        stance = doc["steps"][int(s["step"][i])]["stance_side"]
        tau = pin.rnea(biped.model, data, s["q"][i], s["v"][i], s["a"][i])
        force = np.zeros(9)
        force[[names.index(n) for n in JOINT_NAMES]] = s["torque"][i]
        J = sole_jacobian(biped, s["q"][i], f"{stance}_sole")
        np.testing.assert_allclose(tau, force + J.T @ s["grf"][i], atol=1e-6)
    # eq. 15 from the samples (trapezoid over each step) against the file's integral
    kj, cs, fv = (np.array(doc["friction"][k]) for k in ("kJ", "cs", "fv"))
    total = 0.0
    for st in doc["steps"]:
        rows = s["step"] == st["index"]
        idx = [JOINT_NAMES.index(n) for n in _paper_order(st["stance_side"])]
        tq, w = s["torque"][rows][:, idx], s["v"][rows][:, [names.index(n) for n in
                                                             _paper_order(st["stance_side"])]]
        p = (tq**2) @ kj + np.abs(w) @ cs + (w**2) @ fv
        total += float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(s["t"][rows])))
    crit = 2 * total / doc["energy"]["distance_m"]
    assert crit == pytest.approx(doc["energy"]["criterion"], rel=2e-3)
    assert json.loads(path.read_text())["energy"]["gait_criterion"] == pytest.approx(
        doc["gait"]["criterion"])


def _paper_order(stance: str) -> list[str]:
    swing = "left" if stance == "right" else "right"
    return [f"{stance}_ankle", f"{stance}_knee", f"{stance}_hip", f"{swing}_hip",
            f"{swing}_knee", f"{swing}_ankle"]


def test_reference_torque_spline_is_the_inverse_dynamics(gait_path, rng):
    ref = GaitReference.from_gait(gait_path)
    for tau in rng.uniform(0, ref.duration_s, 20):
        exact = ref.exact_torque(float(tau))
        np.testing.assert_allclose(ref.torque(float(tau)), exact, atol=1e-6 * np.abs(exact).max())


# -- the command line ------------------------------------------------------------------------
def test_cli_simulate_writes_the_file(gait_path, tmp_path, capsys):
    from rollingknee.cli.main import main

    out = tmp_path / "sim.json"
    assert main(["simulate", str(gait_path), "--steps", "2", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "walked 2 steps" in printed and str(out) in printed
    doc = load_simulation(out).doc
    assert doc["outcome"]["completed_steps"] == 2 and doc["settings"]["steps"] == 2


@pytest.mark.parametrize("option, value", [
    ("--steps", "-3"), ("--steps", "x"), ("--perturb-velocity", "-0.1"),
    ("--perturb-velocity", "abc"), ("--mass-error", "-0.05"), ("--mu", "0"), ("--mu", "nan"),
    ("--push", "30N"), ("--controller", "pid")])
def test_cli_simulate_bad_input(gait_path, tmp_path, capsys, option, value):
    """One line naming the option, exit 2, and an existing result is left alone."""
    from rollingknee.cli.main import main

    out = tmp_path / "sim.json"
    out.write_text("earlier result")
    code = main(["simulate", str(gait_path), option, value, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and option.lstrip("-").split("-")[0] in err
    assert out.read_text() == "earlier result"


def test_cli_simulate_warns_on_a_non_optimal_gait(gait_path, tmp_path, capsys):
    from rollingknee.cli.main import main

    doc = json.loads(gait_path.read_text())
    doc["optimal"] = False
    bad = tmp_path / "not_optimal.json"
    bad.write_text(json.dumps(doc))
    assert main(["simulate", str(bad), "--steps", "1", "--out", str(tmp_path / "s.json"),
                 "--quiet"]) == 0
    assert "not a verified optimum" in capsys.readouterr().err


def test_ctrl_c_writes_what_was_simulated(gait_path, tmp_path, monkeypatch, capsys):
    """Ctrl-C during the run: the file holds the samples so far, marked interrupted, exit 130."""
    from rollingknee.cli.main import main
    from rollingknee.sim.plant import Plant

    calls = {"n": 0}
    original = Plant.response

    def interrupting(self, *args):
        calls["n"] += 1
        if calls["n"] > 3000:
            raise KeyboardInterrupt
        return original(self, *args)

    monkeypatch.setattr(Plant, "response", interrupting)
    out = tmp_path / "sim.json"
    assert main(["simulate", str(gait_path), "--steps", "10", "--out", str(out), "--quiet"]) == 130
    doc = load_simulation(out).doc
    assert doc["outcome"]["interrupted"] and doc["outcome"]["reason"] == "interrupted"
    assert 0 < doc["outcome"]["time_s"] < 10 * doc["gait"]["step_duration"]


def test_file_impacts_balance_momentum(tracked, tmp_path):
    """Each touchdown in the file: M(q)(v⁺ − v⁻) = J_landingᵀ I and J_landing v⁺ = 0."""
    path = save_simulation(tracked, tmp_path / "sim.json")
    doc = load_simulation(path).doc
    biped = tracked.plant.biped
    for ev in (e for e in doc["events"] if e["type"] == "touchdown"):
        q, vm, vp = (np.array(ev[k]) for k in ("q", "v_minus", "v_plus"))
        J = sole_jacobian(biped, q, f"{ev['landing_side']}_sole")
        np.testing.assert_allclose(biped.mass_matrix(q) @ (vp - vm), J.T @ ev["impulse"],
                                   atol=1e-9)
        np.testing.assert_allclose(J @ vp, 0.0, atol=1e-10)


def test_a_tilted_stance_foot_does_not_tilt_the_next_landing(gait_path):
    """The robot turned 1 µrad about its stance sole (foot tilted, contact velocity projected
    out; more would scuff this gait's swing foot, 3 µm above the ground): the tracking
    controller keeps the gait's absolute segment angles, so the swing foot lands flat (the
    tilt otherwise came back larger every step on some gaits)."""
    gait = load_gait(gait_path)
    biped = gait.biped()
    stance = gait["stance_side"]
    model = ContactModel(biped)
    q, v = gait.samples["q"][0].copy(), gait.samples["v"][0].copy()
    sole0 = model.terms(q, v, stance).frame_pose
    q[2] += 1e-6
    q[0:2] -= model.terms(q, v, stance).frame_pose[:2] - sole0[:2]
    J = model.terms(q, v, stance).J
    v -= np.linalg.pinv(J) @ (J @ v)
    sim = simulate(gait_path, steps=2, initial_state=(q, v))
    assert sim.walked, sim.detail
    tilt = model.terms(q, v, stance).frame_pose[2]
    assert abs(tilt) == pytest.approx(1e-6, rel=1e-6)
    landing = [e["landing_foot_pitch_rad"] for e in sim.events if e["type"] == "touchdown"]
    assert max(abs(x) for x in landing) < 1e-2 * abs(tilt)


def test_torque_limit_clips_the_motors(gait_path, tmp_path):
    """A tracking torque limit below what the gait needs (17 N·m at the hip): |Γm| never
    exceeds it, the limit binds, and the motion leaves the gait."""
    from rollingknee.cli.main import main

    out = tmp_path / "sim.json"
    assert main(["simulate", str(gait_path), "--steps", "2", "--torque-limit", "5",
                 "--out", str(out), "--quiet"]) == 0
    f = load_simulation(out)
    assert np.abs(f.samples["motor_torque"]).max() <= 5.0 + 1e-12
    assert f.doc["controller"]["torque_limits_Nm"] == [5.0] * 6
    assert np.isclose(np.abs(f.samples["motor_torque"]).max(), 5.0, rtol=0, atol=1e-12)
    assert np.abs(f.samples["q"][:, 3:] - f.samples["theta_ref"]).max() > 1e-5
