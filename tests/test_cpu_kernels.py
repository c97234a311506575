"""The pinned CPU kernels (rollingknee.cpu_kernels): set before numpy loads, and only then."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from rollingknee.cpu_kernels import PINNED_KERNELS, pin_cpu_kernels

V3 = "processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma bmi2\n"
V2 = "processor\t: 0\nflags\t\t: fpu sse2 sse4_2 avx\n"


@pytest.fixture
def cpuinfo(tmp_path):
    def write(text: str) -> str:
        path = tmp_path / f"cpuinfo-{len(list(tmp_path.iterdir()))}"
        path.write_text(text)
        return str(path)

    return write


def test_an_avx2_cpu_gets_the_pinned_kernels(cpuinfo):
    env: dict[str, str] = {}
    assert pin_cpu_kernels(env, cpuinfo(V3), modules={})
    assert env == PINNED_KERNELS


def test_a_value_already_set_is_kept(cpuinfo):
    env = {"OPENBLAS_CORETYPE": "Sandybridge"}
    assert pin_cpu_kernels(env, cpuinfo(V3), modules={})
    assert env["OPENBLAS_CORETYPE"] == "Sandybridge"
    assert env["NPY_DISABLE_CPU_FEATURES"] == PINNED_KERNELS["NPY_DISABLE_CPU_FEATURES"]


@pytest.mark.parametrize("case", ["no avx2", "no cpuinfo", "numpy loaded", "turned off"])
def test_nothing_is_set_where_it_cannot_or_should_not_apply(cpuinfo, tmp_path, case):
    env = {"ROLLINGKNEE_NATIVE_KERNELS": "1"} if case == "turned off" else {}
    before = dict(env)
    path = (cpuinfo(V2) if case == "no avx2" else
            str(tmp_path / "absent") if case == "no cpuinfo" else cpuinfo(V3))
    modules = {"numpy": object()} if case == "numpy loaded" else {}
    assert not pin_cpu_kernels(env, path, modules=modules)
    assert env == before


def _child(code: str, **extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in PINNED_KERNELS}
    env.update(extra)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout)


NAMES = sorted(PINNED_KERNELS)
REPORT = ("import json, os; from threadpoolctl import threadpool_info; "
          f"print(json.dumps({{'env': {{k: os.environ.get(k) for k in {NAMES!r}}}, "
          "'blas': sorted({i.get('architecture') for i in threadpool_info()})}))")


@pytest.mark.skipif(not pin_cpu_kernels({}, modules={}), reason="not an x86-64-v3 CPU")
def test_importing_rollingknee_first_pins_openblas():
    """In a fresh interpreter: OpenBLAS then loads its Haswell kernels."""
    got = _child("import rollingknee, numpy, scipy.linalg; " + REPORT)
    assert got["env"] == PINNED_KERNELS
    assert got["blas"] == ["Haswell"]


def test_importing_numpy_first_changes_nothing():
    got = _child("import numpy, rollingknee; " + REPORT)
    assert got["env"] == {k: None for k in PINNED_KERNELS}
