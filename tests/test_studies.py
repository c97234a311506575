"""Studies on small grids: tables, figures, reports, resumption after a kill, workers, Dask."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from study_rows import report_text, study_row

from rollingknee.errors import GaitFileError, ParameterError
from rollingknee.studies import (
    TABLE_COLUMNS,
    Case,
    StudyRow,
    StudySettings,
    cases_for,
    read_table,
    run_study,
)
from rollingknee.studies.report import speed_gains
from rollingknee.studies.runner import run_chains

FAST = StudySettings(starts=1, samples=61)
SPEEDS = (0.4, 0.8)


def _without_time(rows):
    return [{k: v for k, v in dataclasses.asdict(r).items() if k != "wall_time"} for r in rows]


def _row(feasible: bool, criterion: float) -> StudyRow:
    """A table row with what donors() reads set to something meaningful."""
    return study_row(criterion, r1=0.05, r2=0.05, feasible=feasible)


@pytest.fixture(scope="module")
def speed_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("speed")
    res = run_study("speed", out, speeds=SPEEDS, settings=FAST, workers=2, progress=False)
    return out, res["speed"]


def test_speed_study_outputs(speed_study):
    out, rows = speed_study
    assert len(rows) == 4
    table = read_table(out / "speed" / "table.csv")
    assert [r["criterion"] for r in table] == [r["criterion"] for r in rows]
    with open(out / "speed" / "table.csv") as fh:
        assert tuple(next(csv.reader(fh))) == TABLE_COLUMNS
    for name in ("criterion_vs_speed", "dry_friction_gain"):
        assert (out / "speed" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in (out / "speed" / f"{name}.svg").read_bytes()[:500]
    report = (out / "speed" / "report.md").read_text()
    for v, g in speed_gains(rows):
        assert f"| {v:.2f} |" in report
        if g is not None:
            assert f"{100 * g:.1f}" in report
    # each row is its gait file's numbers
    for r in rows:
        doc = json.loads((out / r["gait_file"]).read_text())
        assert doc["criterion"] == r["criterion"] and doc["speed"] == r["speed"]
        assert doc["dry_friction"] == (r["friction"] == "dry")
        parts = r["criterion_joule"] + r["criterion_dry"] + r["criterion_viscous"]
        assert parts == pytest.approx(r["criterion"], rel=1e-9)
        assert (r["criterion_dry"] == 0.0) == (r["friction"] == "no-dry")


def test_dry_friction_costs_energy(speed_study):
    _, rows = speed_study
    for v, g in speed_gains(rows):
        assert g is not None and 0.0 < g < 1.0, (v, g)


def test_results_do_not_depend_on_workers(speed_study, tmp_path):
    _, rows2 = speed_study
    rows1 = run_study("speed", tmp_path, speeds=SPEEDS, settings=FAST, workers=1,
                      progress=False)["speed"]
    assert _without_time(rows1) == _without_time(rows2)


def test_rerun_reuses_finished_cases_and_recomputes_corrupt_ones(speed_study, tmp_path):
    out, rows = speed_study
    gaits = out / "gaits"
    stamp = {p.name: p.stat().st_mtime_ns for p in gaits.glob("*.json")}
    victim = sorted(gaits.glob("*.json"))[0]
    victim.write_text(victim.read_text()[:500])  # corrupt: must be recomputed, not trusted
    t0 = time.perf_counter()
    again = run_study("speed", out, speeds=SPEEDS, settings=FAST, workers=1,
                      progress=False)["speed"]
    assert time.perf_counter() - t0 < 30
    assert _without_time(again) == _without_time(rows)
    for p in gaits.glob("*.json"):
        if p != victim:
            assert p.stat().st_mtime_ns == stamp[p.name]
    json.loads(victim.read_text())  # valid again


def test_other_settings_are_not_reused(speed_study):
    from rollingknee.studies.cache import row_from_file

    out, _ = speed_study
    case = Case(0.4)
    path = out / "gaits" / f"{case.key}.json"
    assert row_from_file(path, case, FAST) is not None
    assert row_from_file(path, case, StudySettings(starts=2, samples=61)) is None
    assert row_from_file(path, Case(0.4, r1=0.06), FAST) is None


def test_another_folders_cases_are_reused_only_for_the_same_robot(speed_study, tmp_path,
                                                                  monkeypatch):
    """``reuse_from``: a matching case of another output folder is copied, byte for byte, not
    recomputed; the same case of another robot (case keys do not name the robot) is not."""
    from rollingknee.robot.params import default_robot_path
    from rollingknee.studies import runner

    out, rows = speed_study
    computed: list[Case] = []
    real = runner.run_case
    monkeypatch.setattr(runner, "run_case",
                        lambda case, *a: computed.append(case) or real(case, *a))
    here = tmp_path / "here"
    again = run_study("speed", here, speeds=SPEEDS, settings=FAST, workers=1, progress=False,
                      reuse_from=[out])["speed"]
    assert computed == [] and _without_time(again) == _without_time(rows)
    for p in (out / "gaits").glob("*.json"):
        assert (here / "gaits" / p.name).read_bytes() == p.read_bytes()
    heavier = tmp_path / "heavier.toml"  # HYDROïD with a heavier trunk: another robot
    text = default_robot_path().read_text()
    trunk = text.index("[trunk]")
    mass = text.index("mass_kg", trunk)
    line_end = text.index("\n", mass)
    heavier.write_text(text[:mass] + "mass_kg = 20.0" + text[line_end:])
    other = StudySettings(robot=str(heavier), starts=1, samples=61)
    case = Case(0.4)
    from rollingknee.studies.cache import row_from_file

    assert row_from_file(out / "gaits" / f"{case.key}.json", case, other) is None
    assert runner.reused_row(case, other, tmp_path / "foreign", [out]) is None
    with pytest.raises(ParameterError, match="--reuse"):  # a typo is not "nothing to reuse"
        run_study("speed", tmp_path / "typo", speeds=SPEEDS, settings=FAST, progress=False,
                  reuse_from=[tmp_path / "no-such-folder"])
    assert not (tmp_path / "typo").exists()


def test_a_file_of_another_constraint_set_is_not_reused(speed_study, tmp_path):
    """A gait file written before Ψ15 (its constraint list one block shorter) is another
    problem's optimum: recomputed, not reused."""
    from rollingknee.studies.cache import row_from_file

    out, _ = speed_study
    case = Case(0.4)
    doc = json.loads((out / "gaits" / f"{case.key}.json").read_text())
    doc["constraint_names"] = doc["constraint_names"][:-1]
    old = tmp_path / f"{case.key}.json"
    old.write_text(json.dumps(doc))
    assert row_from_file(old, case, FAST) is None


@pytest.mark.parametrize("edit", ["missing", "other"])
def test_a_file_whose_evidence_was_measured_otherwise_is_not_reused(speed_study, tmp_path,
                                                                      edit):
    """A gait file from before the KKT certificate (no active-set tolerances recorded) or with
    other ones: its "optimal" is not this code's, so it is recomputed, not reused."""
    from rollingknee.studies.cache import row_from_file

    out, _ = speed_study
    case = Case(0.4)
    doc = json.loads((out / "gaits" / f"{case.key}.json").read_text())
    assert row_from_file(out / "gaits" / f"{case.key}.json", case, FAST) is not None
    if edit == "missing":
        del doc["optimizer"]["kkt_active_tolerances"]
    else:
        doc["optimizer"]["kkt_active_tolerances"] = [1e-6]
    old = tmp_path / f"{case.key}.json"
    old.write_text(json.dumps(doc))
    assert row_from_file(old, case, FAST) is None


def test_killed_study_resumes_without_loss(tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "rollingknee", "study", "speed", "--speeds", "0.3,0.5,0.7",
           "--starts", "1", "--samples", "61", "--workers", "1", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and len(list((out / "gaits").glob("*.json"))) < 2:
            time.sleep(0.05)
        assert proc.poll() is None, "the study ended before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {p.name: p.read_bytes() for p in (out / "gaits").glob("*.json")}
    assert 2 <= len(done) < 6
    for text in done.values():
        json.loads(text)  # atomic writes: finished files are whole
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    rows = read_table(out / "speed" / "table.csv")
    assert len(rows) == 6 and all(r["criterion"] is not None for r in rows)
    for name, text in done.items():
        assert (out / "gaits" / name).read_bytes() == text  # reused, not recomputed
    assert not list((out / "gaits").glob(".*.tmp"))


def test_dask_cluster_on_loopback(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        res = run_study("speed", tmp_path, speeds=(0.4,), settings=FAST, scheduler=address,
                        progress=False)
        chain = [Case(0.4), Case(0.4, trajectory="joint-spline:k=3")]  # the families' runner
        chained = run_chains([chain], FAST, tmp_path / "chain", scheduler=address,
                             progress=False)
    rows = res["speed"]
    assert len(rows) == 2 and all(r["feasible"] for r in rows)
    local = run_study("speed", tmp_path / "local", speeds=(0.4,), settings=FAST, workers=1,
                      progress=False)["speed"]
    assert _without_time(local) == _without_time(rows)
    alone = run_chains([chain], FAST, tmp_path / "chain_local", workers=1, progress=False)
    assert _without_time(alone) == _without_time(chained)


def test_unreachable_scheduler_is_one_line_error(tmp_path):
    with pytest.raises(ParameterError, match="--scheduler"):
        run_study("speed", tmp_path, speeds=(0.4,), settings=FAST,
                  scheduler="tcp://127.0.0.1:9", progress=False)


def test_case_lists():
    assert len(cases_for("speed")) == 18
    radii = cases_for("radii")
    assert len(radii) >= 25 + 3 and len(set(radii)) == len(radii)
    assert any(c.r1 >= 0.2 for c in radii)
    knee = cases_for("knee", best_radii=(0.1, 0.02))
    assert {c.knee for c in knee} == {"rolling", "revolute"}
    assert len({c.key for c in cases_for("radii")}) == len(radii)
    with pytest.raises(ParameterError):
        cases_for("nothing")


def test_bad_grid_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="speeds"):
        run_study("speed", tmp_path, speeds=(-0.4,), settings=FAST, progress=False)
    with pytest.raises(ParameterError, match="workers"):
        run_study("speed", tmp_path, speeds=(0.4,), settings=FAST, workers=0, progress=False)


def _table_row(speed, r1, r2, c, feasible=True, friction="dry", knee="rolling"):
    return study_row(c, speed=speed, knee=knee, r1=r1, r2=r2, feasible=feasible,
                     friction=friction, shares=(0.2, 0.7, 0.1))


def test_radii_report_marks_infeasible_and_finds_optimum(tmp_path):
    rows = [_table_row(0.5, a, b, 40 + 10 * b - 5 * a) for a in (0.02, 0.06, 0.1)
            for b in (0.02, 0.06, 0.1)]
    rows[0] = _table_row(0.5, 0.02, 0.02, 1.0, feasible=False)  # cheapest, but infeasible
    text = report_text("radii", rows, tmp_path, ["criterion_radii_map"])
    assert "**1 infeasible**" in text
    assert "optimum lies at r1 = 0.1 m, r2 = 0.02 m" in text
    assert "Energy falls when r1 > r2" in text
    assert "dry friction is 70 %" in text


def test_read_table_rejects_foreign_csv(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(GaitFileError, match="not a rollingknee study table"):
        read_table(p)


def test_cli_study(tmp_path, capsys):
    from rollingknee.cli import main

    rc = main(["study", "speed", "--speeds", "0.4", "--starts", "1", "--samples", "61",
               "--workers", "1", "--quiet", "--out", str(tmp_path)])
    assert rc == 0
    assert "report.md" in capsys.readouterr().out
    assert main(["study", "speed", "--speeds", "0.4,-1", "--quiet", "--out", str(tmp_path)]) == 2


@pytest.mark.slow
def test_full_studies_default_resolution(tmp_path):
    """`study all` at its default resolution: every case feasible, the paper's trends checked."""
    res = run_study("all", tmp_path, progress=False)
    assert len(res["speed"]) == 18 and len(res["radii"]) >= 28
    assert all(r["feasible"] for rows in res.values() for r in rows)
    gains = [g for _, g in speed_gains(res["speed"])]
    assert gains[0] > gains[-1]  # dry friction's share falls with speed


def test_exact_optimizer_studies_compute_a_case_once(speed_study):
    """With the exact-derivative default, a case is one pass-1 file that every study reads: the
    radii study's cell at the speed study's speed is the same file and the same number."""
    out, rows = speed_study
    for r in rows:
        assert r["gait_file"].startswith("gaits/")
        opt = json.loads((out / r["gait_file"]).read_text())["optimizer"]
        assert opt["name"] == "slsqp" and "warm_starts" not in opt
        assert opt["search_samples"] == 31 and opt["kkt_residual"] is not None
    radii = run_study("radii", out, speeds=[0.4], radii=[0.05], flat_r1=[], settings=FAST,
                      workers=1, progress=False, figures=False)["radii"]
    (cell,) = radii
    (same,) = [r for r in rows if r["speed"] == 0.4 and r["friction"] == "dry"]
    assert cell.gait_file == same["gait_file"] and cell.criterion == same["criterion"]


def test_second_pass_is_warm_started_and_never_worse(tmp_path):
    """Optimizers without exact derivatives (here slsqp-fd) get the second, warm-started pass."""
    from rollingknee.studies import run_cases

    settings = dataclasses.replace(FAST, optimizer="slsqp-fd", dry_friction_rule="sampled",
                                   trajectory="spline")
    # 0.5 and 0.8 m/s: both pass-1 optima feasible, so each is the other's donor (at 0.4 m/s
    # this coarse setting's optimum dips 1 µm below the ground between samples: no donor)
    cases = [Case(0.5), Case(0.8)]
    rows = run_cases(cases, settings, tmp_path, workers=1, progress=False, study="speed")
    for r in rows:
        doc = json.loads((tmp_path / r.gait_file).read_text())
        opt = doc["optimizer"]
        assert r.gait_file.startswith("speed/gaits/")
        assert len(opt["warm_starts"]) >= 1
        assert doc["criterion"] <= opt["pass1_criterion"] + 1e-12
        first = json.loads((tmp_path / "gaits" / Path(r.gait_file).name).read_text())
        assert first["criterion"] == opt["pass1_criterion"]


def test_donors_are_related_feasible_cases():
    from rollingknee.studies import donors

    rows = {Case(0.5, r1=a, r2=b): _row(a != 0.06, 40 + a - b)
            for a in (0.02, 0.06, 0.1) for b in (0.02, 0.1)}
    rows[Case(0.5, r1=0.02, r2=0.02, dry_friction=False)] = _row(True, 1.0)
    chosen = donors(Case(0.5, r1=0.02, r2=0.02), rows)
    assert len(chosen) == 3
    assert all(c.dry_friction and c.r1 != 0.06 and c != Case(0.5, r1=0.02, r2=0.02)
               for c in chosen)
    crit = [rows[c]["criterion"] for c in chosen]
    assert crit == sorted(crit)
    # a lone case at its speed borrows from the same knee at the nearest speeds
    speed_rows = {Case(v): _row(True, 40.0) for v in (0.2, 0.4, 0.6, 0.9)}
    assert donors(Case(0.4), speed_rows) == [Case(0.2), Case(0.6), Case(0.9)]


def test_default_grids_scale_with_the_robot(tmp_path):
    from rollingknee.robot.params import dump_robot_toml, load_robot
    from rollingknee.studies import DEFAULT_RADII, default_grids

    ref, grid, flat = default_grids(None)
    assert ref == (0.05, 0.05) and grid == list(DEFAULT_RADII)
    small = load_robot()
    small = small.__class__(**{**small.__dict__, "tibia_length_m": 0.17, "thigh_length_m": 0.17,
                               "r1_m": 0.02, "r2_m": 0.02})
    p = tmp_path / "small.toml"
    p.write_text(dump_robot_toml(small))
    ref, grid, flat = default_grids(str(p))
    assert ref == (0.02, 0.02)
    assert max(grid) * 2 < 0.17 and max(flat) + 0.02 < 0.17


def test_small_knee_study_runs_radii_then_compares(tmp_path):
    """The knee study on a 2 x 2 radius grid at one speed: best radii found, gains reported."""
    res = run_study("knee", tmp_path, speeds=(0.4,), radii=(0.03, 0.08), flat_r1=(),
                    settings=FAST, workers=2, progress=False)
    radii, knee = res["radii"], res["knee"]
    assert len(radii) == 5 and all(r["speed"] == 0.4 for r in radii)  # grid + reference
    best = min((r for r in radii if r["feasible"]), key=lambda r: r["criterion"])
    kinds = {(r["knee"], r["r1"], r["r2"]) for r in knee}
    assert ("revolute", 0.0, 0.0) in kinds and ("rolling", 0.05, 0.05) in kinds
    if (best["r1"], best["r2"]) != (0.05, 0.05):
        assert ("rolling", best["r1"], best["r2"]) in kinds
    report = (tmp_path / "knee" / "report.md").read_text()
    assert "gain over revolute" in report
    assert (tmp_path / "radii" / "criterion_radii_map.png").exists()
