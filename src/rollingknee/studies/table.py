"""The study table: one typed :class:`StudyRow` per case, written and read as CSV."""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import GaitFileError
from ..io import atomic_write_text
from ..knee import KneeProfile, parse_knee

__all__ = ["LEGACY_COLUMNS", "TABLE_COLUMNS", "StudyRow", "best_radii", "read_table",
           "write_table"]


@dataclass(frozen=True)
class StudyRow:
    """One case's result, as the runner, the table and the report pass it around.

    Units: speed [m/s], r1/r2 [m] (0 for the hinge), criterion and its parts [J/m] (None when
    the case has no valid step), step_length [m], wall_time [s].  ``row["name"]`` reads a field
    by its column name.
    """

    study: str
    speed: float
    knee: str
    r1: float
    r2: float
    friction: str
    criterion: float | None
    energy_per_meter: float | None
    criterion_joule: float | None
    criterion_dry: float | None
    criterion_viscous: float | None
    feasible: bool
    optimal: bool
    step_length: float
    evaluations: int
    wall_time: float
    gait_file: str
    knee_profile: str = ""
    trajectory: str = ""  #: the trajectory family's spelling
    parameters: int = 0  #: its number of parameters
    dry_scale: float = 1.0  #: factor on every actuator's cs (regime map)
    joule_scale: float = 1.0  #: factor on every actuator's kJ (regime map)
    kkt_residual: float | None = None  #: first-order optimality of the result (scaled units)
    starts_agreeing: int | None = None  #: starts within 0.1 % of the best start
    #: max − min of the starts' end criteria [J/m] (on the search grid; None: one start)
    start_spread: float | None = None
    #: continuation along nested families: the cold multi-start's and the warm start's
    #: criteria [J/m] (None for a case run cold only)
    cold_criterion: float | None = None
    warm_criterion: float | None = None
    #: the two knee motors' share of criterion_joule, _dry, _viscous [J/m]
    knee_joule: float | None = None
    knee_dry: float | None = None
    knee_viscous: float | None = None

    def __getitem__(self, name: str) -> Any:
        return getattr(self, name)

    @property
    def profile(self) -> KneeProfile:
        """The case's knee (from ``knee_profile``; older tables: ``knee``, ``r1``, ``r2``)."""
        if self.knee_profile:
            return parse_knee(self.knee_profile)
        return parse_knee(self.knee, default_radii=(self.r1, self.r2))

    def with_study(self, study: str) -> StudyRow:
        return dataclasses.replace(self, study=study)


TABLE_COLUMNS = tuple(f.name for f in dataclasses.fields(StudyRow))
#: The columns of the oldest tables still read (before ``knee_profile``); a table may have any
#: leading part of :data:`TABLE_COLUMNS` from these on (the rest take their defaults).
LEGACY_COLUMNS = TABLE_COLUMNS[:TABLE_COLUMNS.index("knee_profile")]
_FLOATS = {"speed", "r1", "r2", "step_length", "wall_time", "dry_scale", "joule_scale"}
_OPTIONAL = {"criterion", "energy_per_meter", "criterion_joule", "criterion_dry",
             "criterion_viscous", "kkt_residual", "start_spread", "cold_criterion",
             "warm_criterion", "knee_joule", "knee_dry", "knee_viscous"}
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(StudyRow)}


def _fmt(x: Any) -> Any:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x)
    return "" if x is None else x


def write_table(path: Path, study: str, rows: Sequence[StudyRow]) -> None:
    """Write the rows (labelled ``study``) atomically as CSV."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(v) for k, v in dataclasses.asdict(r.with_study(study)).items()})
    atomic_write_text(path, buf.getvalue())


def _parse(r: dict[str, str]) -> StudyRow:
    values: dict[str, Any] = {}
    for name in TABLE_COLUMNS:
        text = r.get(name)
        if text is None:  # an older table: the column's default
            values[name] = _DEFAULTS[name]
        elif name in _FLOATS:
            values[name] = float(text)
        elif name in _OPTIONAL:
            values[name] = float(text) if text else None
        elif name in ("feasible", "optimal"):
            values[name] = text == "true"
        elif name in ("evaluations", "parameters"):
            values[name] = int(text)
        elif name == "starts_agreeing":
            values[name] = int(text) if text else None
        else:
            values[name] = text
    return StudyRow(**values)


def read_table(path: str | Path) -> list[StudyRow]:
    """Read a study table (CSV) back with typed values; a broken file raises GaitFileError."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GaitFileError(f"{p}: no such study table") from None
    reader = csv.DictReader(io.StringIO(text))
    names = tuple(reader.fieldnames or ())
    if len(names) < len(LEGACY_COLUMNS) or names != TABLE_COLUMNS[:len(names)]:
        raise GaitFileError(f"{p}: not a rollingknee study table (columns {reader.fieldnames})")
    rows = []
    for i, r in enumerate(reader, start=2):
        try:
            rows.append(_parse(r))
        except (TypeError, ValueError):
            raise GaitFileError(f"{p}: line {i} is not a valid row") from None
    return rows


def best_radii(rows: Sequence[StudyRow]) -> tuple[float, float] | None:
    """The (r1, r2) of least criterion among feasible cases, or None.  (A feasible case that
    did not converge still is a real gait at those radii, so its criterion counts, as in the
    radii report.)"""
    ok = [r for r in rows if r.feasible and r.criterion is not None]
    if not ok:
        return None
    best = min(ok, key=lambda r: r.criterion)  # type: ignore[arg-type, return-value]
    return best.r1, best.r2
