"""Compare two ribbons of the same road, e.g. our fit against a peer's."""

from __future__ import annotations

import numpy as np

from descent_env.road.geometry import project_to_polyline
from descent_env.road.ribbon import Road


def compare_roads(road: Road, reference: Road) -> dict[str, float]:
    """RMS and max differences of ``road`` from ``reference`` along the reference.

    Each reference grid point is matched to the nearest point of ``road`` (3D), and the
    quantities are compared there: the centerline offset, z, pitch, bank, Ω_z and the
    total width.
    """
    ref_xyz = np.column_stack([reference.x_m, reference.y_m, reference.z_m])
    j, t, dist = project_to_polyline(ref_xyz, np.column_stack([road.x_m, road.y_m, road.z_m]))
    s = road.s_m[j] + t * road.spacing_m
    out: dict[str, float] = {
        "n_compared": int(len(s)),
        "length_diff_m": road.length_m - reference.length_m,
        "offset_rms_m": float(np.sqrt(np.mean(dist**2))),
        "offset_max_m": float(dist.max()),
    }
    for name in ("z_m", "pitch_rad", "bank_rad", "omega_z", "width_m"):
        mine = (
            road.interp(s, "width_left_m") + road.interp(s, "width_right_m")
            if name == "width_m"
            else road.interp(s, name)
        )
        d = mine - getattr(reference, name)
        key = name.removesuffix("_m").removesuffix("_rad")
        unit = {"z_m": "_m", "pitch_rad": "_rad", "bank_rad": "_rad", "omega_z": "_1pm"}.get(name, "_m")
        out[f"{key}_rms{unit}"] = float(np.sqrt(np.mean(d**2)))
        out[f"{key}_max{unit}"] = float(np.abs(d).max())
    return out
