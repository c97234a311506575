"""optim/forked.py: runs side by side in forked copies of the process."""

from __future__ import annotations

import os

import pytest

from rollingknee.optim.forked import ChildFailedError, run_side_by_side


def _where(i):
    return lambda here: (i, here, os.getpid())


def test_runs_side_by_side_in_order():
    """Three workers: this process takes runs 0 and 3 (``here``), two children the others;
    the results come back in the order of the runs."""
    out = run_side_by_side([_where(i) for i in range(5)], 3)
    assert [i for i, _, _ in out] == list(range(5))
    assert [here for _, here, _ in out] == [True, False, False, True, False]
    pids = [pid for _, _, pid in out]
    assert pids[0] == pids[3] == os.getpid()
    assert len({pids[1], pids[2], pids[4]} - {os.getpid()}) == 2 and pids[1] == pids[4]


def test_one_worker_runs_everything_here():
    out = run_side_by_side([_where(i) for i in range(3)], 1)
    assert all(here and pid == os.getpid() for _, here, pid in out)


def test_a_childs_exception_is_raised_here():
    def bad(here):
        raise ValueError(f"run failed (here={here})")

    with pytest.raises(ValueError, match=r"run failed \(here=False\)"):
        run_side_by_side([_where(0), bad], 2)


def test_a_child_without_results_is_reported():
    """A child that dies (or whose results do not pickle) is a ChildFailedError with its pid."""
    def dies(here):
        os._exit(3)

    with pytest.raises(ChildFailedError, match="no results") as err:
        run_side_by_side([_where(0), dies], 2)
    assert err.value.pid > 0 and err.value.status != 0
    with pytest.raises(ChildFailedError):
        run_side_by_side([_where(0), lambda here: (lambda: None)], 2)  # a lambda: no pickle
