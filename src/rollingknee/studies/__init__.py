"""The paper's studies (its figure 3 and conclusions), reproduced: parallel, resumable, plotted.

* ``speed``: criterion against walking speed, with and without dry friction, r1 = r2 = 0.05 m;
  the relative gain (C_dry - C_nodry) / C_dry beside the paper's ~85 % (0.2 m/s), ~50 % (1 m/s).
* ``radii``: criterion over a grid of (r1, r2) at 0.5 m/s, plus larger r1 toward a flat tibia.
* ``knee``: rolling knee (0.05/0.05 and the best radii of the radii study) against the revolute
  knee across speeds: energy gain in %.

Modules: ``cases`` (the case grid and settings), ``cache`` (reuse of finished files),
``executors`` (processes, Dask), ``runner`` (the two passes, :func:`run_study`), ``table``
(typed rows, CSV), ``report`` (figures and the Markdown report).
"""

from .cases import (
    DEFAULT_FLAT_R1,
    DEFAULT_RADII,
    DEFAULT_SPEEDS,
    PAPER_GAIN,
    STUDIES,
    Case,
    StudySettings,
    cases_for,
    default_grids,
)
from .runner import donors, run_cases, run_study
from .table import TABLE_COLUMNS, StudyRow, best_radii, read_table

__all__ = [
    "DEFAULT_FLAT_R1",
    "DEFAULT_RADII",
    "DEFAULT_SPEEDS",
    "PAPER_GAIN",
    "STUDIES",
    "TABLE_COLUMNS",
    "Case",
    "StudyRow",
    "StudySettings",
    "best_radii",
    "cases_for",
    "default_grids",
    "donors",
    "read_table",
    "run_cases",
    "run_study",
]
