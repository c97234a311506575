"""tools/make_docs.py: steps side by side, in order of priority, after their prerequisites."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def make_docs():
    spec = importlib.util.spec_from_file_location("make_docs", ROOT / "tools" / "make_docs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_docs"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules["make_docs"]


def _step(make_docs, name, seconds=0.3, code=0, after=()):
    """A step that appends its start and end times to events.jsonl in its folder."""
    script = (f"import json, time, sys; t = time.time(); time.sleep({seconds!r}); "
              f"open('events.jsonl', 'a').write(json.dumps([{name!r}, t, time.time()]) + '\\n'); "
              f"print('log of', {name!r}); sys.exit({code:d})")
    return make_docs.Step(name, (sys.executable, "-c", script), after=after)


def _events(folder: Path) -> dict[str, tuple[float, float]]:
    rows = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    return {name: (t0, t1) for name, t0, t1 in rows}


def test_steps_run_side_by_side_after_their_prerequisites(make_docs, tmp_path):
    """Two jobs: never more than two steps at once, a step only after its prerequisites, the
    first ones in the list first; each step's output in its log, its times reported."""
    steps = (_step(make_docs, "a", 0.6), _step(make_docs, "b", 0.2),
             _step(make_docs, "c", 0.2, after=("b",)), _step(make_docs, "d", 0.2))
    done = make_docs.run_steps(steps, 2, None, tmp_path / "logs", cwd=tmp_path,
                               echo=lambda _: None)
    assert {k: d["status"] for k, d in done.items()} == dict.fromkeys("abcd", "ok")
    ev = _events(tmp_path)
    assert ev["c"][0] >= ev["b"][1]  # after its prerequisite
    assert ev["a"][0] < ev["b"][1] and ev["b"][0] < ev["a"][1]  # a and b side by side
    for t in sorted(t0 for t0, _ in ev.values()):  # at most two at any start
        assert sum(t0 <= t < t1 for t0, t1 in ev.values()) <= 2
    assert ev["c"][0] < ev["d"][0]  # c, before d in the list, takes the first free job
    assert (tmp_path / "logs" / "c.log").read_text().strip() == "log of c"
    assert all(d["wall_s"] >= 0.2 and d["cpu_s"] >= 0.0 for d in done.values())


def test_a_failed_step_skips_what_needs_it_and_nothing_else(make_docs, tmp_path):
    steps = (_step(make_docs, "bad", 0.1, code=3), _step(make_docs, "next", 0.1, after=("bad",)),
             _step(make_docs, "later", 0.1, after=("next",)), _step(make_docs, "other", 0.1))
    done = make_docs.run_steps(steps, 1, None, tmp_path / "logs", cwd=tmp_path,
                               echo=lambda _: None)
    assert {k: d["status"] for k, d in done.items()} == {
        "bad": "failed", "next": "skipped", "later": "skipped", "other": "ok"}
    assert set(_events(tmp_path)) == {"bad", "other"}


def test_the_studies_get_one_worker_or_the_cluster(make_docs):
    steps = {s.name: s for s in make_docs.STEPS}
    assert make_docs.command(steps["families"], 2, None)[-2:] == ["--workers", "1"]
    assert make_docs.command(steps["all"], 2, None)[-2:] == ["--workers", "2"]
    assert make_docs.command(steps["regime"], 2, "tcp://h:1")[-2:] == ["--scheduler",
                                                                       "tcp://h:1"]
    assert make_docs.command(steps["robots"], 2, "tcp://h:1")[-2:] == ["--scheduler",
                                                                       "tcp://h:1"]
    # the demo's search runs on one worker beside study all's, cluster or not
    assert make_docs.command(steps["demo"], 2, "tcp://h:1")[-2:] == ["--workers", "1"]
    assert "--workers" not in make_docs.command(steps["model-figure"], 2, None)
    for s in make_docs.STEPS:  # every prerequisite is a step listed before it
        names = [t.name for t in make_docs.STEPS]
        assert all(names.index(a) < names.index(s.name) for a in s.after)


def test_bad_jobs_is_refused(make_docs, capsys):
    assert make_docs.main(["--jobs", "0"]) == 2
    assert "--jobs must be an integer >= 1" in capsys.readouterr().err
