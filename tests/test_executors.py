"""The executors: every task runs once, released tasks run after the task that released them,
and the results do not depend on the executor."""

import operator

import pytest

from rollingknee.studies.executors import execute


def _chains(n_chains: int, length: int):
    """Chains of doublings: task (i, 0) computes i * 1, task (i, k) doubles (i, k − 1)'s result."""
    todo = [((i, 0), operator.mul, (i, 1)) for i in range(1, n_chains + 1)]

    def then(key, result):
        i, k = key
        return [((i, k + 1), operator.mul, (result, 2))] if k + 1 < length else []

    return todo, then


@pytest.mark.parametrize("workers", [1, 2])
def test_released_tasks_run_after_their_predecessor(workers):
    todo, then = _chains(3, 4)
    seen = list(execute(todo, workers, None, then=then))
    assert sorted(k for k, _ in seen) == [(i, k) for i in (1, 2, 3) for k in range(4)]
    assert all(r == i * 2**k for (i, k), r in seen)  # each ran on its predecessor's result
    order = [k for k, _ in seen]
    assert all(order.index((i, k - 1)) < order.index((i, k)) for i, k in order if k)


def test_without_then_every_task_runs_once():
    todo = [(k, operator.add, (k, 1)) for k in range(5)]
    assert dict(execute(todo, 2, None)) == {k: k + 1 for k in range(5)}
    assert list(execute([], 2, None)) == []
