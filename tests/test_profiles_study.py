"""The ``profiles`` study: its cases, and a report computed from its table rows."""

from __future__ import annotations

import dataclasses

import pytest
from study_rows import report_text, study_row

from rollingknee.knee import CircularRolling, ProfiledKnee, Revolute, parse_knee
from rollingknee.studies import StudyRow, cases_for
from rollingknee.studies.profiles import FLAT_R2, SLIDES, profile_cases


def test_cases_cover_the_issue_and_are_unique():
    cases = cases_for("profiles", (0.3, 0.5), best_radii=(0.06, 0.1), reference=(0.05, 0.05))
    assert len(cases) == len(set(cases))
    at = [c for c in cases if c.speed == 0.5]
    kinds = [c.profile for c in at]
    assert isinstance(kinds[0], Revolute) and kinds[1] == CircularRolling(0.05, 0.05)
    assert CircularRolling(0.06, 0.1) in kinds
    flats = [k for k in kinds if isinstance(k, ProfiledKnee) and k.tibia.kind == "line"
             and k.femur.kind == "circle"]
    assert sorted(k.femur.radius_m for k in flats) == sorted({*FLAT_R2, 0.05})  # + the reference
    slides = sorted(k.slide for k in kinds if isinstance(k, ProfiledKnee)
                    and k.tibia.kind == "circle")
    assert slides == sorted(SLIDES)
    assert {c.profile.spec for c in cases if c.speed == 0.3} >= {"revolute"}
    assert len({c.key for c in cases}) == len(cases)  # one gait file per case
    assert profile_cases((0.5,)) == [c for c in profile_cases((0.5,)) if c.speed == 0.5]


def _row(knee: str, c: float, r2: float = 0.0, optimal: bool = True) -> StudyRow:
    spec = parse_knee(knee, default_radii=(0.05, 0.05)).spec
    return study_row(c, r2=r2, optimal=optimal, knee_profile=spec)


def test_report_sentences_follow_the_rows(tmp_path):
    rows = [_row("revolute", 40.0), _row("circle:r1=0.05,r2=0.05", 38.0),
            _row("flat:r2=0.02", 39.9), _row("flat:r2=0.1", 39.5),
            _row("profile:femur=circle:r=0.05;tibia=circle:r=0.05;slide=0", 39.0),
            _row("profile:femur=circle:r=0.05;tibia=circle:r=0.05;slide=0.5", 38.5,
                 optimal=False)]
    text = report_text("profiles", rows, tmp_path,
                       ["profiles_bar", "profiles_sweeps", "profiles_speed"])
    assert "least criterion is 38.000 J/m, with the rolling r1=0.05, r2=0.05 knee: +5.0 %" in text
    assert "least at r2 = 0.1 m" in text
    assert "criterion falls from κ = 0 (39.000 J/m, transmission n = 1.000) to κ = 1" in text
    assert "Dry friction is 80 %" in text
    assert "1 case(s) at 0.5 m/s are not verified optima" in text
    rows[3] = dataclasses.replace(rows[3], criterion=40.5)  # now the small radius wins
    assert "least at r2 = 0.02 m" in report_text("profiles", rows, tmp_path)


@pytest.mark.slow
def test_small_profiles_study_runs(tmp_path):
    from rollingknee.studies import StudySettings, run_study

    fast = StudySettings(samples=31, starts=1)
    out = run_study("profiles", tmp_path, speeds=(0.5,), radii=(0.05,), flat_r1=(),
                    settings=fast, progress=False, workers=1)
    rows = out["profiles"]
    assert all(r.feasible for r in rows)
    assert (tmp_path / "profiles" / "report.md").exists()
