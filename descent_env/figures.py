"""Figures of roads and g-g envelopes, and the helpers every figure of the package uses
(matplotlib imported lazily, so that nothing on a hot path loads it).

May import: ``descent_env.road``, ``descent_env.errors``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from descent_env.files import atomic_path

if TYPE_CHECKING:
    from descent_env.road.ribbon import Road


def pyplot():
    """``matplotlib.pyplot``, imported on first use. The backend is left as matplotlib
    chooses it (Agg where there is no display): files are written with ``save_figure``,
    nothing is shown, and a notebook's or a GUI's backend is never switched."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("plotting needs matplotlib: pip install matplotlib") from e
    return plt


def save_figure(fig, path: str | Path, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` atomically (its folder made as needed) and close it."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    pyplot().close(fig)
    return path


def road_edges(road: Road) -> tuple[np.ndarray, np.ndarray]:
    """World coordinates of the left and right edges, each (n, 3)."""
    return road.world(road.s_m, road.width_left_m), road.world(road.s_m, -road.width_right_m)


def plot_road(road: Road, path: str | Path, points: np.ndarray | None = None) -> Path:
    """Plan view with the edges, elevation profile, and Ω_z, bank and pitch against s.

    ``points`` (m, 2+) are input points to draw over the plan view.
    """
    plt = pyplot()
    fig = plt.figure(figsize=(12, 8), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, width_ratios=(1.1, 1))
    ax_plan = fig.add_subplot(grid[:, 0])
    left, right = road_edges(road)
    ax_plan.plot(left[:, 0], left[:, 1], "k-", lw=0.8)
    ax_plan.plot(right[:, 0], right[:, 1], "k-", lw=0.8)
    ax_plan.plot(road.x_m, road.y_m, "-", color="0.6", lw=0.5, label="centerline")
    if points is not None:
        ax_plan.plot(points[:, 0], points[:, 1], ".", ms=2, color="tab:red", label="input points")
    ax_plan.plot(road.x_m[0], road.y_m[0], "go", label="start")
    ax_plan.plot(road.x_m[-1], road.y_m[-1], "rs", label="finish")
    ax_plan.set_aspect("equal", adjustable="datalim")
    ax_plan.set_xlabel("east x [m]")
    ax_plan.set_ylabel("north y [m]")
    ax_plan.set_title(
        f"{road.name}: {road.length_m / 1000:.2f} km, drop {road.drop_m:.0f} m "
        f"({100 * road.mean_grade:.1f} %), min radius {road.min_radius_m:.1f} m"
    )
    ax_plan.legend(loc="best", fontsize=8)

    panels = [
        (road.z_m, "elevation z [m]"),
        (road.omega_z, "Ω_z curvature [1/m]"),
        (np.rad2deg(road.bank_rad), "bank [deg] (+ left up)"),
        (100 * road.grade, "grade [%] (+ downhill)"),
    ]
    axes = [fig.add_subplot(grid[i, 1]) for i in range(4)]
    for ax, (y, label) in zip(axes, panels, strict=True):
        ax.plot(road.s_m, y, lw=0.9)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        for g in road.segments:
            ax.axvline(g.s_start_m, color="0.8", lw=0.5)
    axes[-1].set_xlabel("s [m]")
    return save_figure(fig, path, dpi=110)


def draw_gg(ax, ax_mps2: np.ndarray, ay_mps2: np.ndarray, label: str | None = None, **style) -> None:
    """One g-g boundary the thesis's way: a_y horizontal, a_x vertical (closed curve)."""
    ax.plot(np.append(ay_mps2, ay_mps2[:1]), np.append(ax_mps2, ax_mps2[:1]), label=label, **style)
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    ax.set_xlabel("a_y [m/s²] (+ left)")
    ax.set_ylabel("a_x [m/s²] (+ forward)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)


def plot_gg(curves: list[tuple[str, np.ndarray, np.ndarray]], path: str | Path, title: str = "") -> Path:
    """A g-g diagram of one or more boundaries (label, a_x, a_y)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 6.5), constrained_layout=True)
    for label, ax_mps2, ay_mps2 in curves:
        draw_gg(ax, ax_mps2, ay_mps2, label)
    if len(curves) > 1:
        ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    return save_figure(fig, path, dpi=110)
