"""Shared fixtures: the shared real-data folder (skipped, saying why, when absent)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(
            f"{SHARED_DATA} is absent: TUM's smoothed Mount Panorama ribbon (GPL-3.0) cannot ship with the "
            "package, so the comparisons with it and the check that the bundled files equal the shared "
            "ones need that folder; every other real-data test reads the bundled copies"
        )
    return SHARED_DATA


_MADE: list[str] = []


def pytest_configure(config: pytest.Config) -> None:
    # a worker of several (pytest-xdist, pyproject's addopts) computes on one thread, and so
    # do the CLI runs and a sweep's runs it starts (baselines.sweep.cpu_threads): torch's
    # OpenMP threads wait by spinning, and four of them on two cores ran a tiny SAC training
    # 24 times slower (measured: 80 s for 5 s); the first try without it spent half its time
    # in the kernel
    if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) > 1:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
    # g-g databases built by the tests go to a fresh cache, not the user's (removed at the
    # end); the compiled kernels, keyed by their sources' hash, may stay in the user's
    from descent_env.paths import cache_root

    os.environ.setdefault("DESCENT_KERNEL_CACHE", str(cache_root()))
    if "DESCENT_CACHE" not in os.environ:
        _MADE.append(tempfile.mkdtemp(prefix="descent-test-cache-"))
        os.environ["DESCENT_CACHE"] = _MADE[-1]


def pytest_unconfigure(config: pytest.Config) -> None:
    import shutil

    for path in _MADE:
        shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="session")
def envelopes():
    """The g-g envelope of the thesis rider for each braking strategy (built once)."""
    from descent_env.envelope.query import Envelope
    from descent_env.physics.params import BRAKING_STRATEGIES, RiderBike

    return {b: Envelope.for_rider(RiderBike(braking=b)) for b in BRAKING_STRATEGIES}


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests that start a local Ray run last: a Ray driver keeps about ten native
    threads after ``ray.shutdown()``, and the envelope build forks its pool from the test
    process; a fork after them hung a child on a lock one of them held (seen here, 0.6.0).

    The suite runs on two pytest-xdist workers (pyproject's addopts): each test module is
    one work unit, so its module fixtures (trained runs) are made once and the docs' blocks
    run in document order; the Ray tests are one unit, the last, so one Ray runs at a time
    and nothing forks after it in its worker."""
    items.sort(key=lambda item: item.get_closest_marker("ray") is not None)
    for item in items:
        group = "ray" if item.get_closest_marker("ray") else item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture
def local_ray():
    """A local Ray of two CPUs with a small object store (the tasks pass small records; the
    default, 30 % of the memory, may fall back to a file of that size in /tmp where /dev/shm
    is small), shut down after the test."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, object_store_memory=100 * 2**20)
    yield ray
    ray.shutdown()


@pytest.fixture
def dead_pid() -> int:
    """The pid of a process that has ended (a work folder named after it was left by a kill)."""
    import subprocess
    import sys

    ended = subprocess.Popen([sys.executable, "-c", ""])
    ended.wait()
    return ended.pid
