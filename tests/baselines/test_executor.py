"""The local executor: results in task order, a failed task that cancels those not started,
and a SIGTERM that stops the runs under way (each worker's cleanup run) instead of waiting
for them to end."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from baselines.executor import LocalExecutor


def _square(task: dict) -> int:
    return task["x"] ** 2


def test_results_come_in_task_order_from_two_processes():
    assert LocalExecutor(2).map(_square, [{"x": x} for x in range(5)]) == [0, 1, 4, 9, 16]


def _fail_or_mark(task: dict) -> None:
    if task.get("fail"):
        raise ValueError("a bad row")
    time.sleep(1.0)
    Path(task["mark"]).write_text("ran")


def test_a_failed_task_is_raised_and_cancels_the_tasks_not_started(tmp_path: Path):
    tasks = [{"fail": True}] + [{"mark": str(tmp_path / f"run{i}")} for i in range(8)]
    with pytest.raises(ValueError, match="a bad row"):
        LocalExecutor(2).map(_fail_or_mark, tasks)
    assert len(list(tmp_path.glob("run*"))) < 8  # those started finish; the rest never run


_SCRIPT = """
import signal, sys, time
from pathlib import Path
from baselines.executor import LocalExecutor

def run(task):  # a long run holding a temporary file, removed when it ends or is stopped
    tmp = Path(task["tmp"])
    tmp.write_text("running")
    try:
        time.sleep(120)
    finally:
        tmp.unlink()

if __name__ == "__main__":
    signal.signal(signal.SIGTERM, lambda s, f: sys.exit(128 + s))  # as the CLI does
    folder = Path(sys.argv[1])
    LocalExecutor(2).map(run, [{"tmp": str(folder / f"run{i}")} for i in range(3)])
"""


def test_sigterm_stops_the_runs_under_way_and_their_cleanup_runs(tmp_path: Path):
    script = tmp_path / "sweep.py"
    script.write_text(textwrap.dedent(_SCRIPT))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[2]), *sys.path])}
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], env=env)
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("run*"))) < 2:  # both workers are inside a run
        assert time.monotonic() < deadline and proc.poll() is None, "the runs did not start"
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=60)  # the runs sleep 120 s: waiting for them would time out
    finally:
        proc.kill()
    assert rc == 128 + signal.SIGTERM
    assert list(tmp_path.glob("run*")) == []  # each run's finally block ran; the third never started
