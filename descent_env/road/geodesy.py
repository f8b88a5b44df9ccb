"""Latitude/longitude to a local east-north frame, and elevation kept as z.

A tangent-plane (ENU) frame would drop the ground by d²/2R (8 m at 10 km) and fake a
descent, so the horizontal coordinates use a local equirectangular projection on the
WGS84 ellipsoid, x = N(φ) cos φ (λ − λ₀), y = M(φ̄)(φ − φ₀), and z is the elevation as
given. Over the few tens of kilometres of a road its scale error is below 1e-4.
"""

from __future__ import annotations

import numpy as np

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


def latlon_to_local(
    lat_deg: np.ndarray, lon_deg: np.ndarray, lat0_deg: float, lon0_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """East and north metres of (lat, lon) from the origin (lat0, lon0)."""
    lat = np.deg2rad(np.asarray(lat_deg, dtype=float))
    lon = np.deg2rad(np.asarray(lon_deg, dtype=float))
    lat0, lon0 = np.deg2rad(lat0_deg), np.deg2rad(lon0_deg)
    sin2 = np.sin(lat) ** 2
    prime_vertical = WGS84_A_M / np.sqrt(1 - WGS84_E2 * sin2)
    mid = 0.5 * (lat + lat0)
    meridian = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * np.sin(mid) ** 2) ** 1.5
    dlon = np.angle(np.exp(1j * (lon - lon0)))  # wrap across the antimeridian
    return prime_vertical * np.cos(lat) * dlon, meridian * (lat - lat0)


def local_to_latlon(
    x_m: np.ndarray, y_m: np.ndarray, lat0_deg: float, lon0_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`latlon_to_local` (fixed-point on the mean latitude; well under
    a millimetre over tens of kilometres after three rounds)."""
    x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    lat0 = np.deg2rad(lat0_deg)
    lat = np.full_like(y, lat0)
    for _ in range(3):
        mid = 0.5 * (lat + lat0)
        lat = lat0 + y / (WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * np.sin(mid) ** 2) ** 1.5)
    prime_vertical = WGS84_A_M / np.sqrt(1 - WGS84_E2 * np.sin(lat) ** 2)
    return np.rad2deg(lat), lon0_deg + np.rad2deg(x / (prime_vertical * np.cos(lat)))
