"""Run independent jobs in parallel: local processes by default, a Ray cluster when given its address.

Dataset generation (one job per scene) and the illumination benchmark (one job per method
and round) both go through ``run_jobs``, so both scale the same way: ``workers`` spawned
processes on this machine, or actors on a Ray cluster (``ray_address``: ``"local"`` starts
a private single-machine Ray, anything else is passed to ``ray.init``). Each worker runs
``init(*initargs)`` once, then ``fn(job)`` per job; results arrive as jobs finish, in
any order, so callers key them by job. Ray is an optional extra (``pip install -e .[ray]``);
on a cluster every node needs the project installed and the output folder shared.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any


class ParallelError(RuntimeError):
    """The parallel backend could not start (e.g. Ray asked for but not installed)."""


def run_jobs(fn: Callable[[Any], Any], jobs: Iterable[Any], workers: int = 1, init: Callable[..., None] | None = None,
             initargs: tuple = (), ray_address: str | None = None, fresh: bool = False) -> Iterator[Any]:
    """Yield ``fn(job)`` for every job as it completes; ``fn`` and ``init`` must be module-level (picklable).

    ``fresh``: every job gets a new process (even with one worker). PyBullet keeps process-wide
    state that nudges later simulations (a 0.02 grey-level shift, then diverging cloth), so
    jobs that must reproduce exactly, whatever ran before them, ask for this.
    """
    jobs = list(jobs)
    if workers < 1:
        raise ValueError(f"workers must be a positive count, got {workers}")
    if ray_address is not None:
        yield from _run_ray(fn, jobs, workers, init, initargs, ray_address, fresh)
    elif not fresh and (workers == 1 or len(jobs) <= 1):
        if init is not None:
            init(*initargs)
        for job in jobs:
            yield fn(job)
    elif jobs:
        ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no pybullet or torch state forked
        with ctx.Pool(min(workers, len(jobs)), initializer=_worker_init, initargs=(os.getpid(), init, initargs),
                      maxtasksperchild=1 if fresh else None) as pool:
            yield from pool.imap_unordered(fn, jobs)


def _worker_init(parent: int, init: Callable[..., None] | None, initargs: tuple) -> None:
    """Start a local worker: it exits when the run that spawned it is gone (killed), then runs ``init``."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)  # orphaned: writing on would race the run that replaces ours
    threading.Thread(target=watch, daemon=True, name="parent-watch").start()
    if init is not None:
        init(*initargs)


class _Worker:
    """A Ray actor holding one worker's state (whatever ``init`` set up), as a pool process does."""

    def __init__(self, fn, init, initargs):
        self.fn = fn
        if init is not None:
            init(*initargs)

    def run(self, job):
        return self.fn(job)


def _fresh_call(fn, init, initargs, job):
    """A Ray task in a worker process that serves only it (``max_calls=1``)."""
    if init is not None:
        init(*initargs)
    return fn(job)


def _run_ray(fn, jobs: list, workers: int, init, initargs: tuple, address: str, fresh: bool) -> Iterator[Any]:
    try:
        import ray
        from ray.util import ActorPool
    except ImportError:
        raise ParallelError("--ray-address needs Ray: pip install -e '.[ray]' (or pip install 'ray>=2.9')") from None
    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":  # a private single-machine cluster, as in the tests
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        if fresh:
            task = ray.remote(num_cpus=1, max_calls=1)(_fresh_call)
            pending = [task.remote(fn, init, initargs, job) for job in jobs]  # Ray runs as many as it has CPUs
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        else:
            actor = ray.remote(num_cpus=1)(_Worker)
            pool = ActorPool([actor.remote(fn, init, initargs) for _ in range(max(1, min(workers, len(jobs))))])
            yield from pool.map_unordered(lambda a, job: a.run.remote(job), jobs)
    finally:
        if started_here:
            ray.shutdown()
