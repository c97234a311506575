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
    (["optimize", "--speed", "0.5", "--trajectory", "bezier:M=2", "--out", "x.json"], "M = 2"),
    (["optimize", "--speed", "0.5", "--trajectory", "joint-spline:k=1", "--out", "x.json"],
     "k = 1"),
    (["study", "radii", "--trajectory", "joint-spline:k=x", "--out", "s"], "--trajectory"),
    (["study", "radii-map", "--radii", "", "--out", "s"], "--radii"),
    (["study", "families", "--speeds", "", "--out", "s"], "--speeds"),
    (["optimize", "--speed", "0.5", "--workers", "0", "--out", "x.json"], "workers"),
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


def test_the_command_line_starts_without_scipys_solvers():
    """Building every command's parser imports no SciPy interpolation, ODE or optimization
    module (0.7 s of every command's start): the commands that need them import them."""
    import subprocess
    import sys

    code = ("import sys; from rollingknee.cli.main import build_parser; build_parser(); "
            "print(sorted(m for m in ('scipy.interpolate', 'scipy.integrate', 'scipy.optimize', "
            "'scipy.stats') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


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


# -- knee profiles: bad input, info, self-contained URDF -------------------------------------------
def _knee_inputs(folder) -> None:
    """The CSV files the bad-knee cases name, in ``folder``."""
    import math

    import numpy as np

    def write(name, xz):
        rows = "\n".join(f"{x!r},{z!r}" for x, z in np.asarray(xz).tolist())
        (folder / name).write_text("x_m,z_m\n" + rows + "\n", encoding="utf-8")

    def condyle(n):
        th = np.linspace(-2.9, 1.0, n)
        return np.stack([0.05 * np.sin(th), 0.035 * (1.0 - np.cos(th))], axis=1)

    x = np.linspace(-0.1, 0.05, 40)
    write("coarse.csv", condyle(12))
    write("inflection.csv", np.stack([x, 0.5 * x**2 + 3 * x**3], axis=1))
    a = np.linspace(-0.8 * math.pi, 0.8 * math.pi, 20001)  # an alpha: turns 1.6π, crosses itself
    rho = 0.002 + 0.02 * a**2
    da = np.diff(a)
    xs = np.concatenate([[0.0], np.cumsum(0.5 * da * (rho[1:] * np.cos(a[1:])
                                                      + rho[:-1] * np.cos(a[:-1])))])
    zs = np.concatenate([[0.0], np.cumsum(0.5 * da * (rho[1:] * np.sin(a[1:])
                                                      + rho[:-1] * np.sin(a[:-1])))])
    write("loop.csv", (np.stack([xs, zs], axis=1) - [xs[10000], zs[10000]])[::200])
    (folder / "malformed.csv").write_text("x_m,z_m\n0,0\n1,zero\n", encoding="utf-8")
    (folder / "header.csv").write_text("x,z\n0,0\n1,1\n", encoding="utf-8")
    (folder / "empty.csv").write_text("x_m,z_m\n", encoding="utf-8")
    (folder / "binary.csv").write_bytes(b"\xff\xfe\x00\x81")


BAD_KNEES = [  # (knee options, the field named, a piece of the valid range)
    (["--knee", "flat:r2=0"], "--knee flat:r2", "> 0"),
    (["--knee", "flat:r2=-0.05"], "--knee flat:r2", "> 0"),
    (["--knee", "flat:r2=abc"], "--knee", "flat:r2=R"),
    (["--knee", "circle:r1=0,r2=0.05"], "knee.r1_m", "> 0"),
    (["--knee", "ellipse:a=0.06,b=0"], "ellipse.b_m", "> 0"),
    (["--knee", "ellipse:a=-0.06,b=0.04"], "ellipse.a_m", "> 0"),
    (["--knee", "arcs:radii=0.02/-0.04,angles=-2.8/-0.4/0.5"], "arcs.radii_m", "> 0"),
    (["--knee", "profile:femur=circle:r=0.05;tibia=circle:r=0"], "--knee tibia circle.radius_m",
     "> 0"),
    (["--knee", "ellipse:a=0.6,b=0.4"], "contact.femur_length_m", "does not fit the segment"),
    (["--knee", "ellipse:a=1e300,b=0.04"], "--knee", "profile sizes"),
    (["--knee", "profile:femur=circle:r=0.05;tibia=line:half_length=0.001"], "contact.tibia",
     "covering the contact's excursion"),
    (["--knee", "flat:r2=0.05", "--slide", "1.5"], "--slide", "[0, 1]"),
    (["--knee", "flat:r2=0.05", "--slide", "-0.1"], "--slide", "[0, 1]"),
    (["--knee", "circle:r1=0.05,r2=0.05", "--slide", "nan"], "--slide", "[0, 1]"),
    (["--knee", "profile:femur=circle:r=0.05;tibia=line;slide=2"], "--knee slide", "[0, 1]"),
    (["--knee", "flat:r2=0.05", "--knee-ratio", "0"], "--knee-ratio", "[0.05, 20]"),
    (["--knee", "points:file=missing.csv"], "points.file", "a CSV file"),
    (["--knee", "points:file=malformed.csv"], "points.file", "a CSV file"),
    (["--knee", "points:file=header.csv"], "points.file", "header x_m,z_m"),
    (["--knee", "points:file=binary.csv"], "points.file", "a CSV file"),
    (["--knee", "points:file=empty.csv"], "points.source", "at least 6"),
    (["--knee", "points:file=coarse.csv"], "points.source", "fine enough"),
    (["--knee", "points:file=inflection.csv"], "points.source", "convex"),
    (["--knee", "points:file=loop.csv"], "points.source", "does not cross itself"),
    (["--knee", "arcs:radii=0.3/0.01/0.3,angles=-2.5/-2.2/2.2/2.5"], "arcs.angles_rad",
     "do not cross themselves"),
    (["--knee", "profile:femur=line;tibia=line"], "knee", "curved"),
    (["--knee", "hexagon"], "--knee", "flat:r2=R"),
]


@pytest.mark.parametrize("command", [
    ["optimize", "--speed", "0.5", "--quiet", "--out", "out.json"],
    ["urdf", "--out", "out.json"],
], ids=["optimize", "urdf"])
@pytest.mark.parametrize("knee, field, valid", BAD_KNEES,
                         ids=[" ".join(k[1:]) for k, _, _ in BAD_KNEES])
def test_bad_knee_is_one_line_exit_2_nothing_written(command, knee, field, valid, tmp_path,
                                                     monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _knee_inputs(tmp_path)
    earlier = b'{"earlier": "results"}\n'
    (tmp_path / "out.json").write_bytes(earlier)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(command + knee) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err and err.startswith("rollingknee: ")
    assert f"{field} = " in err and valid in err, err
    assert (tmp_path / "out.json").read_bytes() == earlier  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing else written


def test_info_describes_a_profiled_knee(capsys):
    spec = "profile:femur=ellipse:a=0.06,b=0.04;tibia=circle:r=0.1;slide=0.5"
    assert main(["info", "--knee", spec]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ")}
    assert "ellipse:a=0.06,b=0.04" in lines["femur"] and "k(0) = 11.11 1/m" in lines["femur"]
    assert "circle:r=0.1" in lines["tibia"] and "radius 0.1 m" in lines["tibia"]
    assert "κ = 0.5" in lines["slide"]
    assert "n = dθ/dφ = 0.6897 (default" in lines["ratio"]  # 11.11/(11.11 + 0.5·10)
    assert "φ ∈ [0, 2.5] rad" in lines["flexion"] and "θ = n φ ∈ [0, 1.724] rad" in (
        lines["flexion"])
    assert "nq = 13, nv = 13" in out and "left_knee_pitch" in out
    assert main(["info", "--knee", "flat:r2=0.05", "--knee-ratio", "0.8"]) == 0
    out = capsys.readouterr().out
    assert "n = dθ/dφ = 0.8000 (given; the default would be 1)" in out and ": flat" in out


def test_urdf_of_a_points_knee_needs_no_csv(tmp_path, params, monkeypatch, capsys):
    """``urdf --knee points:file=...``: the URDF alone rebuilds the knee once the CSV is gone;
    ``info`` names the file and its points."""
    import numpy as np

    from rollingknee.knee import parse_knee
    from rollingknee.robot.biped import Biped

    monkeypatch.chdir(tmp_path)
    th = np.linspace(-2.9, 1.0, 80)
    rows = zip((0.05 * np.sin(th)).tolist(), (0.035 * (1.0 - np.cos(th))).tolist())
    (tmp_path / "c.csv").write_text("x_m,z_m\n" + "\n".join(f"{x!r},{z!r}" for x, z in rows))
    assert main(["info", "--knee", "points:file=c.csv"]) == 0
    assert "c.csv (80 points" in capsys.readouterr().out
    assert main(["urdf", "--knee", "points:file=c.csv", "--slide", "0.9", "--out", "k.urdf"]) == 0
    knee = parse_knee("points:file=c.csv", slide=0.9)
    (tmp_path / "c.csv").unlink()
    biped = Biped.from_urdf_xml((tmp_path / "k.urdf").read_text(encoding="utf-8"), params)
    assert biped.knee == knee and biped.model.nq == 13
