"""One executor interface for the studies' grids of independent runs: local processes by
default, Ray (an existing distributed engine) when a cluster address is given.

``executor.map(fn, tasks)`` calls the module-level function ``fn`` on each task (a dict of
plain values) and returns the results in task order. Locally, SIGTERM or Ctrl-C stops the
runs under way at once (each worker's ``finally`` blocks run: a training run removes its
temporary folder) and the workers end with the pool's shutdown (killing them instead breaks
Python 3.11's pool, which then prints errors at exit); a task that fails lets the runs
under way finish and cancels the rest.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any


class LocalExecutor:
    """``processes`` worker processes (default: the CPU count; 1 runs in this process)."""

    def __init__(self, processes: int | None = None) -> None:
        self.processes = max(1, processes or os.cpu_count() or 1)

    def map(self, fn: Callable[[dict], Any], tasks: list[dict]) -> list[Any]:
        if self.processes == 1 or len(tasks) <= 1:
            return [fn(t) for t in tasks]
        import multiprocessing

        # spawn: torch and IPOPT threads do not survive a fork well
        ctx = multiprocessing.get_context("spawn")
        before = set(multiprocessing.active_children())
        pool = ProcessPoolExecutor(
            min(self.processes, len(tasks)), mp_context=ctx, initializer=_worker_signals
        )
        try:
            try:
                results = list(pool.map(functools.partial(_in_worker, fn), tasks))
            except Exception:  # a failed task: the runs under way finish (and are kept), the rest cancelled
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
            return results
        except (KeyboardInterrupt, SystemExit):  # Ctrl-C or SIGTERM, even while waiting: stop the runs now
            for p in multiprocessing.active_children():
                if p not in before:
                    p.terminate()  # _Terminated in a worker's run: its cleanup runs, the worker lives on
            pool.shutdown(wait=True, cancel_futures=True)  # the workers, their runs ended, exit as usual
            raise


class _Terminated(SystemExit):
    """A worker's SIGTERM, raised in the run under way (a SystemExit, so that a task's own
    ``except Exception`` does not swallow it)."""


class _Stopped(Exception):
    """A task stopped by SIGTERM (or not started after one)."""


_stopping = False  # in a worker: a SIGTERM came (a second one must not cut the first's cleanup short)
_running = False  # in a worker: inside a task


def _on_sigterm(signum: int, frame: Any) -> None:
    global _stopping
    first, _stopping = not _stopping, True
    if first and _running:
        raise _Terminated(128 + signum)


def _worker_signals() -> None:
    """A worker's run stops on SIGTERM (raised once, as ``_Terminated``); Ctrl-C reaches it as
    the parent's SIGTERM, so that one signal, not two, interrupts a run's cleanup."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)


def _in_worker(fn: Callable[[dict], Any], task: dict) -> Any:
    global _running
    if _stopping:
        raise _Stopped("stopped before it started")
    _running = True
    try:
        return fn(task)
    except _Terminated:  # the run's cleanup done: the worker waits for the pool's shutdown
        raise _Stopped("stopped by SIGTERM") from None
    except SystemExit as e:  # the task's own sys.exit: a failed task, not a stop
        raise RuntimeError(f"the task called sys.exit({e.code!r})") from None
    finally:
        _running = False


class RayExecutor:
    """Tasks as Ray remote functions on the cluster at ``address`` ("auto": the one this
    machine belongs to; "local": start one here)."""

    def __init__(self, address: str = "auto", num_cpus_per_task: float = 1.0) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError("the Ray executor needs ray: pip install 'ray>=2.9'") from None
        self.ray = ray
        if not ray.is_initialized():
            ray.init(
                address=None if address == "local" else address, include_dashboard=False, log_to_driver=False
            )
        self.num_cpus = num_cpus_per_task

    def map(self, fn: Callable[[dict], Any], tasks: list[dict]) -> list[Any]:
        remote = self.ray.remote(num_cpus=self.num_cpus)(fn)
        return self.ray.get([remote.remote(t) for t in tasks])


def make_executor(ray_address: str | None = None, processes: int | None = None):
    return LocalExecutor(processes) if ray_address is None else RayExecutor(ray_address)
