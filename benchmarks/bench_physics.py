"""The exact ribbon kinematics on the bundled roads, as JSON.

    python benchmarks/bench_physics.py [--roads l218-like redebus ...]

Per road: the optimum (default OCP options), its solve time, and along it how far the
centerline model that the package used before (a_z = v ṡ (Ω_x sin χ − Ω_y cos χ) with
ṡ = v cos χ / (1 − nΩ_z), gravity untilted) lies from the exact loads: the tyres' normal
force per mass (a_z − g_z) and the in-plane gravity, max and RMS (docs/PHYSICS.md).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from descent_env.envelope.query import Envelope
from descent_env.physics.dynamics import gravity_road
from descent_env.physics.loads import Loads
from descent_env.physics.params import RiderBike
from descent_env.road.bundled import BUNDLED, load_road
from ocp.min_time import OcpOptions, solve_min_time


def centerline_model_loads(road, s, n, chi, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g_x, g_y, a_z − g_z) of the old centerline model, for comparison only."""
    ox, oy, oz = (road.interp(s, k) for k in ("omega_x", "omega_y", "omega_z"))
    sd = v * np.cos(chi) / (1 - n * oz)
    bx, by, bz = gravity_road(road.interp(s, "pitch_rad"), road.interp(s, "bank_rad"))
    gx, gy = np.cos(chi) * bx + np.sin(chi) * by, np.cos(chi) * by - np.sin(chi) * bx
    return gx, gy, v * sd * (ox * np.sin(chi) - oy * np.cos(chi)) - bz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--roads", nargs="+", default=list(BUNDLED), choices=list(BUNDLED))
    args = ap.parse_args()
    env = Envelope.for_rider(RiderBike())
    out = {}
    for name in args.roads:
        road = load_road(name)
        t0 = time.perf_counter()
        sol = solve_min_time(road, RiderBike(), OcpOptions(), envelope=env)
        wall = time.perf_counter() - t0
        s, n, chi, v = sol.s_m, sol.n_m, sol.chi_rad, sol.v_mps
        exact = Loads.at(road, s, n, chi, v)
        gx, gy, fz = centerline_model_loads(road, s, n, chi, v)
        d_fz = (exact.a_z - exact.g_z) - fz
        out[name] = {
            "length_m": round(road.length_m, 1),
            "optimal_time_s": round(sol.time_s, 4),
            "converged": sol.converged,
            "iterations": sol.iterations,
            "wall_s": round(wall, 2),
            "normal_force_change_max_mps2": round(float(np.abs(d_fz).max()), 3),
            "normal_force_change_rms_mps2": round(float(np.sqrt(np.mean(d_fz**2))), 3),
            "in_plane_gravity_change_max_mps2": round(
                float(max(np.abs(exact.g_x - gx).max(), np.abs(exact.g_y - gy).max())), 4
            ),
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
