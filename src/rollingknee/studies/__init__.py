"""The paper's studies (its figure 3 and conclusions), reproduced: parallel, resumable, plotted.

* ``speed``: criterion against walking speed, with and without dry friction, r1 = r2 = 0.05 m;
  the relative gain (C_dry - C_nodry) / C_dry beside the paper's ~85 % (0.2 m/s), ~50 % (1 m/s).
* ``radii``: criterion over a grid of (r1, r2) at 0.5 m/s, plus larger r1 toward a flat tibia.
* ``knee``: rolling knee (0.05/0.05 and the best radii of the radii study) against the revolute
  knee across speeds: energy gain in %.
* ``robustness`` (not part of ``all``): the largest initial velocity error and mass error the
  tracking controller survives for 20 steps, rolling against revolute knee, across speeds.

Modules: ``cases`` (the case grid and settings), ``cache`` (reuse of finished files),
``executors`` (processes, Dask), ``runner`` (the two passes, :func:`run_study`), ``table``
(typed rows, CSV), ``report`` (figures and the Markdown report), ``robustness`` (simulations).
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
from .robustness import ROBUSTNESS_SPEEDS, RobustnessRow, run_robustness
from .runner import donors, run_cases, run_study
from .table import TABLE_COLUMNS, StudyRow, best_radii, read_table

#: Every ``rollingknee study`` command: the paper's studies, ``all`` of them, and robustness.
STUDY_COMMANDS = (*STUDIES, "robustness")

__all__ = [
    "DEFAULT_FLAT_R1",
    "DEFAULT_RADII",
    "DEFAULT_SPEEDS",
    "PAPER_GAIN",
    "ROBUSTNESS_SPEEDS",
    "STUDIES",
    "STUDY_COMMANDS",
    "TABLE_COLUMNS",
    "Case",
    "RobustnessRow",
    "StudyRow",
    "StudySettings",
    "best_radii",
    "cases_for",
    "default_grids",
    "donors",
    "read_table",
    "run_cases",
    "run_robustness",
    "run_study",
]
