"""The notebooks run headless, top to bottom, with small settings (``ROLLINGKNEE_FAST=1``), no
display (``ROLLINGKNEE_DISPLAY`` unset: meshcat cells use the static page, no server), and a
kernel that is this interpreter (a kernelspec written to a temporary ``JUPYTER_PATH``, so that
it works from a clean ``pip install -e .[dev]`` venv without any registered kernel).

They are committed without outputs; this test checks that too.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
NAMES = ("01_model", "02_one_gait", "03_studies", "04_simulation")
KERNEL = "rollingknee-test-python"


@pytest.fixture(scope="module")
def kernel_env(tmp_path_factory):
    """A kernelspec for ``sys.executable`` in a temporary Jupyter data folder."""
    data = tmp_path_factory.mktemp("jupyter")
    spec = data / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "rollingknee tests", "language": "python",
    }))
    return data


@pytest.fixture
def run_notebook(kernel_env, tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_env))
    monkeypatch.setenv("ROLLINGKNEE_FAST", "1")
    monkeypatch.delenv("ROLLINGKNEE_DISPLAY", raising=False)
    monkeypatch.delenv("ROLLINGKNEE_STUDY_DIR", raising=False)
    monkeypatch.setenv("ROLLINGKNEE_NB_OUT", str(tmp_path / "out"))
    monkeypatch.delenv("MPLBACKEND", raising=False)  # ipykernel then picks its inline backend
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")

    def run(name: str | nbformat.NotebookNode, **env: str):
        """Execute the notebook ``name`` (or a notebook object) with ``env`` set."""
        for k, v in env.items():
            monkeypatch.setenv(k, v)
        nb = name if not isinstance(name, str) else nbformat.read(NOTEBOOKS / f"{name}.ipynb",
                                                                  as_version=4)
        client = nbclient.NotebookClient(nb, kernel_name=KERNEL, timeout=60,
                                         resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
        return nb

    return run


def _outputs(nb) -> tuple[str, list[dict]]:
    text, rich = [], []
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream":
                text.append(out["text"])
            elif "data" in out:
                text.append(out["data"].get("text/plain", ""))
                rich.append(out["data"])
    return "\n".join(text), rich


@pytest.mark.parametrize("name", NAMES)
def test_committed_without_outputs(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, name
    assert all(not c.outputs and c.execution_count is None for c in code), name


@pytest.mark.parametrize("name", NAMES)
def test_first_cell_pins_the_cpu_kernels(name, run_notebook, monkeypatch):
    """Each notebook's first code cell imports rollingknee before anything imports numpy, so
    that a fresh Jupyter kernel gets the kernels the command line gets (README, the same
    numbers on another machine): run alone in a kernel started without the two variables."""
    from rollingknee.cpu_kernels import PINNED_KERNELS, pin_cpu_kernels

    for var in (*PINNED_KERNELS, "ROLLINGKNEE_NATIVE_KERNELS"):
        monkeypatch.delenv(var, raising=False)
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    probe = nbformat.v4.new_code_cell(
        "import os\nprint({k: os.environ.get(k) for k in " + repr(tuple(PINNED_KERNELS)) + "})")
    nb.cells = [first, probe]
    expected: dict[str, str] = {}
    pin_cpu_kernels(expected, modules={})  # what this CPU gets in a fresh process
    text, _ = _outputs(run_notebook(nb))
    assert repr({k: expected.get(k) for k in PINNED_KERNELS}) in text


def test_01_model(run_notebook):
    nb = run_notebook("01_model")
    text, rich = _outputs(nb)
    assert "FAST = True, DISPLAY = False" in text
    assert "max |rod angle - γ| over 400 knees" in text
    assert "max |B_Γ - (dθ/dX)ᵀ|" in text
    assert "slip velocity at the contact" in text
    assert "left_knee_rolling" in text and "mimic left_knee" in text
    assert any("image/png" in d for d in rich)  # the γ plot
    html = [d["text/html"] for d in rich if "text/html" in d]
    assert html and "<iframe srcdoc=" in html[-1] and "MeshCat.Viewer" in html[-1]


def test_02_one_gait(run_notebook, tmp_path):
    nb = run_notebook("02_one_gait")
    text, rich = _outputs(nb)
    assert "criterion    C =" in text and "status" in text
    assert "14 files in" in text
    assert sum("image/png" in d for d in rich) >= 7
    html = [d["text/html"] for d in rich if "text/html" in d]
    assert html and "<iframe srcdoc=" in html[-1]
    out = tmp_path / "out"
    assert (out / "gait.json").is_file() and (out / "animation.html").is_file()
    assert (out / "figures" / "stick_diagram.png").is_file()


def test_03_studies_generates_a_tiny_table(run_notebook):
    nb = run_notebook("03_studies")
    text, rich = _outputs(nb)
    assert "no ROLLINGKNEE_STUDY_DIR" in text and "generated" in text and "(6 cases" in text
    assert "removing dry friction saves" in text
    assert "rolling saves" in text
    assert sum("image/png" in d for d in rich) >= 2
    assert "cases feasible" in text


def test_03_studies_reads_a_study_folder(run_notebook, tmp_path):
    folder = tmp_path / "study"
    (folder / "speed").mkdir(parents=True)
    header = ("study,speed,knee,r1,r2,friction,criterion,energy_per_meter,feasible,optimal,"
              "step_length,evaluations,wall_time,gait_file\n")
    rows = [
        "speed,0.2,rolling,0.05,0.05,dry,60.0,30.0,true,true,0.2,100,1.5,gaits/a.json",
        "speed,0.2,rolling,0.05,0.05,no-dry,9.0,4.5,true,true,0.2,100,1.5,gaits/b.json",
        "speed,0.5,rolling,0.05,0.05,dry,40.0,20.0,true,true,0.3,100,1.5,gaits/c.json",
        "speed,0.5,rolling,0.05,0.05,no-dry,20.0,10.0,true,true,0.3,100,1.5,gaits/d.json",
        "speed,0.5,revolute,0.0,0.0,dry,50.0,25.0,true,true,0.3,100,1.5,gaits/e.json",
    ]
    (folder / "speed" / "table.csv").write_text(header + "\n".join(rows) + "\n")
    nb = run_notebook("03_studies", ROLLINGKNEE_STUDY_DIR=str(folder))
    text, _ = _outputs(nb)
    assert f"5 rows read from {folder}" in text
    assert "generated" not in text
    assert "v = 0.20 m/s: removing dry friction saves 85 % of the energy" in text
    assert "v = 0.50 m/s: removing dry friction saves 50 % of the energy" in text
    assert "rolling 40.00 J/m, revolute 50.00 J/m, rolling saves +20 %" in text


def test_04_simulation(run_notebook, tmp_path):
    nb = run_notebook("04_simulation")
    text, rich = _outputs(nb)
    assert "outcome: walked 4 steps" in text and "criterion: simulated" in text
    assert "largest tracking error" in text and "replay:" in text
    assert sum("image/png" in d for d in rich) >= 5
    html = [d["text/html"] for d in rich if "text/html" in d]
    assert html and "<iframe srcdoc=" in html[-1]
    assert (tmp_path / "out" / "sim.json").is_file() and (tmp_path / "out" / "sim.html").is_file()
