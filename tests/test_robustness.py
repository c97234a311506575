"""The robustness study: its limits are true (the survived value walks, the failed one fails)."""

from __future__ import annotations

import csv

import pytest

from rollingknee.errors import ParameterError
from rollingknee.sim import simulate
from rollingknee.studies import run_robustness
from rollingknee.studies.robustness import survival_limit


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    rows = run_robustness(out, speeds=[0.5], workers=1, steps=2, iterations=1, progress=False)
    return out, rows


def test_study_writes_table_report_and_figure(study):
    out, rows = study
    assert [(r.speed, r.knee) for r in rows] == [(0.5, "rolling"), (0.5, "revolute")]
    folder = out / "robustness"
    with open(folder / "table.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 2 and table[0]["knee"] == "rolling"
    report = (folder / "report.md").read_text()
    assert "robustness.png" in report and (folder / "robustness.png").stat().st_size > 0
    assert "| 0.5 | rolling |" in report


def test_limits_are_true(study):
    out, rows = study
    r = rows[0]
    gait = str(out / r.gait_file)
    if r.velocity_survived:
        assert simulate(gait, steps=r.steps, perturb_velocity=r.velocity_survived).walked
    if r.velocity_failed is not None:
        sim = simulate(gait, steps=r.steps, perturb_velocity=r.velocity_failed)
        assert not sim.walked and r.velocity_reason.startswith(sim.reason)


def test_unknown_perturbation(study):
    out, rows = study
    with pytest.raises(ParameterError):
        survival_limit(str(out / rows[0].gait_file), "push")
