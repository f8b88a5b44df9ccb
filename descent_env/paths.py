"""Where the package keeps what it can rebuild: the user's cache folder."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def cache_root() -> Path:
    """``$DESCENT_CACHE``, else ``$XDG_CACHE_HOME/descent``, else ``~/.cache/descent``;
    with no usable home (``HOME`` unset or empty, or ``/``), a folder in the temporary
    directory rather than ``/.cache``."""
    if os.environ.get("DESCENT_CACHE"):
        return Path(os.environ["DESCENT_CACHE"])
    if os.environ.get("XDG_CACHE_HOME"):
        return Path(os.environ["XDG_CACHE_HOME"]) / "descent"
    home = os.path.expanduser("~")
    if home in ("", "~", "/") or not os.path.isabs(home):
        return Path(tempfile.gettempdir()) / f"descent-cache-{os.getuid() if hasattr(os, 'getuid') else 0}"
    return Path(home) / ".cache" / "descent"
