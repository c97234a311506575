"""Figures of a gait file: every figure as PNG and SVG, their content (data drawn, titles, units,
pixels), the stick diagram's geometry, atomic and reproducible writes, the ``plot`` command."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from rollingknee import cli
from rollingknee.errors import GaitFileError, ParameterError
from rollingknee.gait.file import GaitFile, load_gait
from rollingknee.viz.plots import (
    FIGURES,
    fig_stick_diagram,
    fig_zmp,
    figure_data,
    gait_figures,
    plot_gait,
    stick_points,
)


@pytest.fixture(scope="module")
def gait_path(small_gait_path) -> Path:
    return small_gait_path


@pytest.fixture(scope="module")
def gait(gait_path) -> GaitFile:
    return load_gait(gait_path)


@pytest.fixture(scope="module")
def written(gait, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return out, plot_gait(gait, out)


@pytest.fixture
def run_cli():
    return cli.main


def _svg_text(path: Path) -> str:
    """The SVG source: matplotlib writes every text as an XML comment beside its glyph paths."""
    return path.read_text(encoding="utf-8")


def test_every_figure_as_png_and_svg(written):
    out, paths = written
    assert [p.name for p in paths] == [f"{n}.{ext}" for n in FIGURES for ext in ("png", "svg")]
    assert all(p.parent == out for p in paths)
    assert not list(out.glob(".*"))  # no temporary file left by the atomic writes
    for p in paths:
        if p.suffix == ".png":
            with Image.open(p) as im:
                assert im.format == "PNG"
                assert im.width >= 600 and im.height >= 400
                rgb = np.asarray(im.convert("RGB"))
            # a drawn figure, not a blank canvas: ink and several colours
            ink = (rgb.sum(axis=2) < 600).mean()
            assert ink > 0.01, (p.name, ink)
            packed = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) \
                | rgb[..., 2]
            assert len(np.unique(packed)) > 50
        else:
            root = ET.parse(p).getroot()
            assert root.tag.endswith("svg")
            assert root.attrib["width"].endswith("pt")


@pytest.mark.parametrize("name, texts", [
    ("joint_angles", ["Joint angles", "θ [deg]", "time t [s]", "right_ankle", "left_hip"]),
    ("torques", ["Γm", "torque [N·m]", "time t [s]"]),
    ("ground_reaction", ["F1x [N]", "F1z [N]", "Cy [N·m]"]),
    ("zmp", ["Zero-moment point", "heel", "toe", "[m]"]),
    ("swing_clearance", ["swing heel", "swing toe", "[mm]"]),
    ("joint_power", ["[W]", "total"]),
    ("stick_diagram", ["Stick diagram", "x [m]", "z [m]", "time t [s]", "r1", "r2"]),
])
def test_titles_and_units(written, name, texts):
    out, _ = written
    svg = _svg_text(out / f"{name}.svg")
    for text in texts:
        assert text in svg, (name, text)
    assert "HYDROID" in svg and "v = 0.5 m/s" in svg


def test_zmp_figure_draws_the_file_data_and_the_foot(gait):
    fig = fig_zmp(gait)
    ax = fig.axes[0]
    ys = {line.get_label(): np.asarray(line.get_ydata(), dtype=float) for line in ax.lines}
    np.testing.assert_allclose(ys["ZMP x"], gait.samples["zmp_x"])
    heel, toe = gait["foot"]["heel"], gait["foot"]["toe"]
    heel_line = next(v for k, v in ys.items() if k.startswith("heel"))
    toe_line = next(v for k, v in ys.items() if k.startswith("toe"))
    assert heel_line[0] == pytest.approx(-heel) and toe_line[0] == pytest.approx(toe)
    lo, hi = ax.get_ylim()
    assert lo < -heel and hi > toe  # both bounds are in view


def test_other_figures_draw_the_file_data(gait):
    figs = gait_figures(gait)
    assert set(figs) == set(FIGURES)
    s = gait.samples
    # joint angles in degrees, in the order of doc["joint_names"]
    names = gait["joint_names"]
    cfg = gait["configuration_names"]
    for ax, name in zip(figs["joint_angles"].axes, names):
        assert ax.get_title() == name
        np.testing.assert_allclose(ax.lines[0].get_ydata(), np.degrees(s["q"][:, cfg.index(name)]))
    for i, ax in enumerate(figs["torques"].axes):
        np.testing.assert_allclose(ax.lines[0].get_ydata(), s["torque"][:, i])
        np.testing.assert_allclose(ax.lines[1].get_ydata(), s["motor_torque"][:, i])
    for i, ax in enumerate(figs["ground_reaction"].axes):
        np.testing.assert_allclose(ax.lines[0].get_ydata(), s["grf"][:, i])
    total = next(ln for ln in figs["joint_power"].axes[0].lines if ln.get_label() == "total")
    np.testing.assert_allclose(total.get_ydata(), (s["torque"] * s["theta_dot"]).sum(axis=1))
    clear = {ln.get_label(): ln for ln in figs["swing_clearance"].axes[0].lines}
    np.testing.assert_allclose(clear["swing toe"].get_ydata(), 1000 * s["swing_toe_z"])


def test_stick_points_geometry(gait):
    """The points come from Pinocchio frames of the file's model and obey the robot's geometry:
    segment lengths, C1C2 = r1 + r2, the stance foot flat at O0."""
    p = gait.robot
    r1, r2 = gait["r1"], gait["r2"]
    frames = stick_points(gait, 10)
    assert len(frames) == 10
    t = np.array([float(f["t"]) for f in frames])
    assert t[0] == gait.samples["t"][0] and t[-1] == gait.samples["t"][-1]
    stance = gait["stance_side"]
    swing = "left" if stance == "right" else "right"
    for f in frames:
        assert np.linalg.norm(f["N"] - f["H"]) == pytest.approx(p.trunk_length_m)
        for s in ("left", "right"):
            np.testing.assert_allclose(f[f"{s}_hip"], f["H"], atol=1e-12)  # planar: same point
            assert np.linalg.norm(f[f"{s}_C2"] - f[f"{s}_hip"]) == pytest.approx(
                p.thigh_length_m - r2)
            assert np.linalg.norm(f[f"{s}_C1"] - f[f"{s}_C2"]) == pytest.approx(r1 + r2)
            assert np.linalg.norm(f[f"{s}_A"] - f[f"{s}_C1"]) == pytest.approx(
                p.tibia_length_m - r1)
            assert np.linalg.norm(f[f"{s}_toe"] - f[f"{s}_heel"]) == pytest.approx(
                p.foot.length_m)
        np.testing.assert_allclose(f[f"{stance}_heel"], [-p.foot.heel_m, 0.0], atol=1e-9)
        np.testing.assert_allclose(f[f"{stance}_toe"], [p.foot.toe_m, 0.0], atol=1e-9)
        np.testing.assert_allclose(f[f"{stance}_A"], [0.0, p.foot.ankle_height_m], atol=1e-9)
    # the swing ankle moves from behind to in front of the stance foot: more than one step
    assert frames[-1][f"{swing}_A"][0] - frames[0][f"{swing}_A"][0] > gait["step_length"]
    # the hip advances by exactly one step length (q(T) is q(0), legs swapped, shifted by d)
    assert frames[-1]["H"][0] - frames[0]["H"][0] == pytest.approx(gait["step_length"], abs=1e-6)
    with pytest.raises(ParameterError):
        stick_points(gait, 0)


def test_stick_diagram_draws_each_instant_with_knee_circles(gait):
    fig = fig_stick_diagram(gait, instants=7)
    assert len(fig.axes) == 2  # the diagram and its colour bar: no knee close-ups for circles
    ax = fig.axes[0]
    assert not [ln for ln in ax.lines if (ln.get_gid() or "").endswith("profile_0")]
    trunks = [ln for ln in ax.lines if ln.get_linewidth() == 3.0]
    assert len(trunks) == 7
    circles = [c for c in ax.patches if type(c).__name__ == "Circle"]
    assert len(circles) == 7 * 4  # two knees, two cylinders each
    assert sorted({round(c.radius, 6) for c in circles}) == sorted({gait["r1"], gait["r2"]})
    png = figure_data(fig, "png")
    rgb = np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(int)
    # viridis' first (dark purple) and last (yellow) colours: the first and last instants
    for color in ((68, 1, 84), (253, 231, 37)):
        near = (np.abs(rgb - np.array(color)).sum(axis=2) < 40).sum()
        assert near > 100, (color, near)


def test_svg_is_reproducible(gait):
    fig = fig_zmp(gait)
    assert figure_data(fig, "svg") == figure_data(fig, "svg")
    assert b"<dc:date>" not in figure_data(fig, "svg")
    with pytest.raises(ParameterError):
        figure_data(fig, "gif")


def test_bad_inputs(tmp_path, gait):
    with pytest.raises(GaitFileError, match="no such gait file"):
        plot_gait(tmp_path / "missing.json", tmp_path / "out")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ParameterError, match="out_dir"):
        plot_gait(gait, tmp_path / "file")
    one = {k: v[:1] for k, v in gait.samples.items()}
    with pytest.raises(GaitFileError, match="no samples"):
        plot_gait(GaitFile(path="x.json", doc=gait.doc, samples=one, impact=gait.impact),
                  tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_cli_plot_default_folder(run_cli, gait_path, tmp_path, capsys):
    copy = tmp_path / "g.json"
    copy.write_bytes(gait_path.read_bytes())
    assert run_cli(["plot", str(copy)]) == 0
    out = tmp_path / "g_figures"
    assert f"wrote {2 * len(FIGURES)} files to {out}" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{n}.{e}" for n in FIGURES for e in ("png", "svg"))


def test_cli_plot_errors(run_cli, gait_path, tmp_path, capsys):
    copy = tmp_path / "g.json"
    copy.write_text(gait_path.read_text()[:-200])  # truncated
    assert run_cli(["plot", str(copy), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "not valid JSON" in err and len(err.strip().splitlines()) == 1
    assert run_cli(["plot", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert "no such gait file" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
