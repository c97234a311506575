"""Where the cases run: in this process, in spawned worker processes, or on a Dask cluster."""

from __future__ import annotations

import os
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..blas import single_thread
from ..errors import ParameterError

__all__ = ["Task", "Then", "call_single_threaded", "execute", "progress_bar", "single_thread"]

#: (key, function, arguments): one unit of work, identified by its key.
Task = tuple[Any, Callable[..., Any], tuple[Any, ...]]


def call_single_threaded(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` with BLAS on one thread (what every executor runs)."""
    with single_thread():
        return fn(*args)


#: What a finished task releases: ``then(key, result)`` -> the tasks it made ready.
Then = Callable[[Any, Any], Sequence[Task]]


def execute(todo: Sequence[Task], workers: int | None, scheduler: str | None,
            then: Then | None = None) -> Iterator[tuple[Any, Any]]:
    """Run tasks; yield (key, result) as they finish.

    ``then``: called with each finished task's key and result, returns the tasks it made ready
    (a chain's next case), run in the same pool as soon as a worker is free: dependent work
    starts when its own predecessor is done, not when the slowest task of a level is.
    """
    if not todo:
        return
    if scheduler:
        yield from _execute_dask(todo, scheduler, then)
        return
    n = workers or os.cpu_count() or 1
    if n == 1:
        queue = deque(todo)
        while queue:
            key, fn, args = queue.popleft()
            result = call_single_threaded(fn, *args)
            yield key, result
            if then is not None:
                queue.extend(then(key, result))
        return
    yield from _execute_processes(todo, n if then is not None else min(n, len(todo)), then)


def _execute_processes(todo: Sequence[Task], n: int,
                       then: Then | None) -> Iterator[tuple[Any, Any]]:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn: no inherited threads or locks (tqdm's monitor, BLAS pools) in the workers
    spawn = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=spawn) as pool:
        pending: dict[Any, Any] = {}

        def submit(tasks: Sequence[Task]) -> None:
            for key, fn, args in tasks:
                pending[pool.submit(call_single_threaded, fn, *args)] = key

        submit(todo)
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    key = pending.pop(fut)
                    result = fut.result()
                    yield key, result
                    if then is not None:
                        submit(then(key, result))
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


def _execute_dask(todo: Sequence[Task], scheduler: str,
                  then: Then | None) -> Iterator[tuple[Any, Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise ParameterError("--scheduler", scheduler, "an installed dask.distributed") from exc
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ParameterError("--scheduler", scheduler,
                             f"a reachable Dask scheduler address ({exc.__class__.__name__})"
                             ) from None
    try:
        keys: dict[Any, Any] = {}

        def submit(tasks: Sequence[Task]) -> list[Any]:
            # a key of its own per task: clients of one cluster (two studies) may submit the
            # same case with other settings or folders, which must not share a result
            futures = [client.submit(call_single_threaded, fn, *args, pure=False,
                                     key=f"{fn.__name__}-{key.key}-{uuid.uuid4().hex[:12]}")
                       for key, fn, args in tasks]
            keys.update(zip(futures, (key for key, _, _ in tasks)))
            return futures

        running = as_completed(submit(todo))
        for fut in running:
            key = keys.pop(fut)
            result = fut.result()
            yield key, result
            if then is not None:
                for new in submit(then(key, result)):
                    running.add(new)
    finally:
        client.close()


def progress_bar(progress: bool, total: int, done: int, label: str):
    """A tqdm bar over cases (None when ``progress`` is off)."""
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc=f"cases, {label}", unit="case",
                dynamic_ncols=True)
