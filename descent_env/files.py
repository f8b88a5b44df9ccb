"""Writing files so that nothing is lost: each file goes to a temporary beside it and is
renamed into place (a reader, or an interruption, sees the old file or the new one, never
half of one); a run folder is replaced whole."""

from __future__ import annotations

import contextlib
import csv
import glob
import io
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import filelock

#: where Linux states the process's umask
_STATUS = Path("/proc/self/status")


def _umask(folder: Path) -> int:
    """The process's umask: Linux's /proc states it; elsewhere read off a folder made in
    ``folder`` (where the file goes, so known to be writable) with mode 0777 — ``mkdir``
    applies the umask — not by ``os.umask``, which reads it only by setting it: a window in
    which another thread's files get the wrong mode."""
    with contextlib.suppress(OSError, ValueError, StopIteration):
        status = _STATUS.read_text().splitlines()
        return int(next(line for line in status if line.startswith("Umask:")).split()[1], 8)
    parent = Path(tempfile.mkdtemp(prefix=".umask.", dir=folder))
    try:
        probe = parent / "probe"
        probe.mkdir(0o777)
        return 0o777 & ~probe.stat().st_mode
    finally:
        shutil.rmtree(parent, ignore_errors=True)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` when the block
    ends without an error, removed otherwise (SIGINT and SIGTERM-as-exception included).
    The file gets the mode a plain ``open`` would give it (an existing file's, else 0666
    less the umask), not ``mkstemp``'s owner-only 0600. A symlink at ``path`` is kept: the
    file it points to (through any chain of links; made, with its folder, where the link
    dangles) is the one replaced. The temporary ends in ``path``'s own suffixes (``.npz``),
    which writers such as NumPy's append where they are missing."""
    given = Path(path)
    path = Path(os.path.realpath(given)) if given.is_symlink() else given
    path.parent.mkdir(parents=True, exist_ok=True)
    try:  # before the block: a path that cannot be written (a loop of links) loses no work
        mode = path.stat().st_mode & 0o777  # (not setuid/setgid/sticky: open() keeps none)
    except FileNotFoundError:
        mode = 0o666 & ~_umask(path.parent)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=".tmp" + "".join(given.suffixes), dir=path.parent
    )
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        if isinstance(data, str):
            tmp.write_text(data, encoding="utf-8")
        else:
            tmp.write_bytes(data)
    return Path(path)


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """``header`` and ``rows`` (each a sequence of cells, None written empty) as CSV text, csv's own
    line ends."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def write_csv(path: str | Path, rows: list[dict], fieldnames: list[str] | None = None) -> Path:
    """``rows`` as CSV atomically: a header of ``fieldnames`` (default: the first row's
    keys), then one line a row (csv's own line ends, written as they are)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]) if fieldnames is None else fieldnames)
    w.writeheader()
    w.writerows(rows)
    return write_atomic(path, buf.getvalue().encode("utf-8"))


def work_folder(parent: str | Path, prefix: str) -> Path:
    """A new temporary folder in ``parent``, ``<prefix><pid>.<random>`` after this process.
    First deletes the folders of that form that processes now gone on this machine left
    (killed before their own cleanup: SIGKILL, the out-of-memory killer); a live process's,
    and any other name, is left alone."""
    parent = Path(parent)
    for folder in parent.glob(f"{glob.escape(prefix)}*"):
        m = re.fullmatch(re.escape(prefix) + r"(\d+)\..+", folder.name)
        if m and folder.is_dir() and not _alive(int(m.group(1))):
            shutil.rmtree(folder, ignore_errors=True)
    return Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}.", dir=parent))


@contextlib.contextmanager
def one_at_a_time(path: str | Path, wait_s: float = 900.0) -> Iterator[None]:
    """Hold the lock file ``<path>.lock`` (``filelock``: an OS lock, released when its
    process ends, even killed; the empty file stays): one process at a time makes ``path``,
    the others wait and then find it made. Where no lock can be made (a read-only folder, a
    file system without locks) none is held; after ``wait_s`` of waiting (a stale lock of a
    file system without OS locks) it goes on without, saying so."""
    lock: filelock.FileLock | None = filelock.FileLock(f"{path}.lock")
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        lock.acquire(timeout=wait_s)
    except filelock.Timeout:
        warnings.warn(f"{path}.lock: still held after {wait_s:g} s; going on without it", stacklevel=3)
        lock = None
    except (OSError, NotImplementedError):
        lock = None
    try:
        yield
    finally:
        if lock is not None:
            lock.release()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: a check, nothing sent
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's: alive
        pass
    return True


def replace_folder(new: str | Path, final: str | Path) -> Path:
    """Move the complete folder ``new`` to ``final``, replacing a folder there whole: the
    old one is renamed aside first and deleted only after the new one is in place (a
    symlink there is replaced by the folder, the folder it pointed to left as it was). ``new``
    gets the mode ``mkdir`` would give (0777 less the umask; ``mkdtemp``'s is 0700)."""
    new, final = Path(new), Path(final)
    os.chmod(new, 0o777 & ~_umask(new.parent))
    old = None
    if final.exists() or final.is_symlink():
        old = final.with_name(f".{final.name}.old-{os.getpid()}")
        os.replace(final, old)
    try:
        os.replace(new, final)
    except BaseException:
        if old is not None:
            os.replace(old, final)
        raise
    if old is not None and old.is_symlink():
        old.unlink()
    elif old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return final
