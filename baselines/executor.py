"""One executor interface for the studies' grids of independent runs: local processes by
default, Ray (an existing distributed engine) when a cluster address is given.

``executor.map(fn, tasks)`` calls the module-level function ``fn`` on each task (a dict of
plain values) and returns the results in task order.
"""

from __future__ import annotations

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
        with ProcessPoolExecutor(min(self.processes, len(tasks)), mp_context=ctx) as pool:
            return list(pool.map(fn, tasks))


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
