"""The ``transmission`` study: its cases and a report computed from its rows."""

from __future__ import annotations

import pytest
from study_rows import report_text, study_row

from rollingknee.knee import CircularRolling, Revolute
from rollingknee.studies import StudyRow, cases_for
from rollingknee.studies.transmission import STAGE_RATIOS


def test_cases_pair_each_radii_cell_with_its_stage():
    cases = cases_for("transmission", (0.3, 0.5), radii=(0.02, 0.06))
    assert len(cases) == len(set(cases))
    at = [c for c in cases if c.speed == 0.5]
    stages = {c.profile.ratio_n for c in at if isinstance(c.profile, Revolute)}
    for c in at:
        if isinstance(c.profile, CircularRolling):
            assert c.r1 / (c.r1 + c.r2) in stages  # the cell's ρ
    assert set(STAGE_RATIOS) <= stages
    slow = [c.profile for c in cases if c.speed == 0.3]
    assert Revolute() in slow and CircularRolling(0.05, 0.05) in slow and Revolute(0.5) in slow


def _row(knee, c: float, speed: float = 0.5, r1: float = 0.0, r2: float = 0.0) -> StudyRow:
    return study_row(c, speed=speed, r1=r1, r2=r2, knee_profile=knee.spec)


def test_report_computes_the_stage_share(tmp_path):
    rows = [_row(Revolute(), 40.0), _row(CircularRolling(0.05, 0.05), 38.0, r1=0.05, r2=0.05),
            _row(Revolute(0.5), 38.5), _row(Revolute(0.3), 39.0), _row(Revolute(0.7), 39.2),
            _row(Revolute(), 36.0, speed=0.3), _row(Revolute(0.5), 35.0, speed=0.3),
            _row(CircularRolling(0.05, 0.05), 34.0, speed=0.3, r1=0.05, r2=0.05)]
    text = report_text("transmission", rows, tmp_path,
                       ["transmission_share_map", "transmission_speed", "transmission_scan"])
    assert "gets 75 % to 75 % of their saving" in text  # (40 - 38.5) / (40 - 38)
    assert "The best stage for the hinge at 0.5 m/s is n = 0.5 (38.500 J/m)" in text
    assert "the stage's share is 50 % to 75 %" in text  # 0.3 m/s: (36 - 35) / (36 - 34)


@pytest.mark.slow
def test_small_transmission_study_runs(tmp_path):
    from rollingknee.studies import StudySettings, run_study

    out = run_study("transmission", tmp_path, speeds=(0.5,), radii=(0.05,), flat_r1=(),
                    settings=StudySettings(samples=31, starts=1), progress=False, workers=1)
    assert all(r.feasible for r in out["transmission"])
