"""The env's picture: a plan view of the road, the rider and its trail, and a speed gauge.

``rgb_array`` frames are drawn on a matplotlib ``Figure`` with its own Agg canvas (no
pyplot, so the process's backend is never switched); ``human`` opens a pyplot window.
"""

from __future__ import annotations

import numpy as np

from descent_env.figures import road_edges
from descent_env.road.ribbon import Road


class EnvView:
    """The env's plan view: road edges, the rider and its trail, a speed gauge. Draws on
    an Agg canvas (``rgb_array``) or a window (``human``)."""

    def __init__(self, road: Road, human: bool = False, size_px: tuple[int, int] = (640, 480)) -> None:
        self.road, self.human = road, human
        size = (size_px[0] / 80, size_px[1] / 80)
        if human:
            import matplotlib.pyplot as plt

            self.fig, self.ax = plt.subplots(figsize=size, dpi=80)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=size, dpi=80)
            FigureCanvasAgg(self.fig)
            self.ax = self.fig.add_subplot()
        left, right = road_edges(road)
        self.ax.plot(left[:, 0], left[:, 1], "k-", lw=0.6)
        self.ax.plot(right[:, 0], right[:, 1], "k-", lw=0.6)
        self.ax.set_aspect("equal", adjustable="box")
        (self.trail,) = self.ax.plot([], [], "-", color="tab:blue", lw=1.2)
        (self.rider,) = self.ax.plot([], [], "o", color="tab:red", ms=6)
        self.gauge = self.ax.text(0.02, 0.95, "", transform=self.ax.transAxes, fontsize=11, va="top",
                                  bbox={"facecolor": "white", "alpha": 0.8})  # fmt: skip
        self.fig.tight_layout()

    def draw(
        self, trail_xy: np.ndarray, v_mps: float, t_s: float, window_m: float = 120.0
    ) -> np.ndarray | None:
        x, y = trail_xy[-1]
        self.trail.set_data(trail_xy[:, 0], trail_xy[:, 1])
        self.rider.set_data([x], [y])
        self.ax.set_xlim(x - window_m, x + window_m)
        self.ax.set_ylim(y - 0.75 * window_m, y + 0.75 * window_m)
        self.gauge.set_text(f"{3.6 * v_mps:5.1f} km/h   t = {t_s:6.2f} s")
        self.fig.canvas.draw()
        if self.human:
            import matplotlib.pyplot as plt

            plt.pause(0.001)
            return None
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self.fig)
