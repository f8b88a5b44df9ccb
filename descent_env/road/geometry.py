"""Plain geometry helpers: nearest points on a polyline."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def project_to_polyline(
    points: np.ndarray, vertices: np.ndarray, k: int = 4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point on the polyline ``vertices`` (n, d) for each of ``points`` (m, d).

    Returns (segment index j, fraction t in [0, 1] along segment j → j+1, distance).
    Candidate segments are those next to the k nearest vertices, which finds the true
    nearest segment whenever the vertex spacing is small against the distance between
    separate branches of the line (true of any road grid).
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    vertices = np.asarray(vertices, dtype=float)
    nseg = len(vertices) - 1
    k = min(k, len(vertices))
    _, near = cKDTree(vertices).query(points, k=k)
    near = near.reshape(len(points), k)
    cand = np.concatenate([near - 1, near], axis=1).clip(0, nseg - 1)  # (m, 2k) segments
    return _nearest_of(points, vertices, cand)


def project_in_windows(
    points: np.ndarray, vertices: np.ndarray, first: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point on the polyline ``vertices`` (n, d) for each of ``points`` (m, d),
    among the segments ``first[i]`` … ``last[i]`` only (indices of segments j → j+1, clipped
    to the polyline's; ``last`` below ``first`` means ``first`` alone): the projection of a
    point known to lie near a stretch of the line, which a nearer branch elsewhere (a road
    passing over itself) cannot capture. Returns what :func:`project_to_polyline` returns."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    vertices = np.asarray(vertices, dtype=float)
    nseg = len(vertices) - 1
    first = np.clip(np.asarray(first, dtype=int), 0, nseg - 1)
    last = np.clip(np.maximum(np.asarray(last, dtype=int), first), 0, nseg - 1)
    width = int((last - first).max(initial=0)) + 1
    cand = np.minimum(first[:, None] + np.arange(width), last[:, None])  # (m, width) segments
    return _nearest_of(points, vertices, cand)


def _nearest_of(points: np.ndarray, vertices: np.ndarray, cand: np.ndarray) -> tuple[np.ndarray, ...]:
    """The nearest of the candidate segments ``cand`` (m, c) of each point."""
    a = vertices[cand]  # (m, c, d)
    ab = vertices[cand + 1] - a
    ap = points[:, None, :] - a
    t = np.clip(np.sum(ap * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0.0, 1.0)
    d = np.linalg.norm(ap - t[..., None] * ab, axis=-1)
    best = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    return cand[rows, best], t[rows, best], d[rows, best]
