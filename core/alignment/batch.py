"""Run independent alignment tasks on several processes (core.parallel), yielding results as they
finish. Tasks are plain functions of picklable arguments; a task's
VisemeLab error is returned as its result, not raised, so one bad recording does not stop the
batch. Cancel (Job.cancel) is honoured between results; the tasks still running are abandoned.
"""
from __future__ import annotations

from functools import partial
from typing import Callable, Iterable, Iterator

from ..errors import VisemeLabError
from ..jobs import Job
from ..parallel import iter_tasks


def _guarded(fn: Callable, arg):
    try:
        return fn(arg)
    except VisemeLabError as exc:
        return exc


def _guarded_pair(fn: Callable, arg) -> tuple[object, object]:
    return arg, _guarded(fn, arg)


def run_parallel(fn: Callable, args: Iterable, jobs: int = 1, job: Job | None = None,
                 label: str = "") -> Iterator[tuple[object, object]]:
    """Yield (arg, fn(arg) or the VisemeLabError it raised) as each finishes, computing up to
    `jobs` at once (1: in this process) through core.parallel; progress and cancel via `job`."""
    job = job or Job()
    args = list(args)
    n = len(args)
    if not n:
        return
    job.step(0, n, label)
    results = iter_tasks(partial(_guarded_pair, fn), args, max(1, min(int(jobs), n)))
    try:
        for k, pair in enumerate(results):
            yield pair
            job.step(k + 1, n, label)
    finally:
        results.close()
