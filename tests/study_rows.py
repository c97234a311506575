"""Study table rows with chosen numbers, and their reports, for the tests of the reports (known
answers)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rollingknee.studies import StudyRow
from rollingknee.studies.report import write_report


def study_row(criterion: float, *, speed: float = 0.5, knee: str = "rolling", r1: float = 0.0,
              r2: float = 0.0, feasible: bool = True, optimal: bool | None = None,
              friction: str = "dry", knee_profile: str = "",
              shares: tuple[float, float, float] = (0.1, 0.8, 0.1), **extra: Any) -> StudyRow:
    """A row of criterion C [J/m] split into Joule, dry and viscous parts by ``shares``;
    ``optimal`` defaults to ``feasible``; ``extra``: any other column."""
    joule, dry, viscous = (s * criterion for s in shares)
    row = StudyRow(study="", speed=speed, knee=knee, r1=r1, r2=r2, friction=friction,
                   criterion=criterion, energy_per_meter=criterion / 2, criterion_joule=joule,
                   criterion_dry=dry, criterion_viscous=viscous, feasible=feasible,
                   optimal=feasible if optimal is None else optimal, step_length=0.3,
                   evaluations=10, wall_time=1.0, gait_file="gaits/x.json",
                   knee_profile=knee_profile)
    return dataclasses.replace(row, **extra)


def report_text(study: str, rows: Sequence[StudyRow], folder: Path,
                figures: Sequence[str] = ()) -> str:
    """The study's report of ``rows`` written in ``folder``, its ``figures`` (PNG names without
    the extension) checked to exist; the report's text."""
    write_report(study, rows, folder)
    for name in figures:
        assert (folder / f"{name}.png").exists(), name
    return (folder / "report.md").read_text()
