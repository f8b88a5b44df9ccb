"""Files written so that nothing is lost: the old file whole until the new one is complete,
and the new one readable as a plain ``open`` would leave it."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from descent_env.files import atomic_path, replace_folder, write_atomic


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_an_interrupted_write_leaves_the_old_file_whole_and_no_temporary(tmp_path) -> None:
    path = write_atomic(tmp_path / "runs.csv", "old\n")
    with pytest.raises(KeyboardInterrupt), atomic_path(path) as tmp:
        tmp.write_text("half of the new")
        raise KeyboardInterrupt
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["runs.csv"]


def test_a_new_file_has_open_s_mode_and_a_rewritten_one_keeps_its_own(tmp_path) -> None:
    umask = os.umask(0o027)
    try:
        plain = tmp_path / "plain.txt"
        plain.write_text("x")  # what open() gives under this umask: 0640
        new = write_atomic(tmp_path / "summary.md", "table\n")
        assert _mode(new) == _mode(plain) == 0o640  # (mkstemp alone: 0600)
    finally:
        os.umask(umask)
    os.chmod(new, 0o604)
    write_atomic(new, b"table, again\n")
    assert _mode(new) == 0o604 and new.read_text() == "table, again\n"


def test_without_proc_the_umask_is_read_without_setting_it(tmp_path, monkeypatch) -> None:
    import descent_env.files as files

    set_umask = os.umask
    monkeypatch.setattr(files, "_STATUS", tmp_path / "no-proc")
    monkeypatch.setattr(os, "umask", None)  # (set and restored, it is not thread-safe)
    umask = set_umask(0o027)
    try:
        assert files._umask(tmp_path) == 0o027
        assert list(tmp_path.iterdir()) == []  # (its probe removed)
    finally:
        set_umask(umask)


def test_a_folder_moved_into_place_has_mkdir_s_mode(tmp_path) -> None:
    import tempfile

    plain = tmp_path / "plain"
    plain.mkdir()
    new = Path(tempfile.mkdtemp(dir=tmp_path))  # 0700
    final = replace_folder(new, tmp_path / "run")
    assert _mode(final) == _mode(plain) != 0o700


def test_a_symlink_is_kept_and_its_target_rewritten(tmp_path) -> None:
    import numpy as np

    target = tmp_path / "real" / "config-v2"  # no suffix: the link's own is the temporary's
    target.parent.mkdir()
    target.write_text("old")
    os.chmod(target, 0o640)
    (tmp_path / "links").mkdir()
    hop = tmp_path / "links" / "hop"
    hop.symlink_to(Path("..") / "real" / "config-v2")  # relative, from another folder
    link = tmp_path / "table.npz"
    link.symlink_to(Path("links") / "hop")  # a chain of two
    with atomic_path(link) as tmp:
        np.savez_compressed(tmp, x=np.arange(3))  # (NumPy appends .npz to a name without it)
    assert link.is_symlink() and hop.is_symlink() and link.resolve() == target
    assert list(np.load(target)["x"]) == [0, 1, 2] and _mode(target) == 0o640
    dangling = tmp_path / "later.toml"
    dangling.symlink_to(tmp_path / "real" / "later.toml")
    write_atomic(dangling, "first")
    assert dangling.is_symlink() and (tmp_path / "real" / "later.toml").read_text() == "first"
    assert sorted(p.name for p in target.parent.iterdir()) == ["config-v2", "later.toml"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["later.toml", "links", "real", "table.npz"]
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    with pytest.raises(OSError), atomic_path(loop):
        raise AssertionError("a path that cannot be written is refused before the block")


def test_a_folder_replacing_a_symlink_leaves_its_target_and_no_debris(tmp_path) -> None:
    import tempfile

    kept = tmp_path / "2026-12-21"
    kept.mkdir()
    (kept / "result.json").write_text("{}")
    (tmp_path / "latest").symlink_to(kept.name)
    new = Path(tempfile.mkdtemp(dir=tmp_path))
    (new / "result.json").write_text("[]")
    final = replace_folder(new, tmp_path / "latest")
    assert not final.is_symlink() and (final / "result.json").read_text() == "[]"
    assert (kept / "result.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["2026-12-21", "latest"]


def test_rows_written_as_csv_read_back_as_written(tmp_path) -> None:
    import csv

    from descent_env.files import write_csv

    rows = [{"run": 1, "note": 'a "quoted", comma'}, {"run": 2, "note": "two\nlines"}]
    path = write_csv(tmp_path / "runs.csv", rows, ["note", "run"])
    with path.open(newline="") as f:
        assert list(csv.DictReader(f)) == [{"note": r["note"], "run": str(r["run"])} for r in rows]
    assert path.read_bytes().startswith(b"note,run\r\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]


def test_list_rows_as_csv_text_read_back_as_written_none_empty() -> None:
    import csv
    import io

    from descent_env.files import csv_text

    rows = [[1, 'a "quoted", comma', None], [2, "two\nlines", 0.5]]
    text = csv_text(["run", "note", "score"], rows)
    assert text.startswith("run,note,score\r\n")  # csv's own line ends
    assert list(csv.reader(io.StringIO(text, newline=""))) == [
        ["run", "note", "score"],
        ["1", 'a "quoted", comma', ""],
        ["2", "two\nlines", "0.5"],
    ]


def test_a_work_folder_removes_those_that_ended_processes_left_and_no_other(tmp_path, dead_pid) -> None:
    from descent_env.files import work_folder

    killed = tmp_path / f".run.training-{dead_pid}.abc"
    (killed / "checkpoints").mkdir(parents=True)
    live = tmp_path / f".run.training-{os.getpid()}.def"  # a run under way in a live process
    other = [tmp_path / f".other.training-{dead_pid}.ghi", tmp_path / ".run.training-old"]
    for folder in (live, *other):
        folder.mkdir()
    new = work_folder(tmp_path, ".run.training-")
    assert new.parent == tmp_path and new.name.startswith(f".run.training-{os.getpid()}.") and new.is_dir()
    assert not killed.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (new, live, *other))


def test_a_lock_held_elsewhere_is_waited_for_said_so_after_the_wait_and_freed_by_a_kill(tmp_path) -> None:
    import signal
    import subprocess
    import sys
    import warnings

    from descent_env.files import one_at_a_time

    path = tmp_path / "table.npz"
    hold = f"import filelock, time\nlock = filelock.FileLock({f'{path}.lock'!r})\nlock.acquire()\n"
    holder = subprocess.Popen(
        [sys.executable, "-c", hold + "print('held', flush=True)\ntime.sleep(120)"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.warns(
            UserWarning, match=r"table\.npz\.lock: still held after 0\.3 s; going on without it"
        ):
            with one_at_a_time(path, wait_s=0.3):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the killed holder's lock is free: no wait, no warning
        with one_at_a_time(path, wait_s=5.0):
            assert (tmp_path / "table.npz.lock").exists()
