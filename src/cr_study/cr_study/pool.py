"""Local process pools for the studies: tasks in forked worker processes, their progress and
results back in the parent as they happen (:func:`pool_map`; :func:`cr_study.sweep.ray_map` is
the same for a Ray cluster). The batch experiments, the sweep's cells and the colonies of
``cr_study.evolve`` all run this way.

A task reports its progress through :func:`progress` (a count of units done: trials, colony
steps), which is None outside a pool's worker.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import queue
from typing import Callable, Optional

_QUEUE = None


def _init_worker(progress_queue) -> None:
    global _QUEUE
    _QUEUE = progress_queue


def progress() -> Optional[Callable[[int], None]]:
    """In a worker of :func:`pool_map`: the callable that reports units done to the parent;
    None in any other process.
    """
    return None if _QUEUE is None else _QUEUE.put


def pool_map(function, tasks: list, workers: int, on_done,
             on_progress: Optional[Callable[[int], None]] = None) -> None:
    """``function(*args)`` of every ``(key, args)`` of ``tasks`` in ``workers`` forked
    processes (spawned where fork does not exist); ``on_done(key, result)`` as each ends, and
    ``on_progress(n)`` for every count a task reports through :func:`progress`.
    """
    import multiprocessing as mp
    ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
    q = ctx.Queue()
    report = on_progress or (lambda n: None)

    def drain(timeout: float) -> None:
        try:
            report(q.get(timeout=timeout))
            while True:
                report(q.get_nowait())
        except queue.Empty:
            pass

    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(q,)) as pool:
        futures = {pool.submit(function, *args): key for key, args in tasks}
        pending = set(futures)
        while pending:
            drain(0.2)
            for f in [f for f in pending if f.done()]:
                pending.discard(f)
                on_done(futures[f], f.result())
    drain(0.0)          # what the workers reported just before they ended
