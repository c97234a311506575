"""The ``regime`` study: loss factors, its cases, the transmission argument, a report."""

from __future__ import annotations

import numpy as np
import pytest
from study_rows import report_text, study_row

from rollingknee import Biped, GaitProblem
from rollingknee.errors import ParameterError
from rollingknee.knee import Revolute
from rollingknee.robot.params import load_robot
from rollingknee.studies import Case, cases_for
from rollingknee.studies.regime import check_scales, predicted_criterion

KNEES = [1, 4]  # stance and swing knee in the paper's θ order


def test_loss_scales_scale_cs_and_kj_only(params):
    scaled = params.with_loss_scales(0.1, 3.0)
    kj, cs, fv = params.loss_coefficients()
    kj2, cs2, fv2 = scaled.loss_coefficients()
    np.testing.assert_allclose(cs2, 0.1 * cs)
    np.testing.assert_allclose(kj2, 3.0 * kj)
    np.testing.assert_array_equal(fv2, fv)
    assert params.with_loss_scales() is params
    assert "cs x 0.1 and kJ x 3" in scaled.description  # a file of it says so
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="dry_scale"):
            params.with_loss_scales(bad, 1.0)


def test_a_gaits_criterion_is_linear_in_the_factors(params):
    """Same motion, other actuators: eq. 15 is linear in cs and kJ, so the criterion at any
    factors follows from three others' (J and D measured as the changes at factor 2), and the
    motion itself (the torques) does not depend on them."""
    p = GaitProblem(Biped.from_params(params), 0.5).initial_parameters()

    def at(dry: float, joule: float):
        return GaitProblem(Biped.from_params(params.with_loss_scales(dry, joule)),
                           0.5).evaluate(p)

    base = at(1.0, 1.0)
    J = at(1.0, 2.0).criterion - base.criterion  # the Joule term at factor 1
    D = at(2.0, 1.0).criterion - base.criterion  # the dry-friction term
    scaled = at(0.2, 5.0)
    assert scaled.criterion == pytest.approx(base.criterion + 4.0 * J - 0.8 * D, rel=1e-12)
    np.testing.assert_array_equal(scaled.torque, base.torque)
    assert J > 0 and D > 0


def test_cases_and_their_sharing():
    cases = cases_for("regime", radii=(0.02, 0.06, 0.10), scales=(0.1, 1.0))
    assert len(cases) == 4 * 10
    unit = [c for c in cases if (c.dry_scale, c.joule_scale) == (1.0, 1.0)]
    radii_study = set(cases_for("radii", radii=(0.02, 0.06, 0.10)))
    assert {c for c in unit if c.knee == "rolling"} <= radii_study  # the same files
    assert len({c.key for c in cases}) == len(cases)


@pytest.mark.parametrize("bad", [[], [0.0], [1.0, float("nan")], [-2.0]])
def test_bad_scales(bad):
    with pytest.raises(ParameterError, match="--scales"):
        check_scales(bad)


def test_transmission_prediction_is_the_geared_hinge_at_the_same_motion(params, revolute):
    """The law the report checks, against the dynamics: a stage n at the hinge's motion."""
    n = 0.4
    plain = GaitProblem(revolute, 0.5)
    geared = GaitProblem(Biped.from_params(params, knee=Revolute(ratio_n=n)), 0.5)
    p = plain.initial_parameters()
    q = p.copy()
    q[[5, 8, 11, 14]] *= n  # the knee's junction angles and final rates are motor angles
    a, b = plain.evaluate(p), geared.evaluate(q)
    kj, cs, fv = plain.loss_coefficients
    d, t = a.step_length_m, a.t

    def integral(y):
        return 2 / d * float(np.sum(0.5 * np.diff(t) * (y[1:] + y[:-1])))

    knee = dict(knee_joule=integral(a.torque[:, KNEES] ** 2 @ kj[KNEES]),
                knee_dry=2 / d * float(cs[KNEES] @ a.total_variation[KNEES]),
                knee_viscous=integral(a.theta_dot[:, KNEES] ** 2 @ fv[KNEES]))
    hinge = study_row(a.criterion, knee="revolute", **knee)
    assert predicted_criterion(hinge, n) == pytest.approx(b.criterion, rel=1e-9)


def _cell(cs, kj, hinge, circles):
    rows = [study_row(hinge, knee="revolute", dry_scale=cs, joule_scale=kj, knee_joule=1.0,
                      knee_dry=2.0, knee_viscous=0.5)]
    return rows + [study_row(c, r1=r1, r2=r2, dry_scale=cs, joule_scale=kj)
                   for (r1, r2), c in circles.items()]


def test_report_from_rows(tmp_path):
    rows = (_cell(1.0, 1.0, 40.0, {(0.02, 0.10): 38.0, (0.10, 0.02): 39.0})
            + _cell(0.1, 10.0, 20.0, {(0.02, 0.10): 21.0, (0.10, 0.02): 19.0}))
    text = report_text("regime", rows, tmp_path, ["regime_map", "regime_transmission_check"])
    assert "save energy over the hinge in 2 of 2 cells (gains +5.0 % to +5.0 %)" in text
    assert "(ρ > 0.5, the paper's conclusion) is the best and saves energy in 1 cells" in text
    assert "Nearest cell to HYDROïD (cs × 1, kJ × 1): best r1 = 0.02 m, r2 = 0.1 m" in text
    assert "| 1 | 1 | 40.000 | 0.02 | 0.1 | 0.17 | 38.000 | +5.00 | 1.000 |" in text
    for name in ("regime_map", "regime_transmission_check"):
        assert (tmp_path / f"{name}.png").exists()


def test_cli_refuses_bad_scales_without_writing(tmp_path, capsys):
    from rollingknee.cli.main import main

    assert main(["study", "regime", "--scales", "1,0", "--out", str(tmp_path / "s")]) == 2
    assert "--scales" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_case_of_the_factors_runs_with_them(tmp_path):
    from rollingknee.studies import StudySettings
    from rollingknee.studies.cases import gait_problem

    pr = gait_problem(Case(0.5, dry_scale=0.5, joule_scale=2.0), StudySettings())
    kj, cs, _ = pr.loss_coefficients
    kj0, cs0, _ = load_robot().loss_coefficients()
    np.testing.assert_allclose(cs, 0.5 * cs0)
    np.testing.assert_allclose(kj, 2.0 * kj0)
