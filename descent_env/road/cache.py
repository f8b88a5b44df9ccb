"""Values derived from a road (its kernel table, speed profiles, lines, plans), built
once per road and key and kept while the road lives: a weak-keyed cache beside the
frozen :class:`~descent_env.road.ribbon.Road`, not inside it."""

from __future__ import annotations

import weakref
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")

_CACHE: weakref.WeakKeyDictionary[Any, dict[Hashable, Any]] = weakref.WeakKeyDictionary()


def derived(road: Any, key: Hashable, build: Callable[[], T]) -> T:
    """``build()``, computed once for ``road`` (by identity) and ``key``."""
    values = _CACHE.setdefault(road, {})
    if key not in values:
        values[key] = build()
    return values[key]
