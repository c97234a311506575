"""`make docs`: the README's figures and tables, independent steps side by side.

    .venv/bin/python tools/make_docs.py [--jobs N] [--scheduler tcp://HOST:PORT] [--logs DIR]

Steps (:data:`STEPS`), each a command whose output goes to ``DIR/<step>.log`` (default
``out/logs``): the model figure, the demo gait and its strip; ``study all`` (speed, radii, knee:
the cases the other studies share, on every worker); then the other studies and the robots
table, each on one worker, ``--jobs`` of them at a time (default: the cores), the longest first;
then the studies' figures are copied to ``docs/studies``.  Side by side, no core idles while a
study finishes its last cases (measured, the whole saves nothing beyond the machine's variance:
the studies' CPU time is what it is; see the README).  Results do not depend on this: each
case is deterministic, and the steps after ``study all`` share only its cases, which they
reuse, and two hinge cases of ``profiles`` and ``transmission`` (should both compute one at
once, they write the same numbers, atomically).  With ``--scheduler`` every study runs its cases
on the Dask cluster.

Resumable as each study is (finished cases are reused).  A failed step stops no step already
running; the steps that need it are skipped; the exit status is 1 and the failures are named,
with the end of their logs.  Prints each step's wall and CPU time (its processes' and their
workers') at the end, and writes them to ``DIR/times.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
STUDY = (PY, "-m", "rollingknee", "study", "--out", "out/studies")
#: The studies whose figures the README shows (copied to docs/studies).
FIGURE_STUDIES = ("speed", "radii", "knee", "profiles", "transmission", "families", "regime",
                  "radii-map")


#: ``Step.workers`` for a step that runs alone: as many workers as jobs.
ALL = 0


@dataclass(frozen=True)
class Step:
    """A command (``argv``, run in the repository), after the steps ``after``; ``workers``: its
    ``--workers`` (None: it takes none; :data:`ALL`: the jobs); ``cluster``: a study, whose
    cases go to ``--scheduler`` when there is one."""

    name: str
    argv: tuple[str, ...]
    after: tuple[str, ...] = ()
    workers: int | None = None
    cluster: bool = False


def _study(name: str, workers: int = 1) -> Step:
    after = () if name == "all" else ("all",)
    return Step(name, (*STUDY, name), after=after, workers=workers, cluster=True)


#: In order of priority: the two longest first, then so that two jobs end together (by the
#: latest runs' CPU seconds, families 675, regime 529, radii-map 400, robots 332, profiles 239,
#: transmission 69: the two jobs take families, radii-map, transmission and regime, robots,
#: profiles, 1 144 and 1 100 s; longest first, 1 076 and 1 168 s).
STEPS: tuple[Step, ...] = (
    _study("all", workers=ALL),
    Step("model-figure", (PY, "tools/make_model_figure.py")),
    # one worker: its search starts would fork beside study all's workers
    Step("demo", (PY, "-m", "rollingknee", "demo", "--quiet", "--out", "out/demo"), workers=1),
    Step("strip", (PY, "tools/make_strip.py", "--gait", "out/demo/gait.json", "--out", "docs"),
         after=("demo",)),
    _study("families"),
    _study("regime"),
    Step("robots", (PY, "tools/robots_table.py", "--out", "out/robots", "--reuse",
                    "out/studies"), after=("all",), workers=1, cluster=True),
    _study("radii-map"),
    _study("profiles"),
    _study("transmission"),
)


@dataclass
class _Run:
    step: Step
    proc: subprocess.Popen
    start: float


def command(step: Step, jobs: int, scheduler: str | None) -> list[str]:
    """The step's command line with its workers or the cluster."""
    argv = list(step.argv)
    if scheduler and step.cluster:
        argv += ["--scheduler", scheduler]
    elif step.workers is not None:
        argv += ["--workers", str(jobs if step.workers == ALL else step.workers)]
    return argv


def run_steps(steps: tuple[Step, ...], jobs: int, scheduler: str | None, logs: Path,
              cwd: Path = ROOT, echo=print) -> dict[str, dict]:
    """Run ``steps`` (at most ``jobs`` at a time, in order of priority as they become ready);
    returns, per step, its status ("ok", "failed" or "skipped"), wall and CPU seconds.  Ctrl-C
    reaches the running steps (each stops as its command does on Ctrl-C) and is raised here once
    they have ended."""
    logs.mkdir(parents=True, exist_ok=True)
    todo, running, out = list(steps), {}, {}
    t0 = time.perf_counter()

    def say(text: str) -> None:
        echo(f"[{time.perf_counter() - t0:6.0f} s] {text}")

    while todo or running:
        for step in list(todo):  # the steps whose prerequisites failed never run
            if any(out.get(a, {}).get("status") in ("failed", "skipped") for a in step.after):
                todo.remove(step)
                out[step.name] = {"status": "skipped", "wall_s": 0.0, "cpu_s": 0.0}
                say(f"{step.name}: skipped (it needs {', '.join(step.after)})")
        ready = [s for s in todo if all(out.get(a, {}).get("status") == "ok" for a in s.after)]
        for step in ready[: max(jobs - len(running), 0)]:
            todo.remove(step)
            log = logs / f"{step.name}.log"
            with open(log, "wb") as f:
                proc = subprocess.Popen(command(step, jobs, scheduler), cwd=cwd, stdout=f,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            running[proc.pid] = _Run(step, proc, time.perf_counter())
            say(f"{step.name}: started (log {log})")
        if not running:
            continue
        try:
            pid, status, usage = os.wait4(-1, 0)  # its rusage: the step's and its workers'
        except KeyboardInterrupt:
            for run in running.values():
                run.proc.wait()
            raise
        run = running.pop(pid, None)
        if run is None:
            continue
        run.proc.returncode = code = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - run.start
        out[run.step.name] = {"status": "ok" if code == 0 else "failed", "wall_s": round(wall, 1),
                              "cpu_s": round(usage.ru_utime + usage.ru_stime, 1)}
        say(f"{run.step.name}: {'done' if code == 0 else f'FAILED (exit {code})'} in {wall:.0f} s")
    return out


def copy_figures(root: Path = ROOT) -> int:
    """The studies' figures into docs/studies; returns how many."""
    dest = root / "docs" / "studies"
    dest.mkdir(parents=True, exist_ok=True)
    n = 0
    for study in FIGURE_STUDIES:
        for png in sorted((root / "out" / "studies" / study).glob("*.png")):
            shutil.copy2(png, dest / png.name)
            n += 1
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="steps at a time (default: the cores)")
    ap.add_argument("--scheduler", help="run the studies' cases on this Dask scheduler")
    ap.add_argument("--logs", default="out/logs", help="folder of the steps' logs")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        print(f"make_docs: --jobs must be an integer >= 1 (got {args.jobs})", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    logs = ROOT / args.logs
    try:
        done = run_steps(STEPS, args.jobs, args.scheduler, logs)
    except KeyboardInterrupt:
        print("make_docs: interrupted; rerun to resume (finished cases are reused)",
              file=sys.stderr)
        return 130
    failed = [name for name, d in done.items() if d["status"] == "failed"]
    total = time.perf_counter() - t0
    if not failed:
        print(f"{copy_figures()} figures copied to docs/studies")
    print(f"{'step':14s} {'status':8s} {'wall [s]':>9s} {'CPU [s]':>9s}")
    for name, d in done.items():
        print(f"{name:14s} {d['status']:8s} {d['wall_s']:9.0f} {d['cpu_s']:9.0f}")
    print(f"total {total:.0f} s ({total / 60:.1f} min) with {args.jobs} jobs")
    times = {"jobs": args.jobs, "total_s": round(total, 1), "steps": done}
    (logs / "times.json").write_text(json.dumps(times, indent=1) + "\n")
    for name in failed:
        tail = (logs / f"{name}.log").read_text(errors="replace").splitlines()[-5:]
        print(f"step {name} failed; the end of {logs / name}.log:", *tail, sep="\n  ",
              file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
