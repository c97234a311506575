"""Where the cases run: in this process, in spawned worker processes, or on a Dask cluster."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..blas import single_thread
from ..errors import ParameterError

__all__ = ["Task", "call_single_threaded", "execute", "progress_bar", "single_thread"]

#: (key, function, arguments): one unit of work, identified by its key.
Task = tuple[Any, Callable[..., Any], tuple[Any, ...]]


def call_single_threaded(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` with BLAS on one thread (what every executor runs)."""
    with single_thread():
        return fn(*args)


def execute(todo: Sequence[Task], workers: int | None,
            scheduler: str | None) -> Iterator[tuple[Any, Any]]:
    """Run tasks; yield (key, result) as they finish."""
    if not todo:
        return
    if scheduler:
        yield from _execute_dask(todo, scheduler)
        return
    n = workers or os.cpu_count() or 1
    if n == 1:
        for key, fn, args in todo:
            yield key, call_single_threaded(fn, *args)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: no inherited threads or locks (tqdm's monitor, BLAS pools) in the workers
    spawn = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(n, len(todo)), mp_context=spawn) as pool:
        futures = {pool.submit(call_single_threaded, fn, *args): key for key, fn, args in todo}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _execute_dask(todo, scheduler):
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
        futures = {client.submit(call_single_threaded, fn, *args, pure=False,
                                 key=f"{fn.__name__}-{key.key}"): key
                   for key, fn, args in todo}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()


def progress_bar(progress: bool, total: int, done: int, label: str):
    """A tqdm bar over cases (None when ``progress`` is off)."""
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=done, desc=f"cases, {label}", unit="case",
                dynamic_ncols=True)
