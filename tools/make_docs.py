"""Regenerate the README's pictures and tables (what ``make docs`` runs).

    .venv/bin/python tools/make_docs.py [--scheduler tcp://HOST:PORT] [--studies out/studies]
                                        [--logs out/logs]

The same commands as running them one after the other (the model figure, the demo gait and its
strip, ``rollingknee study all``, ``profiles``, ``transmission``, ``families``, ``regime``,
``radii-map``, then ``tools/robots_table.py``), but concurrently where they are independent:
the figures beside ``study all``, then every other study and the robots table together, once
``all`` has written the radii study that ``profiles`` and ``transmission`` start from.  Their
cases all go to one Dask cluster (a local one with a worker per core, or ``--scheduler``'s):
no core waits for one study's slowest case while another study has cases left, and the workers
stay warm from one study to the next.  Each command's output (its progress bars) goes to
``LOGS/<step>.log``; this prints a bar over the steps.  A failing step stops the run with its
log's last lines; the finished cases are kept (rerun to resume: every finished case is reused).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
#: The studies run after ``all``, whose figures the README shows (with ``all``'s three).
STUDIES = ("profiles", "transmission", "families", "regime", "radii-map")
#: Dask priorities (higher first; the others 0): the steps whose passes wait for each other
#: (the robots table's eight, the families' chains) and the profiles' long cases first, so that
#: the many independent cases of the regime and radii maps fill the gaps and none is left alone
#: at the end on an otherwise idle cluster.
PRIORITY = {"robots": 3, "families": 2, "profiles": 1, "transmission": 1}
#: Folders of out/studies whose figures are copied to docs/studies.
FIGURE_FOLDERS = ("speed", "radii", "knee", *STUDIES)


def _steps(scheduler: str, studies: Path) -> list[list[tuple[str, list[list[str]]]]]:
    """The phases, each a list of (step name, its commands run one after the other)."""
    py, rk = str(sys.executable), str(BIN / "rollingknee")

    def study(name: str) -> list[str]:
        return [rk, "study", name, "--out", str(studies), "--scheduler", scheduler,
                "--priority", str(PRIORITY.get(name, 0))]

    figures = [[py, "tools/make_model_figure.py"],
               [rk, "demo", "--quiet", "--out", "out/demo"],
               [py, "tools/make_strip.py", "--gait", "out/demo/gait.json", "--out", "docs"]]
    return [
        [("figures", figures), ("all", [study("all")])],
        [*((name, [study(name)]) for name in STUDIES),
         ("robots", [[py, "tools/robots_table.py", "--out", "out/robots",
                      "--scheduler", scheduler, "--priority", str(PRIORITY["robots"]),
                      "--reuse", str(studies)]])],
    ]


def _run_phase(phase, logs: Path, bar) -> str | None:
    """Run the phase's steps concurrently; None, or the name of the first step that failed
    (the others are stopped)."""
    def start(name: str, commands: list[list[str]]) -> subprocess.Popen:
        # one shell line per step: its commands one after the other, stopping at a failure
        line = " && ".join(subprocess.list2cmdline(c) for c in commands)
        log = open(logs / f"{name}.log", "w")  # noqa: SIM115 - closed when the step ends
        return subprocess.Popen(["bash", "-c", line], cwd=ROOT, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)

    running = {name: (start(name, commands), time.monotonic()) for name, commands in phase}
    bar.set_postfix_str(", ".join(running))
    try:
        while running:
            time.sleep(0.5)
            for name, (proc, t0) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[name]
                if proc.returncode != 0:
                    return name
                bar.write(f"{name}: done in {time.monotonic() - t0:.0f} s")
                bar.set_postfix_str(", ".join(running), refresh=False)
                bar.update(1)
        return None
    finally:
        for proc, _ in running.values():
            if proc.poll() is None:
                os.killpg(proc.pid, 15)  # the step's whole process group
                proc.wait()


def _copy_figures(studies: Path) -> None:
    target = ROOT / "docs" / "studies"
    target.mkdir(parents=True, exist_ok=True)
    for folder in FIGURE_FOLDERS:
        for png in sorted((studies / folder).glob("*.png")):
            shutil.copyfile(png, target / png.name)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheduler", help="a Dask scheduler's address (default: a local cluster, "
                    "one worker per core)")
    ap.add_argument("--studies", default="out/studies", help="the studies' output folder")
    ap.add_argument("--logs", default="out/logs", help="where each step's output goes")
    args = ap.parse_args(argv)
    from tqdm import tqdm

    os.chdir(ROOT)  # the steps' relative paths, for them and for the cluster's workers
    logs = ROOT / args.logs
    logs.mkdir(parents=True, exist_ok=True)
    studies = ROOT / args.studies
    t0 = time.monotonic()
    with ExitStack() as stack:
        scheduler = args.scheduler
        if not scheduler:
            from distributed import LocalCluster

            cluster = stack.enter_context(LocalCluster(
                n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=None))
            scheduler = cluster.scheduler_address
        phases = _steps(scheduler, studies)
        bar = stack.enter_context(tqdm(total=sum(len(p) for p in phases), unit="step",
                                       desc="make docs"))
        for phase in phases:
            failed = _run_phase(phase, logs, bar)
            if failed:
                tail = (logs / f"{failed}.log").read_text(errors="replace").splitlines()[-15:]
                print("\n".join(tail), file=sys.stderr)
                print(f"make docs: step {failed!r} failed (its log: {logs / failed}.log); "
                      "rerun to resume", file=sys.stderr)
                return 1
    _copy_figures(studies)
    print(f"make docs: done in {(time.monotonic() - t0) / 60:.1f} min (logs in {logs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
