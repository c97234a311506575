"""The command line, called as ``main([...])``: outputs, files, one-line errors, exit codes."""

from __future__ import annotations

import json

import pinocchio as pin
import pytest

from rollingknee.cli import main


def test_info(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "45.0000 kg" in out and "1.3900 m" in out and "nq = 9, nv = 9" in out
    assert "left_knee_rolling" in out


def test_info_revolute(capsys):
    assert main(["info", "--revolute"]) == 0
    out = capsys.readouterr().out
    assert "revolute" in out and "knee_rolling" not in out


def test_urdf_any_radii(tmp_path, capsys):
    out = tmp_path / "k.urdf"
    assert main(["urdf", "--r1", "0.03", "--r2", "0.07", "--out", str(out)]) == 0
    text = out.read_text()
    assert 'multiplier="2.33333' in text
    model = pin.buildModelFromUrdf(str(out), mimic=True)
    assert model.nq == 9


@pytest.mark.parametrize("argv, field", [
    (["urdf", "--r1", "-0.01", "--out", "x.urdf"], "--r1"),
    (["urdf", "--r2", "nan", "--out", "x.urdf"], "--r2"),
    (["urdf", "--r1", "0.2", "--r2", "0.2", "--out", "x.urdf"], "r1_m + knee.r2_m"),
    (["optimize", "--speed", "0", "--out", "x.json"], "speed"),
    (["optimize", "--speed", "nan", "--out", "x.json"], "speed"),
    (["optimize", "--speed", "9", "--out", "x.json"], "speed"),
    (["optimize", "--speed", "0.5", "--optimizer", "bfgs", "--out", "x.json"], "optimizer"),
    (["info", "--robot", "does-not-exist.toml"], "robot file"),
])
def test_bad_input_one_line_exit_2(argv, field, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert field in err
    assert not any(tmp_path.iterdir())  # nothing written


def test_broken_robot_file(tmp_path, capsys):
    bad = tmp_path / "robot.toml"
    bad.write_text("[robot]\nname = 'x'\n[geometry\n")
    assert main(["info", "--robot", str(bad)]) == 2
    assert "valid TOML" in capsys.readouterr().err


def test_failed_run_keeps_earlier_results(tmp_path, gait_path, capsys):
    out = tmp_path / "gait.json"
    out.write_bytes(gait_path.read_bytes())
    before = out.read_bytes()
    assert main(["optimize", "--speed", "-1", "--out", str(out)]) == 2
    assert out.read_bytes() == before


def test_show_and_corrupt_file(gait_path, tmp_path, capsys):
    assert main(["show", str(gait_path)]) == 0
    out = capsys.readouterr().out
    assert "criterion" in out and "J/m" in out and "optimal" in out
    broken = tmp_path / "broken.json"
    broken.write_text(gait_path.read_text()[:1000])
    assert main(["show", str(broken)]) == 2
    err = capsys.readouterr().err
    assert "broken.json" in err and err.strip().count("\n") == 0


def test_optimize_writes_gait_file(tmp_path, capsys):
    out = tmp_path / "g.json"
    rc = main(["optimize", "--speed", "0.5", "--starts", "1", "--samples", "81", "--quiet",
               "--no-dry-friction", "--out", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["feasible"] and doc["dry_friction"] is False
    assert doc["friction"]["cs"] == [0.0] * 6
    assert len(doc["samples"]["t"]) == 81
    assert "criterion" in capsys.readouterr().out


def test_optimize_interrupted_writes_best_so_far(tmp_path, ctrl_c_after, capsys):
    ctrl_c_after(60)
    out = tmp_path / "g.json"
    assert main(["optimize", "--speed", "0.5", "--quiet", "--samples", "61",
                 "--out", str(out)]) == 130
    doc = json.loads(out.read_text())
    assert doc["interrupted"] is True and doc["optimal"] is False


def test_module_entry_point():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "rollingknee", "--version"], capture_output=True,
                       text=True, check=False)
    assert r.returncode == 0 and "rollingknee" in r.stdout


def test_reduced_robot_through_every_command(tmp_path, capsys):
    """reduce -> info, urdf, optimize, show, plot with --robot (issue: any biped)."""
    robot = tmp_path / "talos.toml"
    assert main(["reduce", "talos_legs", "--out", str(robot)]) == 0
    assert main(["info", "--robot", str(robot)]) == 0
    assert "nq = 9" in capsys.readouterr().out
    urdf = tmp_path / "talos.urdf"
    assert main(["urdf", "--robot", str(robot), "--out", str(urdf)]) == 0
    assert pin.buildModelFromUrdf(str(urdf), mimic=True).nq == 9
    gait = tmp_path / "g.json"
    rc = main(["optimize", "--robot", str(robot), "--speed", "0.5", "--starts", "1",
               "--samples", "61", "--quiet", "--out", str(gait)])
    doc = json.loads(gait.read_text())
    assert rc == (0 if doc["feasible"] else 1)
    assert doc["robot"]["robot"]["name"] != "HYDROID"
    assert main(["plot", str(gait), "--out", str(tmp_path / "figs")]) == 0


def test_reduce_refuses_non_biped(tmp_path, capsys):
    assert main(["reduce", "panda", "--out", str(tmp_path / "p.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert "panda" in err and err.count("\n") == 0
    assert not (tmp_path / "p.toml").exists()
