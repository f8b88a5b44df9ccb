"""The result of an OCP solve: arrays along s, solver statistics, the thesis's metrics;
save/load (.npz + JSON summary) and CSV for coaches."""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import cumulative_trapezoid

from descent_env.envelope.query import Envelope
from descent_env.files import atomic_path, write_atomic
from descent_env.physics.dynamics import s_dot
from descent_env.physics.loads import Loads
from descent_env.physics.params import RiderBike
from descent_env.road.ribbon import Road

USAGE_TOLERANCE = 1e-3  # IPOPT's constraint tolerance on the gauge, with room for the node loads' rounding
_ARRAYS = ("s_m", "n_m", "chi_rad", "v_mps", "ax_mps2", "ay_mps2", "t_s", "x_m", "y_m", "z_m", "usage")
ACCEL_THRESHOLD_MPS2 = 0.1  # thesis: braking / accelerating when |a_x| > 0.1 m/s²


CORNER_RADIUS_M = 100.0  # a corner: where the road's radius is below this


def corner_speeds(s_m: np.ndarray, omega_z: np.ndarray, v_mps: np.ndarray) -> list[dict[str, float]]:
    """Per corner (a stretch with radius < 100 m, left or right): where it starts and
    ends, the minimum speed and where, and the exit speed (the thesis's corner metrics)."""
    curved = np.abs(omega_z) > 1 / CORNER_RADIUS_M
    edges = np.flatnonzero(np.diff(np.concatenate([[0], curved.astype(int), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2] - 1, strict=True):
        i = a + int(np.argmin(v_mps[a : b + 1]))
        side = "left" if omega_z[a : b + 1].mean() > 0 else "right"
        out.append(
            {
                "s_start_m": float(s_m[a]),
                "s_end_m": float(s_m[b]),
                "side": side,
                "min_speed_mps": float(v_mps[i]),
                "min_speed_s_m": float(s_m[i]),
                "exit_speed_mps": float(v_mps[b]),
            }
        )
    return out


@dataclass(frozen=True, eq=False)
class Solution:
    """Optimal (or, when ``converged`` is False, merely the last) states and controls."""

    road_name: str
    rider: RiderBike
    s_m: np.ndarray
    n_m: np.ndarray
    chi_rad: np.ndarray
    v_mps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    usage: np.ndarray  # envelope usage (gauge, 1 = on the edge) per node
    status: str
    converged: bool
    iterations: int
    solve_wall_s: float
    build_wall_s: float = 0.0
    margin_mps2: float = 0.0
    segments: tuple[tuple[str, float, float], ...] = ()
    extra: dict = field(default_factory=dict)

    @staticmethod
    def from_states(
        road: Road,
        rider: RiderBike,
        envelope: Envelope,
        s_m: np.ndarray,
        n_m: np.ndarray,
        chi_rad: np.ndarray,
        v_mps: np.ndarray,
        ax_mps2: np.ndarray,
        ay_mps2: np.ndarray,
        margin_mps2: float,
        status: str,
        converged: bool,
        iterations: int,
        solve_wall_s: float,
        build_wall_s: float = 0.0,
        objective_s: float | None = None,
        qss_time_s: float | None = None,
    ) -> Solution:
        oz = road.interp(s_m, "omega_z")
        inv = 1.0 / s_dot(v_mps, chi_rad, n_m, road.interp(s_m, "omega_x"), oz)
        t = cumulative_trapezoid(inv, s_m, initial=0.0)
        world = road.world(s_m, n_m)
        loads = Loads.at(road, s_m, n_m, chi_rad, v_mps)
        usage = envelope.usage(ax_mps2, ay_mps2, loads, margin_mps2)
        worst = int(np.argmax(np.where(np.isfinite(usage), usage, np.inf)))
        if converged and not usage[worst] <= 1.0 + USAGE_TOLERANCE:  # also NaN: a result outside physics
            converged = False
            status = f"{status}, but the envelope usage is {usage[worst]:.4g} > 1 at s = {s_m[worst]:.1f} m"
        segs = tuple((g.name, g.s_start_m, g.s_end_m) for g in road.segments)
        extra = {k: v for k, v in (("objective_s", objective_s), ("qss_time_s", qss_time_s)) if v is not None}
        extra["corners"] = corner_speeds(s_m, oz, v_mps)
        return Solution(
            road.name, rider, s_m, n_m, chi_rad, v_mps, ax_mps2, ay_mps2, t,
            world[:, 0], world[:, 1], world[:, 2], usage, status, converged, iterations,
            solve_wall_s, build_wall_s, margin_mps2, segs, extra,
        )  # fmt: skip

    # ------------------------------------------------------------------ metrics
    @property
    def time_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def nodes(self) -> int:
        return int(self.s_m.size)

    def _share(self, mask: np.ndarray) -> float:
        ds = np.diff(self.s_m)
        m = 0.5 * (mask[1:].astype(float) + mask[:-1])
        return float(np.sum(m * ds) / np.sum(ds))

    @property
    def braking_share(self) -> float:
        """Share of the distance braking, a_x < −0.1 m/s²."""
        return self._share(self.ax_mps2 < -ACCEL_THRESHOLD_MPS2)

    @property
    def accelerating_share(self) -> float:
        """Share of the distance accelerating, a_x > 0.1 m/s²."""
        return self._share(self.ax_mps2 > ACCEL_THRESHOLD_MPS2)

    def segment_times(self) -> dict[str, float]:
        return {
            name: float(np.interp(b, self.s_m, self.t_s) - np.interp(a, self.s_m, self.t_s))
            for name, a, b in self.segments
            if b > self.s_m[0] and a < self.s_m[-1]
        }

    def accuracy(self) -> dict[str, float]:
        """Largest change between neighbouring nodes (thesis table 5.3) and the spacing."""
        ds = np.diff(self.s_m)
        return {
            "max_dv_mps": float(np.abs(np.diff(self.v_mps)).max()),
            "max_dn_m": float(np.abs(np.diff(self.n_m)).max()),
            "max_dchi_rad": float(np.abs(np.diff(self.chi_rad)).max()),
            "max_dax_mps2": float(np.abs(np.diff(self.ax_mps2)).max()),
            "max_day_mps2": float(np.abs(np.diff(self.ay_mps2)).max()),
            "min_spacing_m": float(ds.min()),
            "max_spacing_m": float(ds.max()),
        }

    def summary(self) -> dict[str, object]:
        return {
            "road": self.road_name,
            "status": self.status,
            "converged": self.converged,
            "time_s": round(self.time_s, 4),
            "iterations": self.iterations,
            "solve_wall_s": round(self.solve_wall_s, 3),
            "build_wall_s": round(self.build_wall_s, 3),
            "nodes": self.nodes,
            "mean_speed_mps": round(float((self.s_m[-1] - self.s_m[0]) / self.time_s), 4),
            "max_speed_mps": round(float(self.v_mps.max()), 4),
            "min_speed_mps": round(float(self.v_mps.min()), 4),
            "braking_share": round(self.braking_share, 4),
            "accelerating_share": round(self.accelerating_share, 4),
            "max_usage": round(float(self.usage.max()), 6),
            "qss_time_s": round(self.extra["qss_time_s"], 4) if "qss_time_s" in self.extra else None,
            "gg_margin_mps2": self.margin_mps2,
            "segment_times_s": {k: round(v, 3) for k, v in self.segment_times().items()},
            "corners": self.extra.get("corners", []),
            "accuracy": self.accuracy(),
            "rider": self.rider.as_dict(),
        }

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """``path`` (.npz, arrays and metadata) and a JSON summary beside it, each written
        to a temporary and renamed into place (an interrupted save leaves the old files)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"{path}: a Solution is saved as a .npz file")
        meta = {
            "road_name": self.road_name, "rider": asdict(self.rider), "status": self.status,
            "converged": self.converged, "iterations": self.iterations, "solve_wall_s": self.solve_wall_s,
            "build_wall_s": self.build_wall_s, "margin_mps2": self.margin_mps2,
            "segments": self.segments, "extra": self.extra,
        }  # fmt: skip
        with atomic_path(path) as tmp:
            np.savez_compressed(
                tmp, meta=np.array(json.dumps(meta)), **{k: getattr(self, k) for k in _ARRAYS}
            )
        write_atomic(path.with_suffix(".json"), json.dumps(self.summary(), indent=2))
        return path

    @staticmethod
    def load(path: str | Path) -> Solution:
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in _ARRAYS}
            meta["rider"] = RiderBike(**meta["rider"])
            meta["segments"] = tuple(tuple(g) for g in meta["segments"])
            return Solution(**meta, **arrays)
        except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as e:
            raise ValueError(f"{path}: not a descent Solution file ({e})") from None

    def to_csv(self, path: str | Path) -> Path:
        """One row per node, SI units in the header, for spreadsheets."""
        cols = ("s_m", "t_s", "n_m", "chi_rad", "v_mps", "ax_mps2", "ay_mps2", "usage", "x_m", "y_m", "z_m")
        table = np.column_stack([getattr(self, c) for c in cols])
        with atomic_path(path) as tmp:
            np.savetxt(tmp, table, delimiter=",", header=",".join(cols), comments="", fmt="%.6f")
        return Path(path)
