"""Independent runs side by side: forked copies of this process take some of them.

``os.fork`` copies the process as it is — the problem, its Pinocchio models and data, every
cache, BLAS on one thread — so a run in a child computes what it would here, to the bit.  The
multi-start search's starts are independent and deterministic: run side by side, they give the
same end points, hence the same optimum, as one after the other (a test checks it).  Where
there is no ``os.fork`` (Windows), the runs take turns here.

This process takes runs 0, w, 2w, …; child k (of w − 1) runs k, k + w, … and pipes back what
they returned (pickled).  Ctrl-C reaches this process's own run (the children ignore it and are
killed); an exception in a child's run is raised here.
"""

from __future__ import annotations

import os
import pickle
import signal
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["ChildFailedError", "run_side_by_side", "usable_workers"]


class ChildFailedError(RuntimeError):
    """A forked child ended without its results (killed, or its results did not pickle)."""

    def __init__(self, pid: int, status: int) -> None:
        super().__init__(f"forked worker {pid} ended with status {status} and no results")
        self.pid, self.status = pid, status


def usable_workers(workers: int, n_runs: int) -> int:
    """The processes :func:`run_side_by_side` uses for ``n_runs`` runs: at most one per run,
    one without ``os.fork``."""
    return max(1, min(workers, n_runs)) if hasattr(os, "fork") else 1


def run_side_by_side(runs: Sequence[Callable[[bool], Any]], workers: int) -> list[Any]:
    """``[run(here) for run in runs]``, :func:`usable_workers` at a time; ``here`` is True for
    the runs of this process (only they may write to the terminal, e.g. a progress bar).
    Results in the order of ``runs``."""
    workers = usable_workers(workers, len(runs))
    if workers == 1:
        return [run(True) for run in runs]
    children: list[tuple[int, int]] = []  # (pid, read end of its pipe)
    try:
        for k in range(1, workers):
            read, write = os.pipe()
            pid = os.fork()
            if pid == 0:  # pragma: no cover - the child (coverage does not follow forks)
                os.close(read)
                _child(runs, range(k, len(runs), workers), write)
            os.close(write)
            children.append((pid, read))
        results = {i: runs[i](True) for i in range(0, len(runs), workers)}
        while children:
            results.update(_collect(*children.pop(0)))  # reaped, whatever it raises
        return [results[i] for i in range(len(runs))]
    finally:
        for pid, read in children:  # an exception or Ctrl-C here: the children are not needed
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(read)


def _child(runs: Sequence[Callable[[bool], Any]], indices: range,
           write: int) -> None:  # pragma: no cover - runs in the child
    """Run ``indices``, pipe back [(i, ok, result or exception)], exit without cleanup (the
    parent's buffers and atexit handlers are the parent's)."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
        out = []
        for i in indices:
            try:
                out.append((i, True, runs[i](False)))
            except Exception as exc:  # re-raised in the parent
                out.append((i, False, exc))
        with os.fdopen(write, "wb") as pipe:
            pipe.write(pickle.dumps(out))
        code = 0
    finally:
        os._exit(code)


def _collect(pid: int, read: int) -> dict[int, Any]:
    """The results child ``pid`` piped back (read to the end, then it is reaped)."""
    with os.fdopen(read, "rb") as pipe:
        data = pipe.read()
    _, status = os.waitpid(pid, 0)
    if status != 0 or not data:
        raise ChildFailedError(pid, status)
    results = {}
    for i, ok, value in pickle.loads(data):
        if not ok:
            raise value
        results[i] = value
    return results
