"""The local executor: results in task order, a failed task (a task's own ``sys.exit``
too) that cancels those not started, and a stop (SIGTERM to the parent or its group,
Ctrl-C) that ends the runs under way, each worker's cleanup run whole, instead of waiting
for them to end."""

from __future__ import annotations

import contextlib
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


def _exit(task: dict) -> None:
    sys.exit(3)


def test_a_tasks_own_sys_exit_is_a_failed_task_not_a_stop():
    with pytest.raises(RuntimeError, match=r"sys.exit\(3\)"):
        LocalExecutor(2).map(_exit, [{}, {}])


_SCRIPT = """
import signal, sys, time
from pathlib import Path
from baselines.executor import LocalExecutor

def run(task):  # a long run holding a temporary file, removed (slowly) when it ends or is stopped
    tmp = Path(task["tmp"])
    try:
        tmp.write_text("running")
        time.sleep(120)
    finally:
        time.sleep(1.0)  # a cleanup that takes a while: a second signal must not cut it short
        tmp.unlink(missing_ok=True)

if __name__ == "__main__":
    import faulthandler
    faulthandler.dump_traceback_later(50)  # a hang shows where it is
    signal.signal(signal.SIGTERM, lambda s, f: sys.exit(128 + s))  # as the CLI does
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal's (a background job ignores it)
    folder = Path(sys.argv[1])
    try:
        LocalExecutor(2).map(run, [{"tmp": str(folder / f"run{i}")} for i in range(5)])
    except KeyboardInterrupt:
        sys.exit(130)
"""


@pytest.mark.parametrize(
    ("to_group", "sig", "rc"),
    [(False, signal.SIGTERM, 143), (True, signal.SIGTERM, 143), (True, signal.SIGINT, 130)],
    ids=["sigterm-to-the-parent", "sigterm-to-the-group", "ctrl-c"],
)
def test_a_stop_ends_the_runs_under_way_and_each_cleanup_runs_whole(tmp_path: Path, to_group, sig, rc):
    script = tmp_path / "sweep.py"
    script.write_text(textwrap.dedent(_SCRIPT))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[2]), *sys.path])}
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path)],
        env=env,
        start_new_session=True,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while len(list(tmp_path.glob("run*"))) < 2:  # both workers are inside a run
            assert time.monotonic() < deadline and proc.poll() is None, "the runs did not start"
            time.sleep(0.1)
        time.sleep(0.5)
        if to_group:  # as a terminal's Ctrl-C, timeout(1) or a batch scheduler signal
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)  # the runs sleep 120 s: waiting for them would time out
        assert proc.returncode == rc
        assert "Traceback" not in err and "Exception" not in err, err  # nor the pool's own errors at exit
    finally:
        with contextlib.suppress(ProcessLookupError):  # the parent and any worker left
            os.killpg(proc.pid, signal.SIGKILL)
    assert list(tmp_path.glob("run*")) == []  # each run's cleanup ran whole; the others never started
