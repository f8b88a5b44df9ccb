"""The thesis's chapter-5 views of a Solution: the line coloured by speed between the
road edges, speed and accelerations against s, and the g-g usage."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from descent_env.envelope import Envelope
from descent_env.loads import Loads
from descent_env.render import _pyplot, draw_gg, road_edges
from descent_env.road import Road
from ocp.solution import Solution, node_loads


def plot_solution(road: Road, sol: Solution, folder: str | Path, envelope: Envelope | None = None,
                  rider_line: tuple[np.ndarray, np.ndarray] | None = None) -> list[Path]:  # fmt: skip
    """Write line.png, profiles.png and (with an envelope) gg_usage.png into ``folder``."""
    from matplotlib.collections import LineCollection

    plt = _pyplot()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []

    fig, ax = plt.subplots(figsize=(10, 8), constrained_layout=True)
    left, right = road_edges(road)
    ax.plot(left[:, 0], left[:, 1], "k-", lw=0.7)
    ax.plot(right[:, 0], right[:, 1], "k-", lw=0.7)
    pts = np.column_stack([sol.x_m, sol.y_m])
    seg = np.stack([pts[:-1], pts[1:]], axis=1)
    lc = LineCollection(seg, cmap="viridis", linewidths=2)
    lc.set_array(3.6 * 0.5 * (sol.v_mps[1:] + sol.v_mps[:-1]))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, label="speed [km/h]")
    if rider_line is not None:
        w = road.world(*rider_line)
        ax.plot(w[:, 0], w[:, 1], "r--", lw=1, label="rider")
        ax.legend()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{sol.road_name}: optimal line, {sol.time_s:.2f} s ({sol.status})")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    paths.append(folder / "line.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, constrained_layout=True)
    axes[0].plot(sol.s_m, 3.6 * sol.v_mps)
    axes[0].set_ylabel("v [km/h]")
    axes[1].plot(sol.s_m, sol.ax_mps2, label="a_x")
    axes[1].plot(sol.s_m, sol.ay_mps2, label="a_y")
    axes[1].set_ylabel("a [m/s²]")
    axes[1].legend(fontsize=8)
    axes[2].plot(sol.s_m, sol.n_m)
    axes[2].plot(sol.s_m, road.interp(sol.s_m, "width_left_m"), "k:", lw=0.7)
    axes[2].plot(sol.s_m, -road.interp(sol.s_m, "width_right_m"), "k:", lw=0.7)
    axes[2].set_ylabel("n [m] (+ left)")
    axes[3].plot(sol.s_m, sol.usage)
    axes[3].set_ylabel("g-g usage")
    axes[3].set_xlabel("s [m]")
    for a in axes:
        a.grid(alpha=0.3)
    paths.append(folder / "profiles.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    if envelope is not None:
        fig, ax = plt.subplots(figsize=(7, 7), constrained_layout=True)
        sc = ax.scatter(sol.ay_mps2, sol.ax_mps2, c=sol.s_m, s=4, cmap="plasma")
        fig.colorbar(sc, ax=ax, label="s [m]")
        for i in np.unique(np.linspace(0, sol.nodes - 1, 5).astype(int)):
            loads = node_loads(road, sol.s_m[i], sol.n_m[i], sol.chi_rad[i], sol.v_mps[i])
            loads = Loads(*(float(getattr(loads, k)) for k in ("v_mps", "g_x", "g_y", "g_z", "a_z")))
            _, bx, by = envelope.boundary(loads, 360, sol.margin_mps2)
            draw_gg(ax, bx, by, f"s = {sol.s_m[i]:.0f} m", lw=0.8, alpha=0.7)
        ax.legend(fontsize=7)
        ax.set_title("controls over local envelopes")
        paths.append(folder / "gg_usage.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
