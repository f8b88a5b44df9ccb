"""What the road and the air impose on the rider: the inputs of the g-g envelope."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from descent_env.physics.dynamics import point_loads, road_point
from descent_env.physics.params import GRAVITY_MPS2


@dataclass(frozen=True)
class Loads:
    """Speed, gravity in the driving frame D (m/s²) and the surface's normal acceleration
    a_z (m/s²). Scalars, or numpy arrays that broadcast together."""

    v_mps: Any
    g_x: Any = 0.0
    g_y: Any = 0.0
    g_z: Any = -GRAVITY_MPS2
    a_z: Any = 0.0

    @staticmethod
    def on_road(
        v_mps: Any,
        pitch_rad: Any = 0.0,
        bank_rad: Any = 0.0,
        chi_rad: Any = 0.0,
        n_m: Any = 0.0,
        omega_x: Any = 0.0,
        omega_y: Any = 0.0,
        omega_z: Any = 0.0,
        domega_x: Any = 0.0,
        domega_z: Any = 0.0,
    ) -> Loads:
        """Loads at a point of a 3D road (DESIGN §3, :func:`~descent_env.physics.dynamics.point_loads`):
        gravity in D, the surface tilted at offset n, and the normal acceleration of the
        ribbon's exact kinematics (Ω' in 1/m²)."""
        gx, gy, gz, az = point_loads(n_m, chi_rad, v_mps, pitch_rad, bank_rad, omega_x, omega_y, omega_z,
                                     domega_x, domega_z)  # fmt: skip
        return Loads(v_mps, gx, gy, gz, az)

    @staticmethod
    def at(road: Any, s_m: Any, n_m: Any, chi_rad: Any, v_mps: Any) -> Loads:
        """The loads of ``road`` (a :class:`~descent_env.road.Road`) on a rider at the
        state (s, n, χ, v): scalars or arrays."""
        pitch, bank, ox, oy, oz, dox, doz = road_point(road, s_m)
        return Loads.on_road(v_mps, pitch, bank, chi_rad, n_m, ox, oy, oz, dox, doz)

    def validated(self, where: str = "Loads") -> Loads:
        """The same loads as float arrays; NaN or non-positive speeds raise."""
        fields = {k: np.asarray(getattr(self, k), dtype=float) for k in ("v_mps", "g_x", "g_y", "g_z", "a_z")}
        for k, a in fields.items():
            if not np.isfinite(a).all():
                raise ValueError(f"{where}: {k} must be finite, got {a[~np.isfinite(a)].ravel()[:3]}")
        if (fields["v_mps"] <= 0).any():
            raise ValueError(
                f"{where}: v_mps must be > 0, got {fields['v_mps'][fields['v_mps'] <= 0].ravel()[:3]}"
            )
        return Loads(**fields)
