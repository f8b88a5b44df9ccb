"""Every command and snippet of the README and docs runs as written.

The fenced ``bash`` and ``python`` blocks of README.md and docs/*.md are run from the
repository's root, in document order: a bash block line by line (``\\`` continues a line,
``#`` starts a comment), a python block as one script. Blocks right after a
``<!-- slow -->`` line (training, long solves, benchmarks) run only with ``-m slow``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FIRST = ("pip install", "python -m pytest")  # the set-up and test commands: what runs this test


def blocks() -> list[tuple[str, int, str, str, bool]]:
    """(file, line, language, code, slow) of every fenced bash/python block."""
    out = []
    for path in DOCS:
        lines = path.read_text().splitlines()
        i = 0
        while i < len(lines):
            m = re.match(r"^```(bash|python)\s*$", lines[i])
            if not m:
                i += 1
                continue
            slow = i > 0 and lines[i - 1].strip() == "<!-- slow -->"
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            out.append((path.name, i + 1, m.group(1), "\n".join(lines[i + 1 : j]), slow))
            i = j + 1
    return out


def commands(code: str) -> list[str]:
    """A bash block's commands: continuation lines joined, comments and blanks dropped."""
    joined = re.sub(r"\\\n\s*", " ", code)
    out = []
    for line in joined.splitlines():
        line = re.sub(r"(^|\s)#.*$", "", line).strip()
        if line and not line.startswith(FIRST):
            out.append(line)
    return out


def run_block(language: str, code: str, where: str) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    bin_dir = str(Path(sys.executable).parent)
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")  # this environment's `descent` and `python`
    runs = (
        [["bash", "-c", c] for c in commands(code)] if language == "bash" else [[sys.executable, "-c", code]]
    )
    for argv in runs:
        done = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, (
            f"{where}: {argv[-1][:200]!r} exited {done.returncode}:\n{done.stderr[-2000:]}"
        )


QUICK = [b for b in blocks() if not b[4]]
SLOW = [b for b in blocks() if b[4]]


def test_the_docs_have_blocks_to_run() -> None:
    assert len(QUICK) >= 8 and SLOW


@pytest.mark.parametrize(("doc", "line", "language", "code"), [b[:4] for b in QUICK],
                         ids=[f"{b[0]}:{b[1]}" for b in QUICK])  # fmt: skip
def test_quick_blocks_run_as_written(doc: str, line: int, language: str, code: str) -> None:
    run_block(language, code, f"{doc}:{line}")


@pytest.mark.slow
@pytest.mark.parametrize(("doc", "line", "language", "code"), [b[:4] for b in SLOW],
                         ids=[f"{b[0]}:{b[1]}" for b in SLOW])  # fmt: skip
def test_slow_blocks_run_as_written(doc: str, line: int, language: str, code: str) -> None:
    run_block(language, code, f"{doc}:{line}")
