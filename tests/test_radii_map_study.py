"""The ``radii-map`` study: its dense grid, the cells' uncertainty and ties, a report."""

from __future__ import annotations

import dataclasses

import pytest
from study_rows import report_text, study_row

from rollingknee.studies import cases_for
from rollingknee.studies.radii_map import dense_radii, uncertainty


def test_dense_grid_contains_the_radii_studys():
    dense = dense_radii((0.02, 0.04, 0.06, 0.08, 0.10))
    assert dense == [0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10]
    cases = cases_for("radii-map", (0.3, 0.5), dense, (0.14, 0.2), reference=(0.05, 0.05))
    assert len(cases) == 2 * (81 + 2)
    radii_cases = set(cases_for("radii", radii=(0.02, 0.06, 0.10), flat_r1=(0.14,)))
    assert radii_cases <= set(cases)  # the radii study's cases are the map's own files


def _cell(c, r1, r2, agree=3, spread=0.5, speed=0.5):
    return study_row(c, r1=r1, r2=r2, speed=speed, starts_agreeing=agree, start_spread=spread)


def test_uncertainty_rule():
    assert uncertainty(_cell(40.0, 0.05, 0.05, agree=2)) == pytest.approx(0.04)
    assert uncertainty(_cell(40.0, 0.05, 0.05, agree=1, spread=0.3)) == pytest.approx(0.3)
    assert uncertainty(_cell(40.0, 0.05, 0.05, agree=1, spread=0.001)) == pytest.approx(0.04)
    assert uncertainty(dataclasses.replace(_cell(40.0, 0.05, 0.05), feasible=False)) is None


def test_report_counts_ties_from_rows(tmp_path):
    rows = [_cell(40.00, 0.02, 0.02), _cell(40.05, 0.02, 0.04),  # within 0.04 + 0.04: a tie
            _cell(40.20, 0.04, 0.02), _cell(40.50, 0.04, 0.04, agree=1, spread=0.6),  # tie
            _cell(41.50, 0.14, 0.04), _cell(41.0, 0.02, 0.02, speed=0.8)]
    text = report_text("radii-map", rows, tmp_path, ["radii_map", "radii_map_flat"])
    assert ("At 0.5 m/s the best cell is r1 = 0.02 m, r2 = 0.02 m (40.000 ± 0.040 J/m); 2 "
            "other") in text
    assert "| 0.5 | 0.02 | 0.02 | 40.000 | 0.040 | 3 | 5 | 41.500 | 1 |" in text
    for name in ("radii_map", "radii_map_flat"):
        assert (tmp_path / f"{name}.png").exists()
