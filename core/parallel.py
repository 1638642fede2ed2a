"""Run independent tasks in parallel: joblib on this machine, or a Dask distributed cluster.

`run_tasks(fn, tasks)` returns `[fn(t) for t in tasks]` (or `[fn(shared, t) ...]`) in task
order whatever ran where, so output built from it is byte-identical for any job count or
scheduler. Results arrive as they finish (progress and cancel stay prompt), then are put
back in order. Nothing here knows what a task is.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Iterator, Sequence

from .errors import BadInput
from .jobs import Job

CONNECT_TIMEOUT = "10s"
"""How long to try reaching a Dask scheduler before saying it cannot be reached."""
MAX_JOBS = 256
"""Most local worker processes accepted (a typo like 1000 would fork a thousand)."""


def check_jobs(jobs: int, name: str = "jobs") -> int:
    """The job count as an int, or BadInput (naming the option `name`) unless 1 <= jobs <= MAX_JOBS."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise BadInput(f"the job count must be an integer from 1 to {MAX_JOBS}, got {jobs!r}",
                       where=name)
    return jobs


def check_scheduler(address) -> object:
    """A Dask scheduler address ("tcp://host:8786", "host:8786") or None; BadInput otherwise."""
    if address is None:
        return None
    if not isinstance(address, str):          # a distributed.Client (tests, notebooks)
        return address
    text = str(address).strip()
    scheme, _, host = text.rpartition("://")
    ok = bool(host) and (scheme in ("inproc", "ucx") or
                         (":" in host and host.rsplit(":", 1)[1].isdigit()))
    if not text or not ok:
        raise BadInput(f"not a Dask scheduler address: {address!r}", where="scheduler",
                       hint="give host:port, e.g. tcp://10.0.0.5:8786")
    return text


def _call(fn: Callable, shared: Any, task: Any, has_shared: bool) -> Any:
    return fn(shared, task) if has_shared else fn(task)


def _indexed(fn: Callable, shared: Any, has_shared: bool, item: tuple[int, Any]) -> tuple:
    i, task = item
    return i, _call(fn, shared, task, has_shared)


_NO_SHARED = object()


def run_tasks(fn: Callable, tasks: Sequence[Any], jobs: int = 1, scheduler: str | None = None,
              job: Job | None = None, shared: Any = _NO_SHARED, label: str = "",
              weight: Callable[[Any], float] | None = None,
              describe: Callable[[Any], str] | None = None) -> list:
    """Results of fn over tasks, in task order (`fn(shared, task)` when `shared` is given).

    jobs > 1 runs joblib processes here; `scheduler` (a Dask address, or a
    `distributed.Client`) runs them on that cluster instead, sending `shared` once. `weight`
    (task → done units, default 1) drives the progress count; `describe` (task → text) names
    the task that just finished in the progress message.
    """
    job = job or Job()
    tasks = list(tasks)
    has_shared = shared is not _NO_SHARED

    def msg(i: int) -> str:
        return f"{label}: {describe(tasks[i])}" if describe else label
    units = [float(weight(t)) if weight else 1.0 for t in tasks]
    total = int(math.ceil(sum(units)))
    out: list = [None] * len(tasks)
    done = 0.0
    job.step(0, total, label)
    if scheduler is not None:
        _run_dask(fn, tasks, scheduler, shared, has_shared, out, units, job, label, total, msg)
    elif jobs <= 1 or len(tasks) <= 1:
        for i, t in enumerate(tasks):
            out[i] = _call(fn, shared, t, has_shared)
            done += units[i]
            job.step(int(done), total, msg(i))
    else:
        from joblib import Parallel, delayed
        check_jobs(jobs)
        with Parallel(n_jobs=jobs, return_as="generator_unordered") as par:
            for i, res in par(delayed(_indexed)(fn, shared, has_shared, (i, t))
                              for i, t in enumerate(tasks)):
                out[i] = res
                done += units[i]
                job.step(int(done), total, msg(i))
    job.step(total, total, label)
    return out


def _client(scheduler):
    """A distributed.Client for an address (made here, closed by the caller) or the one given."""
    try:
        from distributed import Client
    except ImportError as exc:                    # pragma: no cover - pinned dependency
        raise BadInput("running on a cluster needs dask.distributed",
                       hint='pip install "dask[distributed]"') from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    address = check_scheduler(scheduler)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False), True
    except (OSError, TimeoutError) as exc:
        raise BadInput(f"cannot reach the Dask scheduler at {address}: {exc}", where="scheduler",
                       hint="start it with `dask scheduler` and workers with `dask worker ADDR`"
                       ) from exc


def _run_dask(fn, tasks, scheduler, shared, has_shared, out, units, job, label, total,
              msg=None) -> None:
    from distributed import as_completed
    client, own = _client(scheduler)
    try:
        # hash=False: a fresh key per call, so releasing the last call's copy of the same data
        # cannot race with this one (lost dependencies)
        ref = client.scatter(shared, broadcast=True, hash=False) if has_shared else None
        futures = [client.submit(_indexed, fn, ref, has_shared, (i, t), pure=False)
                   for i, t in enumerate(tasks)]
        done = 0.0
        try:
            for fut in as_completed(futures):
                i, res = fut.result()
                out[i] = res
                done += units[i]
                job.step(int(done), total, msg(i))
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        if own:
            client.close()


def iter_tasks(fn: Callable, tasks: Sequence[Any], jobs: int = 1,
               scheduler: str | None = None) -> Iterator[Any]:
    """Yield fn(task) for every task as each finishes (in any order), for callers that save
    results as they arrive: here (jobs 1), in joblib processes, or on the Dask cluster at
    `scheduler`. Closing the generator cancels what has not run."""
    tasks = list(tasks)
    if scheduler is not None:
        from distributed import as_completed
        client, own = _client(scheduler)
        try:
            futures = client.map(fn, tasks, pure=False)
            try:
                for fut in as_completed(futures, loop=client.loop):
                    yield fut.result()
            finally:
                client.cancel(futures)
        finally:
            if own:
                client.close()
        return
    if check_jobs(jobs) <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield fn(t)
        return
    from joblib import Parallel, delayed
    with Parallel(n_jobs=jobs, return_as="generator_unordered") as par:
        yield from par(delayed(fn)(t) for t in tasks)
