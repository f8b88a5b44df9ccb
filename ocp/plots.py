"""The thesis's chapter-5 views of a Solution: the line coloured by speed between the
road edges, speed and accelerations against s, and the g-g usage."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from descent_env.envelope.query import Envelope
from descent_env.figures import draw_gg, pyplot, road_edges, save_figure
from descent_env.physics.loads import Loads
from descent_env.road.ribbon import Road
from ocp.solution import Solution


def file_stem(name: str) -> str:
    """A road's name as a file-name stem (letters, digits, '-', '_')."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name).strip("_") or "road"


def plot_solution(road: Road, sol: Solution, folder: str | Path, envelope: Envelope | None = None,
                  rider_line: tuple[np.ndarray, np.ndarray] | None = None) -> list[Path]:  # fmt: skip
    """Write ROAD_line.png, ROAD_profiles.png and (with an envelope) ROAD_gg_usage.png
    into ``folder`` (ROAD: the road's name, so that solves of several roads share a folder)."""
    from matplotlib.collections import LineCollection

    plt = pyplot()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem, paths = file_stem(sol.road_name), []
    state = "optimum" if sol.converged else f"NOT converged ({sol.status})"

    fig, ax = plt.subplots(figsize=(10, 8), constrained_layout=True)
    left, right = road_edges(road)
    near = (road.s_m >= sol.s_m[0] - 20.0) & (road.s_m <= sol.s_m[-1] + 20.0)  # the solved stretch
    left, right = left[near], right[near]
    ax.plot(left[:, 0], left[:, 1], "k-", lw=0.7, label="road edges")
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
    ax.legend(loc="best", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{sol.road_name}: {state} line, {sol.time_s:.2f} s")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    paths.append(save_figure(fig, folder / f"{stem}_line.png", dpi=110))

    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, constrained_layout=True)
    axes[0].plot(sol.s_m, 3.6 * sol.v_mps, label="speed")
    axes[0].set_ylabel("v [km/h]")
    axes[1].plot(sol.s_m, sol.ax_mps2, label="a_x (forward)")
    axes[1].plot(sol.s_m, sol.ay_mps2, label="a_y (left)")
    axes[1].set_ylabel("a [m/s²]")
    axes[2].plot(sol.s_m, sol.n_m, label="line n")
    axes[2].plot(sol.s_m, road.interp(sol.s_m, "width_left_m"), "k:", lw=0.7, label="road edges")
    axes[2].plot(sol.s_m, -road.interp(sol.s_m, "width_right_m"), "k:", lw=0.7)
    axes[2].set_ylabel("n [m] (+ left)")
    axes[3].plot(sol.s_m, sol.usage, label="share of the g-g envelope used")
    axes[3].set_ylabel("g-g usage")
    axes[3].set_xlabel("s [m]")
    for a in axes:
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{sol.road_name}: {state}, {sol.time_s:.2f} s; speed, accelerations, line and envelope "
                 "usage along the road")  # fmt: skip
    paths.append(save_figure(fig, folder / f"{stem}_profiles.png", dpi=110))

    if envelope is not None:
        paths.append(plot_gg_usage(road, sol, envelope, folder / f"{stem}_gg_usage.png"))
    return paths


def plot_gg_usage(road: Road, sol: Solution, envelope: Envelope, path: str | Path) -> Path:
    """The controls in the g-g diagram, coloured by the share of their own node's envelope
    they use; the envelopes of five nodes (the hardest braking, the most left and right,
    the strongest drive, the slowest point) drawn with their node's control marked. Each
    node's envelope differs with its speed and loads, so a point is judged by its own."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 6.5), constrained_layout=True)
    sc = ax.scatter(sol.ay_mps2, sol.ax_mps2, c=sol.usage, s=4, cmap="inferno_r", vmin=0.0, vmax=1.0)
    fig.colorbar(sc, ax=ax, label="share of its own node's envelope used")
    picks = {"hardest braking": int(np.argmin(sol.ax_mps2)), "most left": int(np.argmax(sol.ay_mps2)),
             "most right": int(np.argmin(sol.ay_mps2)), "strongest drive": int(np.argmax(sol.ax_mps2)),
             "slowest": int(np.argmin(sol.v_mps))}  # fmt: skip
    extent = [sol.ay_mps2.min(), sol.ay_mps2.max(), sol.ax_mps2.min(), sol.ax_mps2.max()]
    for (label, i), colour in zip(picks.items(), ("C0", "C1", "C2", "C3", "C4"), strict=True):
        at = (float(getattr(sol, k)[i]) for k in ("s_m", "n_m", "chi_rad", "v_mps"))
        loads = Loads.at(road, *at)
        _, bx, by = envelope.boundary(loads, 360, sol.margin_mps2)
        draw_gg(ax, bx, by, f"{label}: s = {sol.s_m[i]:.0f} m, {3.6 * sol.v_mps[i]:.0f} km/h", lw=0.9,
                color=colour)  # fmt: skip
        ax.plot(sol.ay_mps2[i], sol.ax_mps2[i], "o", ms=7, mfc="none", color=colour)
        extent = [min(extent[0], by.min()), max(extent[1], by.max()), min(extent[2], bx.min()),
                  max(extent[3], bx.max())]  # fmt: skip
    pad = 0.05 * max(extent[1] - extent[0], extent[3] - extent[2])
    ax.set_xlim(extent[0] - pad, extent[1] + pad)
    ax.set_ylim(extent[2] - pad, extent[3] + pad)
    ax.set_aspect("equal", adjustable="box")  # (draw_gg's datalim would widen the limits again)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{sol.road_name}: the controls and five nodes' envelopes (circled: that node's control)",
                 fontsize=9)  # fmt: skip
    return save_figure(fig, path, dpi=110)


def plot_run_analysis(road: Road, analysis, path: str | Path, title: str = "") -> Path:
    """One run (a :class:`ocp.ride_analysis.RunAnalysis`): the lines over the road, the
    speed profiles of the rider and both optima, and the time gap to the optimum along s."""
    plt = pyplot()
    a, r = analysis, analysis.rider
    fig = plt.figure(figsize=(13, 7), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.4))
    plan = fig.add_subplot(grid[:, 0])
    left, right = road_edges(road)
    for edge in (left, right):
        plan.plot(edge[:, 0], edge[:, 1], "k-", lw=0.7)
    for label, s, n, style in (
        ("optimum", a.free.s_m, a.free.n_m, "g-"),
        ("optimum on the rider's line", a.fixed.s_m, a.fixed.n_m, "b-"),
        ("rider (estimate)", r.s_m, r.n_m, "r--"),
    ):
        w = road.world(s, n)
        plan.plot(w[:, 0], w[:, 1], style, lw=1.2, label=label)
    plan.set_aspect("equal", adjustable="datalim")
    plan.legend(fontsize=7)
    plan.set_xlabel("east x [m]")
    plan.set_ylabel("north y [m]")
    speed = fig.add_subplot(grid[0, 1])
    gap = fig.add_subplot(grid[1, 1], sharex=speed)
    for label, s, v, t, style in (
        (f"optimum {a.free.time_s:.2f} s", a.free.s_m, a.free.v_mps, a.free.t_s, "g-"),
        (f"on the rider's line {a.fixed.time_s:.2f} s", a.fixed.s_m, a.fixed.v_mps, a.fixed.t_s, "b-"),
        (f"rider {a.run.time_s:.2f} s", r.s_m, r.v_mps, r.t_s, "r-"),
    ):
        speed.plot(s, 3.6 * v, style, label=label)
        gap.plot(s, t - np.interp(s, a.free.s_m, a.free.t_s), style)
    for _, lo, _ in a.segments[1:]:
        for axis in (speed, gap):
            axis.axvline(lo, color="0.6", lw=0.6, ls=":")
    speed.set_ylabel("v [km/h]")
    speed.legend(fontsize=7)
    gap.set_ylabel("time behind the optimum [s]")
    gap.set_xlabel("s [m]")
    for axis in (speed, gap):
        axis.grid(alpha=0.3)
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_loss_split(rows: list[dict], path: str | Path, title: str = "") -> Path:
    """Per run: the loss to the optimum, stacked as line choice and speed/braking."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    k = np.arange(1, len(rows) + 1)
    line = np.array([r["line_loss_s"] for r in rows])
    speed = np.array([r["speed_loss_s"] for r in rows])
    ax.bar(k, line, color="tab:blue", label="line choice (fixed line − optimum)")
    ax.bar(k, speed, bottom=np.where(speed >= 0, line, 0), color="tab:red",
           label="speed and braking (rider − fixed line)")  # fmt: skip
    ax.plot(k, [r["loss_s"] for r in rows], "k_", ms=20, label="total loss")
    ax.set_xlabel("run")
    ax.set_ylabel("time lost to the optimum [s]")
    ax.set_xticks(k)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title)
    return save_figure(fig, path)


def plot_ride_gg(road: Road, analysis, envelope: Envelope, path: str | Path, title: str = "") -> Path:
    """A run's g-g diagram the thesis's way (a_y across, a_x up): the rider's points (from
    the inverse dynamics of the estimated path, coloured by the share of the grip used
    under each point's own loads, :attr:`RiderGG.usage`), the optimum's in grey, and the envelope at the run's
    lowest and highest speed on the road's mean grade there."""
    plt = pyplot()
    a, gg = analysis, analysis.gg
    fig, ax = plt.subplots(figsize=(7, 7), constrained_layout=True)
    ax.scatter(a.free.ay_mps2, a.free.ax_mps2, s=3, c="0.6", label="optimum")
    sc = ax.scatter(gg.ay_mps2, gg.ax_mps2, s=6, c=gg.usage, cmap="inferno_r", vmin=0.0, vmax=1.0,
                    label="rider (estimate)")  # fmt: skip
    fig.colorbar(sc, ax=ax, label="share of the grip used (power limit left out)")
    pitch = float(np.mean(road.interp(gg.s_m, "pitch_rad")))
    for v, colour in ((float(a.rider.v_mps.min()), "tab:blue"), (float(a.rider.v_mps.max()), "tab:green")):
        _, bx, by = envelope.boundary(Loads.on_road(v, pitch), 360)
        label = f"envelope at {3.6 * v:.0f} km/h, grade {100 * np.tan(pitch):.1f} %"
        draw_gg(ax, bx, by, label, lw=1.0, color=colour)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title or f"{road.name}: g-g usage")
    return save_figure(fig, path, dpi=110)
