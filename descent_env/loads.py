"""What the road and the air impose on the rider: the inputs of the g-g envelope."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from descent_env.dynamics import gravity_driving, normal_acceleration
from descent_env.params import GRAVITY_MPS2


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
    ) -> Loads:
        """Loads at a point of a 3D road (DESIGN §3): gravity rotated into D and
        a_z = v ṡ (Ω_x sin χ − Ω_y cos χ)."""
        gx, gy, gz = gravity_driving(pitch_rad, bank_rad, chi_rad)
        az = normal_acceleration(v_mps, chi_rad, n_m, omega_x, omega_y, omega_z)
        return Loads(v_mps, gx, gy, gz, az)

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
