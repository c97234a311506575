"""The gait file re-checked from the file alone: Pinocchio rebuilt from its URDF."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

from rollingknee.errors import GaitFileError
from rollingknee.gait.file import SCHEMA, load_gait


@pytest.fixture(scope="module")
def doc(gait_path):
    return json.loads(gait_path.read_text())


@pytest.fixture(scope="module")
def model(doc):
    return pin.buildModelFromXML(doc["urdf_xml"], mimic=True)


def _arr(doc, key):
    return np.asarray(doc["samples"][key])


def test_required_fields(doc):
    assert doc["schema"] == SCHEMA
    for key in ("urdf_xml", "r1", "r2", "speed", "step_length", "step_duration", "stance_side",
                "friction", "joint_names", "params", "criterion", "criterion_penalized",
                "feasible", "constraints_min", "optimizer", "samples", "impact"):
        assert key in doc
    assert len(doc["params"]) == 17
    assert len(doc["joint_names"]) == 6
    assert doc["step_duration"] == pytest.approx(doc["step_length"] / doc["speed"])
    for k in ("fv", "cs", "kJ"):
        assert len(doc["friction"][k]) == 6
    assert set(doc["constraints_min"]) == set(doc["constraint_names"])


def test_optimal_follows_from_the_files_own_evidence(doc):
    """An exact-derivative result's "optimal", from the file alone: feasible on the samples and
    on the fine grid (each minimum within its tolerance), not interrupted, and its KKT
    residual within the tolerance the file states (with the active-set tolerances it was
    measured over)."""
    from rollingknee.optim.kkt import ACTIVE_TOLS, KKT_TOL

    opt = doc["optimizer"]
    assert opt["derivatives"] == "exact"
    assert opt["kkt_tolerance"] == KKT_TOL and opt["kkt_active_tolerances"] == list(ACTIVE_TOLS)
    tol = doc["constraint_tolerances"]
    within = all(doc[block][n] is None or doc[block][n] >= -tol[n]
                 for block in ("constraints_min", "constraints_min_fine_grid") for n in tol)
    stationary = opt["kkt_residual"] is not None and opt["kkt_residual"] <= opt["kkt_tolerance"]
    assert doc["optimal"] == (within and not doc["interrupted"] and stationary)
    assert doc["optimal"]  # the fixture is a verified optimum (so the equality is not vacuous)


def test_the_file_records_what_its_last_bits_depend_on(doc):
    """Versions and BLAS kernels of the process that wrote it (README: the same numbers on
    another machine), as threadpoolctl and the modules report them in this test process."""
    import scipy
    from threadpoolctl import threadpool_info

    got = doc["optimizer"]["platform"]
    assert got["numpy"] == np.__version__ and got["scipy"] == scipy.__version__
    assert got["pinocchio"] == pin.__version__
    assert got["blas_kernels"] == sorted({str(i.get("architecture")) for i in threadpool_info()
                                          if i.get("user_api") == "blas"})
    assert set(got) >= {"python", "OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES"}


def test_criterion_recomputed_from_samples(doc):
    t, tau, w = _arr(doc, "t"), _arr(doc, "torque"), _arr(doc, "theta_dot")
    fr = doc["friction"]
    cs = np.asarray(fr["cs"])
    power = (np.asarray(fr["kJ"]) * tau**2 + np.asarray(fr["fv"]) * w**2).sum(axis=1)
    if doc["dry_friction_rule"] == "sampled":
        dry = np.trapezoid((cs * np.abs(w)).sum(axis=1), t)
    else:
        dry = cs @ np.asarray(doc["theta_total_variation"])
    c = 2.0 / doc["step_length"] * (np.trapezoid(power, t) + dry)
    assert c == pytest.approx(doc["criterion"], rel=1e-12)
    assert doc["energy_per_meter"] == pytest.approx(c / 2)
    assert t[-1] == pytest.approx(doc["step_duration"])


def test_total_variation_is_the_integral_of_the_joint_speeds(doc):
    """The file's exact ∫|θ̇| dt against the samples' trapezoid: equal up to sampling error."""
    t, w = _arr(doc, "t"), _arr(doc, "theta_dot")
    sampled = np.trapezoid(np.abs(w), t, axis=0)
    np.testing.assert_allclose(doc["theta_total_variation"], sampled, rtol=2e-3, atol=1e-6)


def test_motor_torque_is_eq8(doc):
    fr = doc["friction"]
    w = _arr(doc, "theta_dot")
    expected = _arr(doc, "torque") + np.asarray(fr["fv"]) * w + np.asarray(fr["cs"]) * np.sign(w)
    np.testing.assert_allclose(_arr(doc, "motor_torque"), expected, atol=1e-12)


def _joint_v_index(model, name):
    return model.joints[model.getJointId(name)].idx_v


def test_torques_and_grf_satisfy_the_dynamics(doc, model):
    """rnea(q, v, a) = Sᵀ Γ + J_soleᵀ F1 at every exported sample."""
    data = model.createData()
    idx = [_joint_v_index(model, n) for n in doc["joint_names"]]
    sole = model.getFrameId(f"{doc['stance_side']}_sole")
    q, v, a = _arr(doc, "q"), _arr(doc, "v"), _arr(doc, "a")
    tau, grf = _arr(doc, "torque"), _arr(doc, "grf")
    worst = 0.0
    for k in range(0, len(q), 7):
        lhs = pin.rnea(model, data, q[k], v[k], a[k])
        J = pin.computeFrameJacobian(model, data, q[k], sole, pin.LOCAL_WORLD_ALIGNED)[[0, 2, 4]]
        rhs = J.T @ grf[k]
        rhs[idx] += tau[k]
        worst = max(worst, np.abs(lhs - rhs).max())
    assert worst < 1e-8


def test_stance_sole_at_origin_and_zmp_from_grf(doc, model):
    data = model.createData()
    sole = model.getFrameId(f"{doc['stance_side']}_sole")
    for qk in _arr(doc, "q")[::20]:
        pin.framesForwardKinematics(model, data, qk)
        np.testing.assert_allclose(data.oMf[sole].translation, [0, data.oMf[sole].translation[1],
                                                                 0], atol=1e-9)
        np.testing.assert_allclose(data.oMf[sole].rotation, np.eye(3), atol=1e-9)
    grf = _arr(doc, "grf")
    np.testing.assert_allclose(_arr(doc, "zmp_x"), -grf[:, 2] / grf[:, 1], atol=1e-12)


def test_constraints_min_from_samples(doc, model):
    cm = doc["constraints_min"]
    grf, zmp = _arr(doc, "grf"), _arr(doc, "zmp_x")
    foot = doc["foot"]
    assert cm["normal_force_N"] == pytest.approx(grf[:, 1].min())
    assert cm["zmp_heel_margin_m"] == pytest.approx((zmp + foot["heel"]).min())
    assert cm["zmp_toe_margin_m"] == pytest.approx((foot["toe"] - zmp).min())
    data = model.createData()
    swing = "left" if doc["stance_side"] == "right" else "right"
    heel = model.getFrameId(f"{swing}_heel")
    z = []
    for qk in _arr(doc, "q"):
        pin.framesForwardKinematics(model, data, qk)
        z.append(data.oMf[heel].translation[2])
    np.testing.assert_allclose(z, _arr(doc, "swing_heel_z"), atol=1e-12)
    assert cm["swing_heel_height_m"] == pytest.approx(min(z[1:-1]), abs=1e-12)
    # the friction cones (μ from the file's robot) and the mid-step clearance, from the file
    mu = doc["robot"]["ground"]["friction_coefficient"]
    assert cm["friction_cone_margin_N"] == pytest.approx((mu * grf[:, 1] - np.abs(grf[:, 0])).min())
    impulse = doc["impact"]["impulse"]
    assert cm["impact_friction_margin_Ns"] == pytest.approx(mu * impulse[1] - abs(impulse[0]))
    mid = (len(z) - 1) // 2
    toe_z = _arr(doc, "swing_toe_z")
    assert cm["mid_step_clearance_m"] == pytest.approx(min(z[mid], toe_z[mid]), abs=1e-12)
    counts = doc["constraint_counts"]
    assert counts["motor_torque_margin_Nm"] == 0 and cm["motor_torque_margin_Nm"] is None
    tol = doc["constraint_tolerances"]
    fine = doc["constraints_min_fine_grid"]
    assert doc["feasible"] is all(cm[k] >= -tol[k] and fine[k] >= -tol[k]
                                  for k in cm if counts[k] > 0)


def test_impact_and_cyclicity_from_file(doc, model):
    imp = doc["impact"]
    q, vm, vp, impulse = (np.asarray(imp[k]) for k in ("q", "v_minus", "v_plus", "impulse"))
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    swing = "left" if doc["stance_side"] == "right" else "right"
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId(f"{swing}_sole"),
                                 pin.LOCAL_WORLD_ALIGNED)[[0, 2, 4]]
    np.testing.assert_allclose(J @ vp, 0, atol=1e-10)
    np.testing.assert_allclose(M @ (vp - vm), J.T @ impulse, atol=1e-8)
    np.testing.assert_allclose(q, _arr(doc, "q")[-1], atol=1e-12)
    # legs swapped, shifted back by d: the next step starts where this one did
    q0, v0 = q.copy(), vp.copy()
    for x in (q0, v0):
        x[3:6], x[6:9] = x[6:9].copy(), x[3:6].copy()
    q0[0] -= doc["step_length"]
    np.testing.assert_allclose(_arr(doc, "q")[0], q0, atol=1e-9)
    np.testing.assert_allclose(_arr(doc, "v")[0], v0, atol=1e-8)


def test_load_gait_validates(gait_path, tmp_path):
    g = load_gait(gait_path)
    assert g.samples["q"].shape[1] == 9
    assert g.biped().model.nq == 9
    text = gait_path.read_text()
    cases = {
        "truncated.json": text[: len(text) // 2],
        "foreign.json": json.dumps({"schema": "other/1"}),
        "list.json": "[1, 2]",
        "missing.json": json.dumps({"schema": SCHEMA}),
    }
    bad = json.loads(text)
    bad["samples"]["q"] = bad["samples"]["q"][:-3]
    cases["shape.json"] = json.dumps(bad)
    for name, content in cases.items():
        p = tmp_path / name
        p.write_text(content)
        with pytest.raises(GaitFileError) as err:
            load_gait(p)
        assert "\n" not in str(err.value) and name in str(err.value)
    with pytest.raises(GaitFileError, match="no such"):
        load_gait(tmp_path / "absent.json")


def _points_gait_file(folder, params):
    """A gait file (the initial step, not optimized) of a knee whose femur is a points CSV,
    the CSV deleted once the file is written; returns (path, the knee, the step's criterion)."""
    from rollingknee import Biped, GaitProblem
    from rollingknee.gait.file import save_gait
    from rollingknee.knee import parse_knee
    from rollingknee.optim.result import OptimizationResult

    th = np.linspace(-2.9, 1.0, 80)
    xz = np.stack([0.05 * np.sin(th), 0.035 * (1.0 - np.cos(th))], axis=1)
    csv = folder / "condyle.csv"
    csv.write_text("x_m,z_m\n" + "\n".join(f"{x!r},{z!r}" for x, z in xz.tolist()) + "\n")
    knee = parse_knee(f"profile:femur=points:file={csv};tibia=line;slide=0.8")
    problem = GaitProblem(Biped.from_params(params, knee=knee), 0.5, n_samples=41)
    ev = problem.evaluate(problem.initial_parameters())
    assert ev.ok
    result = OptimizationResult(ev, "none", 1, 0, 0.0, 0, 1, False)
    path = save_gait(result, folder / "points_gait.json")
    csv.unlink()
    return path, knee, ev.criterion


def test_a_points_knee_gait_file_is_self_contained(tmp_path, params):
    """The file alone rebuilds the knee, the model and the step, the CSV gone: knee_profile
    holds the points, the URDF's element the same knee."""
    from rollingknee import GaitProblem
    from rollingknee.knee import knee_from_dict
    from rollingknee.robot.biped import Biped

    path, knee, criterion = _points_gait_file(tmp_path, params)
    g = load_gait(path)
    assert len(g["knee_profile"]["femur_points_m"]) == 80
    assert g.knee == knee and knee_from_dict(g["knee_profile"]) == knee
    biped = g.biped()
    assert biped.knee == knee and biped.model.nq == 13
    assert Biped.from_urdf_xml(g["urdf_xml"], g.robot).knee == knee  # from the element alone
    again = GaitProblem(biped, 0.5, n_samples=41).evaluate(np.asarray(g["params"]))
    assert again.criterion == criterion
    legacy = json.loads(path.read_text())
    del legacy["knee_profile"]  # a reader that only has the URDF
    from rollingknee.gait.file import file_knee

    assert file_knee(legacy) == knee


def test_the_file_lists_the_joints_held_still(rolling):
    """A gait whose stance knee is held still on both pieces (a stored optimum) records them:
    the KKT residual there is Clarke's; a moving gait records none."""
    from reference import held_joint_cases, held_problem

    from rollingknee.gait import GaitProblem
    from rollingknee.gait.file import gait_to_dict
    from rollingknee.optim.result import OptimizationResult

    case = held_joint_cases()[0]
    problem = held_problem(case)
    ev = problem.evaluate(np.asarray(case["params"]))
    result = OptimizationResult(evaluation=ev, optimizer="slsqp", evaluations=1, iterations=0,
                                wall_time_s=0.0, seed=0, starts=1, converged=True)
    held = gait_to_dict(result)["optimizer"]["kkt_held_joints"]
    stance_knee = problem.biped.actuated_names(problem.stance)[1]
    assert [h["joint"] for h in held] == [stance_knee, stance_knee]
    assert held[0]["from_s"] == 0.0 and held[1]["to_s"] == pytest.approx(ev.t[-1])
    moving = GaitProblem(rolling, 0.5)
    result = dataclasses.replace(result, evaluation=moving.evaluate(moving.initial_parameters()))
    assert gait_to_dict(result)["optimizer"]["kkt_held_joints"] == []
