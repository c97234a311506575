"""The ``families`` study: its chains, the warm-started continuation, a report from its rows."""

from __future__ import annotations

import itertools
import json

import pytest
from study_rows import report_text, study_row

from rollingknee.gait import trajectory_family
from rollingknee.studies import Case, StudySettings
from rollingknee.studies.families import BEZIER_CHAIN, SPLINE_CHAIN, family_chains
from rollingknee.studies.runner import run_chains


def test_chains_are_nested_and_share_the_base_case():
    chains = family_chains((0.2, 1.0), (0.02, 0.06, 0.10), (0.05, 0.05), "joint-spline")
    assert len(chains) == 2 * 2 * 2 + 4  # speeds x knees x chains, the grid's corners
    for chain in chains:
        families = [trajectory_family(c.trajectory or "joint-spline") for c in chain]
        assert all(b.contains(a) for a, b in itertools.pairwise(families))
    base = [c for chain in chains for c in chain if c.trajectory == ""]
    assert Case(0.2, "rolling", 0.05, 0.05) in base and Case(0.2, "revolute", 0.0, 0.0) in base
    assert {c.trajectory for c in chains[1]} == set(BEZIER_CHAIN)
    assert SPLINE_CHAIN[0] == "joint-spline"


def test_case_keys_name_family_and_factors():
    c = Case(0.5, trajectory="bezier:M=6", dry_scale=0.1, joule_scale=3.16)
    assert c.key.endswith("_bezier-M6_cs0.1_kj3.16")
    assert Case(0.5).key == Case(0.5, trajectory="", dry_scale=1.0).key


def _row(c, family, n, knee="rolling", speed=0.5, cold=None, warm=None, feasible=True):
    radius = 0.05 if knee == "rolling" else 0.0
    return study_row(c, speed=speed, knee=knee, r1=radius, r2=radius, feasible=feasible,
                     trajectory=family, parameters=n, cold_criterion=cold,
                     warm_criterion=warm, kkt_residual=1e-6, starts_agreeing=3)


def test_report_from_rows(tmp_path):
    rows = [_row(40.0, "joint-spline", 17), _row(38.0, "joint-spline:k=4", 29, cold=38.0,
                                                 warm=38.0),
            _row(41.0, "joint-spline", 17, knee="revolute"),
            _row(39.0, "joint-spline:k=4", 29, knee="revolute", cold=39.5, warm=39.0),
            _row(42.0, "bezier:M=4", 16), _row(38.5, "bezier:M=6", 28, cold=38.5, warm=38.6)]
    text = report_text("families", rows, tmp_path, ["families_convergence"])
    assert "worse than the smaller one's (by > 0.1 %) in 0 of 3 steps" in text
    assert "beat the cold multi-start by more than 0.1 % in 1 of 3 cases" in text  # 39.0 < 39.5
    assert "spline: 40.000 J/m (17 parameters) to 38.000 J/m (29), the last step -5.00 %" in text
    assert "the largest families differ by +1.32 %" in text  # 38.5 against 38.0
    assert ("spline chain: the circles 0.05/0.05 save 2.4 % over the hinge in `joint-spline` "
            "and 2.6 % in") in text


def test_report_compares_each_circle_pair_with_the_hinge(tmp_path):
    """The radii grid's corners run the reference's chain names: each pair of circles keeps
    its own saving line (one used to overwrite the other)."""
    corner = [study_row(c, speed=0.5, knee="rolling", r1=0.1, r2=0.1, feasible=True,
                        trajectory=f, parameters=n, kkt_residual=1e-6, starts_agreeing=3)
              for c, f, n in ((39.0, "joint-spline", 17), (37.5, "joint-spline:k=4", 29))]
    rows = [_row(40.0, "joint-spline", 17), _row(38.0, "joint-spline:k=4", 29),
            _row(41.0, "joint-spline", 17, knee="revolute"),
            _row(39.0, "joint-spline:k=4", 29, knee="revolute"), *corner]
    text = report_text("families", rows, tmp_path, ["families_convergence"])
    assert "the circles 0.05/0.05 save 2.4 % over the hinge in `joint-spline` and 2.6 %" in text
    assert "the circles 0.1/0.1 save 4.9 % over the hinge in `joint-spline` and 3.8 %" in text


def test_continuation_is_never_worse_and_reused(tmp_path):
    settings = StudySettings(starts=1, samples=31)
    chain = [Case(0.5), Case(0.5, trajectory="joint-spline:k=3")]
    rows = run_chains([chain], settings, tmp_path, workers=1, progress=False)
    small, big = rows
    assert small.trajectory == "joint-spline" and big.trajectory == "joint-spline:k=3"
    assert small.feasible and big.feasible
    assert big.criterion <= small.criterion * (1 + 1e-9)  # the embedding is a feasible start
    doc = json.loads((tmp_path / big.gait_file).read_text())
    opt = doc["optimizer"]
    assert opt["warm_starts"] == [chain[0].key]
    assert doc["criterion"] == pytest.approx(min(opt["cold_criterion"], opt["warm_criterion"]))
    stamp = (tmp_path / big.gait_file).stat().st_mtime_ns
    again = run_chains([chain], settings, tmp_path, workers=1, progress=False)
    assert again == rows and (tmp_path / big.gait_file).stat().st_mtime_ns == stamp
