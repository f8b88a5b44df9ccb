"""The g-g envelope: the exact small database, and its vectorised queries (a numpy API
over the compiled point kernels of :mod:`descent_env.physics.kernels`, which the env's step
calls directly) and smooth constraint (CasADi), written once (DESIGN §4).

Reduced coordinates (see :mod:`descent_env.envelope.build`): per unit mass, the normal load is
``nu = a_z − g_z`` and the tyre force over the normal load is

    τ_x = (a_x − g_x + F_d/m) / nu,     τ_y = (a_y − g_y) / nu,

feasible when τ lies in the bike's τ-shape (the table: radius ρ(β) about an interior point
c, β measured from +τ_y, a periodic cubic spline in β, linear in μ) and τ_x ≤ π =
P_max / (m v nu). A safety margin δ (m/s²) shrinks the radius by δ / nu, everywhere but the
power limit (forward acceleration).

The *usage* of an acceleration is its gauge about c: the factor by which the ray from c
must be scaled to reach it, max(|τ − c| / ρ_δ, (τ_x − c_x) / (π − c_x)). It is ≤ 1 exactly
when feasible, 1 on the boundary. ``clip`` scales an infeasible request along that ray
onto the boundary: continuous, and the identity inside.
"""

from __future__ import annotations

import hashlib
import json
import stat
import warnings
import zipfile
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from descent_env.files import atomic_path, one_at_a_time
from descent_env.physics import kernels
from descent_env.physics.loads import Loads
from descent_env.physics.params import RiderBike

_TINY = kernels.TINY


class EnvelopeFileError(ValueError):
    """An envelope file that cannot be used for the rider at hand."""


TABLE_ARRAYS = ("mu_grid", "beta_rad", "center_tau", "rho_tau")


def table_digest(table: dict[str, Any]) -> str:
    """SHA-256 of a table's numbers (float64, C order): what the ``sha256`` entry holds."""
    h = hashlib.sha256()
    for name in TABLE_ARRAYS:
        a = np.ascontiguousarray(np.asarray(table[name], dtype=np.float64))
        h.update(f"{name}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class Envelope:
    """The g-g envelope of one rider: the τ-shape table and the map to accelerations."""

    rider: RiderBike
    mu_grid: np.ndarray  # (n_mu,)
    beta_rad: np.ndarray  # (n_beta,) uniform from −π
    center_tau: np.ndarray  # (2,) interior point c, the same for every μ
    rho_tau: np.ndarray  # (n_mu, n_beta)
    coef: np.ndarray  # (n_mu, n_beta, 4) cubic pieces ρ = Σ coef_k (β − β_j)^k
    key: str = ""
    build_s: float = float("nan")

    # ------------------------------------------------------------------ creation
    @staticmethod
    def from_table(rider: RiderBike, table: dict[str, Any], where: str = "table") -> Envelope:
        from descent_env.envelope.build import TABLE_VERSION, shape_params

        version = int(np.asarray(table["version"]))
        if version != TABLE_VERSION:
            raise EnvelopeFileError(f"{where}: version: {version}, this code reads version {TABLE_VERSION}")
        built_for = json.loads(str(np.asarray(table["shape_params"])))
        wanted = json.loads(json.dumps(shape_params(rider), sort_keys=True))
        if built_for != wanted:
            diff = {k: (built_for.get(k), wanted[k]) for k in wanted if built_for.get(k) != wanted[k]}
            raise EnvelopeFileError(
                f"{where}: shape_params: built for other parameters (file, rider): {diff}"
            )
        if "sha256" in table and str(np.asarray(table["sha256"])) != table_digest(table):
            raise EnvelopeFileError(f"{where}: sha256: the table's content does not match its hash (altered)")
        beta = np.asarray(table["beta_rad"], dtype=float)
        rho = np.asarray(table["rho_tau"], dtype=float)
        centers = np.asarray(table["center_tau"], dtype=float)
        mu_grid = np.asarray(table["mu_grid"], dtype=float)
        if rho.shape != (len(mu_grid), len(beta)) or not np.isfinite(rho).all() or (rho <= 0).any():
            raise EnvelopeFileError(f"{where}: rho_tau: shape {rho.shape} or values unusable")
        if not np.allclose(centers, centers[0]):
            raise EnvelopeFileError(f"{where}: center_tau: differs between μ slices")
        return Envelope(
            rider=rider,
            mu_grid=mu_grid,
            beta_rad=beta,
            center_tau=centers[0],
            rho_tau=rho,
            coef=_periodic_spline_coefficients(beta, rho),
            key=str(np.asarray(table["key"])),
            build_s=float(np.asarray(table.get("build_s", np.nan))),
        )

    @staticmethod
    def load(path: str | Path, rider: RiderBike) -> Envelope:
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                table = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise EnvelopeFileError(f"{path}: file: cannot be read as an envelope ({e})") from None
        missing = {"version", "shape_params", "mu_grid", "beta_rad", "center_tau", "rho_tau", "key", "sha256"}
        missing -= set(table)
        if missing:
            raise EnvelopeFileError(f"{path}: {sorted(missing)[0]}: missing from the envelope file")
        return Envelope.from_table(rider, table, str(path))

    @staticmethod
    def for_rider(
        rider: RiderBike,
        rebuild: bool = False,
        verbose: bool = False,
        mu_grid: tuple[float, ...] | None = None,
        n_directions: int | None = None,
    ) -> Envelope:
        """The envelope of ``rider``: from the cache (by parameter hash) or built now
        (6-15 s on 2 cores for the default grid of μ and directions)."""
        from descent_env.envelope.build import N_DIRECTIONS, cache_dir, mu_grid_for, table_key

        mu_grid = mu_grid_for(rider) if mu_grid is None else tuple(mu_grid)
        n_directions = n_directions or N_DIRECTIONS
        if not (mu_grid[0] <= rider.mu <= mu_grid[-1]):
            raise ValueError(
                f"RiderBike.mu: {rider.mu} lies outside the table's μ range [{mu_grid[0]}, {mu_grid[-1]}]"
            )
        path = cache_dir() / f"gg_{table_key(rider, mu_grid, n_directions)}.npz"
        seen = None if rebuild else _stamp(path)
        if seen and (found := _read(path, rider, seen)) is not None:
            return found
        # one process builds a table at a time (a sweep's runs, or the test workers, start
        # together on a fresh cache): the others wait for it and read it
        with one_at_a_time(path):
            now = None if rebuild else _stamp(path)
            if now and now != seen and (found := _read(path, rider, now)) is not None:  # made while we waited
                return found
            return _build(rider, mu_grid, n_directions, path, verbose)

    def with_rider(self, rider: RiderBike) -> Envelope:
        """The same table for a rider of the same shape (mass, C_dA, power, μ may differ)."""
        from descent_env.envelope.build import shape_params

        if shape_params(rider) != shape_params(self.rider):
            raise ValueError(
                "with_rider: the shape parameters (h, w, b, braking, roll limit) differ; build a new table"
            )
        return Envelope(
            rider,
            self.mu_grid,
            self.beta_rad,
            self.center_tau,
            self.rho_tau,
            self.coef,
            self.key,
            self.build_s,
        )

    def rounded(self, degrees: float) -> Envelope:
        """A conservative copy with the shape's corners rounded over ``degrees``: the
        radius is eroded (a running minimum) and then averaged over the same window, so it
        never exceeds the exact one. For the OCP: at the exact shape's corners the spline
        turns within one 0.125° cell and IPOPT's Hessian there is far from convex."""
        rho, coef = _rounded_table(self, float(degrees))
        if rho is None:
            return self
        return Envelope(
            self.rider, self.mu_grid, self.beta_rad, self.center_tau, rho, coef,
            f"{self.key}-rounded{degrees:g}", self.build_s,
        )  # fmt: skip

    # ------------------------------------------------------------------ the shape
    @cached_property
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(coef, mu_grid, par) for :mod:`descent_env.physics.kernels`, par in ENVELOPE_FIELDS order."""
        r = self.rider
        par = [*self.center_tau, r.mass_kg, r.drag_n(1.0), r.max_power_w, self.beta_rad[1] - self.beta_rad[0]]
        return np.ascontiguousarray(self.coef), np.ascontiguousarray(self.mu_grid), np.array(par, dtype=float)

    def rho(self, beta: Any, mu: Any = None) -> np.ndarray:
        """Radius of the τ-shape about c in direction β (from +τ_y), at friction μ."""
        return self._spline(beta, mu, False)

    def _drho(self, beta: Any, mu: Any) -> np.ndarray:
        """dρ/dβ."""
        return self._spline(beta, mu, True)

    def _spline(self, beta: Any, mu: Any, deriv: bool) -> np.ndarray:
        """The cubic on β's cell, linear between the μ slices (or its β-derivative)."""
        beta, mu = np.broadcast_arrays(np.asarray(beta, dtype=float), self._mu(mu))
        coef, grid, par = self.kernel_args
        return kernels.spline_many(beta.flatten(), mu.flatten(), coef, grid, par[5], deriv).reshape(
            beta.shape
        )

    def _mu(self, mu: Any) -> np.ndarray:
        """μ as a float array (the rider's when None), checked against the table's range."""
        mu = np.asarray(self.rider.mu if mu is None else mu, dtype=float)
        lo, hi = self.mu_grid[0], self.mu_grid[-1]
        if not np.isfinite(mu).all() or (mu < lo - 1e-12).any() or (mu > hi + 1e-12).any():
            raise ValueError(f"envelope: mu must lie in the table's range [{lo}, {hi}], got {mu}")
        return mu

    def _mu_weights(self, mu: Any) -> tuple[np.ndarray, np.ndarray]:
        mu = self._mu(mu)
        i = np.clip(np.searchsorted(self.mu_grid, mu, side="right") - 1, 0, len(self.mu_grid) - 2)
        w = (mu - self.mu_grid[i]) / (self.mu_grid[i + 1] - self.mu_grid[i])
        return i, w

    # ------------------------------------------------------------------ accelerations
    def tau(self, ax: Any, ay: Any, loads: Loads) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(τ_x, τ_y, nu, π) of accelerations (a_x, a_y) under ``loads``."""
        r = self.rider
        ax, ay = np.asarray(ax, dtype=float), np.asarray(ay, dtype=float)
        g_x, g_y, g_z, a_z = _road_loads(loads)
        return kernels.tau_sc(
            ax, ay, _speed(loads), g_x, g_y, g_z, a_z, r.mass_kg, r.drag_n(1.0), r.max_power_w
        )

    def _accel(self, tx: Any, ty: Any, loads: Loads, nu: Any) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`tau`."""
        v = np.asarray(loads.v_mps, dtype=float)
        return kernels.accel_sc(
            tx, ty, nu, v, loads.g_x, loads.g_y, self.rider.mass_kg, self.rider.drag_n(1.0)
        )

    def usage(self, ax: Any, ay: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None) -> np.ndarray:
        """The gauge of (a_x, a_y) about the interior point: ≤ 1 feasible, 1 on the edge
        (inf where the road carries no load)."""
        tx, ty, nu, pi = self.tau(ax, ay, loads)
        return self._gauge(tx, ty, nu, pi, margin_mps2, mu)

    def grip_usage(
        self, ax: Any, ay: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None
    ) -> np.ndarray:
        """The gauge of the tyres' shape alone, the power limit left out: the share of the
        grip used (what a recorded ride's estimated accelerations are judged by, where a
        fraction of a m/s² of error would read as a multiple of the power limit)."""
        tx, ty, nu, _ = self.tau(ax, ay, loads)
        return self._gauge(tx, ty, nu, np.inf, margin_mps2, mu)

    def _gauge(self, tx, ty, nu, pi, margin_mps2, mu) -> np.ndarray:
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (tx, ty, nu, pi)), self._mu(mu))
        flat = [a.flatten() for a in arrays]
        coef, grid, par = self.kernel_args
        return kernels.gauge_many(*flat, float(margin_mps2), coef, grid, par).reshape(arrays[0].shape)

    def feasible(
        self, ax: Any, ay: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None
    ) -> np.ndarray:
        return self.usage(ax, ay, loads, margin_mps2, mu) <= 1.0 + 1e-12

    def clip(
        self, ax: Any, ay: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project (a_x, a_y) onto the envelope along the ray from its interior point:
        (a_x, a_y, clipped). Feasible requests come back unchanged. Where the road
        carries no load the only acceleration is the ballistic one (no tyre force)."""
        return self.clip_and_usage(ax, ay, loads, margin_mps2, mu)[:3]

    def clip_and_usage(
        self, ax: Any, ay: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`clip`, and the usage of the clipped acceleration (min(gauge, 1))."""
        ax, ay = np.asarray(ax, dtype=float), np.asarray(ay, dtype=float)
        if np.isnan(ax).any() or np.isnan(ay).any():
            raise ValueError("envelope.clip: NaN acceleration requested")
        arrays = np.broadcast_arrays(ax, ay, _speed(loads), *_road_loads(loads), self._mu(mu))
        coef, grid, par = self.kernel_args
        out = kernels.clip_many(*(a.flatten() for a in arrays), float(margin_mps2), coef, grid, par)
        out = out.reshape((4, *arrays[0].shape))
        return out[0], out[1], out[2] > 0.5, out[3]

    def center_accel(self, loads: Loads) -> tuple[np.ndarray, np.ndarray]:
        """The acceleration of the interior point c, the origin of :meth:`radius`."""
        _, _, nu, _ = self.tau(0.0, 0.0, loads)
        return self._accel(self.center_tau[0], self.center_tau[1], loads, nu)

    def radius(self, alpha_rad: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None) -> np.ndarray:
        """Boundary radius (m/s²) in direction α (from +a_y) about the envelope's interior
        point: a = a_c + r (sin α, cos α) (:meth:`center_accel`). The database's own
        polar form, a direct lookup: r = min(ρ_δ(α), (π − c_x) / sin α) · nu."""
        arrays = np.broadcast_arrays(np.asarray(alpha_rad, dtype=float), _speed(loads), *_road_loads(loads),
                                     self._mu(mu))  # fmt: skip
        coef, grid, par = self.kernel_args
        out = kernels.radius_many(*(a.flatten() for a in arrays), float(margin_mps2), coef, grid, par)
        return out.reshape(arrays[0].shape)

    def check_margin(self, margin_mps2: float, where: str) -> None:
        """Refuse a safety margin that leaves nothing of the envelope: at least its
        smallest radius on a level road at 10 m/s (:meth:`margin_room_mps2`)."""
        room = self.margin_room_mps2(Loads(v_mps=10.0))
        if margin_mps2 >= room:
            raise ValueError(
                f"{where}: gg_margin_mps2 {margin_mps2:g} leaves nothing of the envelope, whose "
                f"smallest radius is {room:.2f} m/s² on a level road"
            )

    def margin_room_mps2(self, loads: Loads, mu: Any = None) -> float:
        """The largest safety margin δ the envelope has room for under ``loads`` (scalar):
        its smallest radius about the interior point, ρ_min ν (m/s²). A margin as large
        leaves nothing in some direction."""
        _, _, nu, _ = self.tau(0.0, 0.0, loads)
        beta = np.linspace(-np.pi, np.pi, 721)
        return float(np.min(self.rho(beta, np.full(beta.shape, self.rider.mu if mu is None else mu))) * nu)

    def radius_from_origin(
        self, alpha_rad: Any, loads: Loads, margin_mps2: float = 0.0, mu: Any = None, far: bool = True
    ) -> np.ndarray:
        """The thesis's radius: in direction α (a = r (sin α, cos α)) seen from a = 0,
        where the ray first leaves the envelope (``far``) or first enters it (0 from a
        feasible origin). NaN where the ray misses. A ray cast: slower than :meth:`radius`."""
        alpha = np.asarray(alpha_rad, dtype=float)
        tx0, ty0, nu, pi = self.tau(0.0, 0.0, loads)
        ex, ey = np.sin(alpha) / nu, np.cos(alpha) / nu  # τ per unit radius
        t_near, t_far = self._ray(tx0, ty0, ex, ey, nu, pi, margin_mps2, mu)
        return t_far if far else t_near

    def _ray(self, tx0, ty0, ex, ey, nu, pi, margin, mu, samples: int = 48):
        """First entry and the exit after it of the ray τ0 + t e (t ≥ 0) through the
        feasible set. The τ-shape is star-shaped about c but not convex (the stoppie and
        wheelie edges curve outwards with lean), so a ray from elsewhere may leave and
        re-enter it: the feasible stretch that matters is the first. It is found on
        ``samples`` points up to the last exit of the shape, then refined."""
        cx, cy = self.center_tau
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (tx0, ty0, ex, ey, nu, pi)))
        shape = arrays[0].shape
        tx0, ty0, ex, ey, nu, pi = (a.ravel() for a in arrays)
        per_ray = mu is not None and np.ndim(mu) > 0
        mu = np.broadcast_to(mu, shape).ravel() if per_ray else mu
        shrink = margin / np.maximum(nu, _TINY)

        def gauge(t, k):
            m = mu[k] if per_ray else mu
            return self._gauge(tx0[k] + t * ex[k], ty0[k] + t * ey[k], nu[k], pi[k], margin, m)

        def h(t, k):  # signed distance past the ρ edge, and its t-derivative
            dx, dy = tx0[k] + t * ex[k] - cx, ty0[k] + t * ey[k] - cy
            r = np.maximum(np.hypot(dx, dy), _TINY)
            beta = np.arctan2(dx, dy)
            m = mu[k] if per_ray else mu
            f = r - (self.rho(beta, m) - shrink[k])
            return f, (dx * ex[k] + dy * ey[k]) / r - self._drho(beta, m) * (dy * ex[k] - dx * ey[k]) / r**2

        def newton(lo, hi, k):  # root of h in [lo, hi] with h(lo) <= 0 < h(hi)
            t = hi.copy()
            for _ in range(60):
                f, df = h(t, k)
                done = np.abs(f) < 1e-13
                if done.all():
                    break
                ins = f <= 0
                lo, hi = np.where(ins, t, lo), np.where(ins, hi, t)
                with np.errstate(divide="ignore", invalid="ignore"):
                    step = t - f / df
                t = np.where(done, t, np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi)))
            return t

        every = np.arange(tx0.size)
        norm = np.sqrt(ex**2 + ey**2)
        t_out = (np.hypot(tx0 - cx, ty0 - cy) + self.rho_tau.max() + 1.0) / norm  # past the shape
        # the last exit of the ρ part bounds the search
        t_last = newton(np.zeros_like(t_out), t_out, every)
        grid = np.linspace(0.0, 1.0, samples + 1)
        ts = t_last[:, None] * grid  # (N, samples+1), includes the origin
        ins = gauge(ts, (every[:, None])) <= 1.0
        rows = np.arange(tx0.size)
        first_in = np.argmax(ins, axis=1)
        hit = ins[rows, first_in]
        after = ins & (np.arange(samples + 1) >= first_in[:, None])
        # first sample outside after the entry (samples: the end point t_last counts as outside)
        out_after = ~after & (np.arange(samples + 1) > first_in[:, None])
        first_out = np.where(out_after.any(axis=1), np.argmax(out_after, axis=1), samples)
        # entry: bisection between the last outside and the first inside sample
        t_near = np.zeros_like(t_out)
        late = np.flatnonzero(first_in > 0)
        if late.size:
            a, b = ts[late, first_in[late] - 1], ts[late, first_in[late]]
            for _ in range(50):
                mid = 0.5 * (a + b)
                ok = gauge(mid, late) <= 1.0
                a, b = np.where(ok, a, mid), np.where(ok, mid, b)
            t_near[late] = b
        # exit: in [last inside, first outside] the ρ part by Newton, or the power line
        lo = ts[rows, np.maximum(first_out - 1, 0)]
        hi = np.where(first_out < samples, ts[rows, first_out], t_last)
        rho_out = h(hi, every)[0] > 0
        t_rho = np.where(rho_out, newton(lo, np.where(rho_out, hi, lo + 1.0), every), np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_pow = np.where(ex > 0, (pi - tx0) / ex, np.inf)
        t_exit = np.minimum(np.where(rho_out, t_rho, hi), t_pow)
        valid = hit & (nu > 0) & (t_exit >= t_near)
        return np.where(valid, t_near, np.nan).reshape(shape), np.where(valid, t_exit, np.nan).reshape(shape)

    def boundary(
        self, loads: Loads, n_directions: int = 72, margin_mps2: float = 0.0, mu: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(α, a_x, a_y) around the envelope of one point (scalar loads). Uniform in α
        from a = 0 when a = 0 is feasible; otherwise uniform about the interior point."""
        alpha = -np.pi + 2 * np.pi * np.arange(n_directions) / n_directions
        if bool(self.feasible(0.0, 0.0, loads, margin_mps2, mu)):
            r = self.radius_from_origin(alpha, loads, margin_mps2, mu)
            return alpha, r * np.sin(alpha), r * np.cos(alpha)
        tx0, ty0, nu, pi = self.tau(0.0, 0.0, loads)
        cx, cy = self.center_tau
        ex, ey = np.sin(alpha), np.cos(alpha)  # rays from c in τ-space
        _, t = self._ray(cx, cy, ex, ey, nu, pi, margin_mps2, mu)
        ax, ay = self._accel(cx + t * ex, cy + t * ey, loads, nu)
        return np.arctan2(ax, ay), ax, ay

    def limits(self, loads: Loads, margin_mps2: float = 0.0, mu: Any = None) -> dict[str, float]:
        """The envelope's extent along the axes through a = 0 (scalar loads): the
        strongest braking, the strongest forward acceleration (negative if it cannot
        hold its speed), and the largest lateral accelerations to the left and right."""
        out = {}
        for name, fwd, back in (("x", np.pi / 2, -np.pi / 2), ("y", 0.0, np.pi)):
            far_f, far_b = (float(self.radius_from_origin(a, loads, margin_mps2, mu)) for a in (fwd, back))
            near_f, near_b = (
                float(self.radius_from_origin(a, loads, margin_mps2, mu, far=False)) for a in (fwd, back)
            )
            hi = far_f if np.isfinite(far_f) else -near_b
            lo = -far_b if np.isfinite(far_b) else near_f
            out[name] = (lo, hi)
        return {
            "max_brake_mps2": -out["x"][0],
            "max_accel_mps2": out["x"][1],
            "max_lateral_left_mps2": out["y"][1],
            "max_lateral_right_mps2": -out["y"][0],
        }

    # ------------------------------------------------------------------ CasADi
    def casadi_constraints(
        self, ax: Any, ay: Any, loads: Loads, margin_mps2: float = 0.0, mu: float | None = None
    ):
        """(g_shape, g_power), both ≤ 0 when feasible, as CasADi expressions of symbolic
        accelerations and loads: g_shape = |τ − c|² / ρ_δ(β)² − 1 (C¹; its gradient is
        bounded and 0 at τ = c, where the angle is undefined and the expression is −1),
        g_power = τ_x − π (linear in τ; usable with P_max = 0)."""
        import casadi as ca

        coef = self.slice_coefficients(mu)
        m = self.rider.mass_kg
        nu = loads.a_z - loads.g_z
        tx = (ax - loads.g_x + self.rider.drag_n(loads.v_mps) / m) / nu
        ty = (ay - loads.g_y) / nu
        cx, cy = (float(c) for c in self.center_tau)
        dx, dy = tx - cx, ty - cy
        r2 = dx**2 + dy**2
        beta = ca.atan2(dx, dy)
        j, t = _spline_cell(beta, float(self.beta_rad[1] - self.beta_rad[0]), len(self.beta_rad), ca)
        # one lookup of the cell's four coefficients (a linear interpolant hit at its nodes)
        lookup = ca.interpolant("gg_cell", "linear", [np.arange(len(coef), dtype=float)], coef.ravel())
        c = lookup(j)
        rho = _horner([c[k] for k in range(4)], t, stacked=False) - margin_mps2 / nu
        g_shape = ca.if_else(r2 > _TINY, r2 / rho**2, 0.0) - 1.0
        g_power = tx - self.rider.max_power_w / (m * loads.v_mps * nu)
        return g_shape, g_power

    def casadi_function(self, margin_mps2: float = 0.0, mu: float | None = None):
        """:meth:`casadi_constraints` as a CasADi Function of
        (a_x, a_y, v, g_x, g_y, g_z, a_z) → (g_shape, g_power), built once per (δ, μ)."""
        return _casadi_function(self, float(margin_mps2), None if mu is None else float(mu))

    def chord(self, mu: float | None = None, n: int = 2001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The shape's vertical chords: a uniform τ_y grid and the lowest and highest τ_x
        on the shape's edge at each τ_y (no power limit); for quasi-steady speed profiles."""
        return _chord(self, None if mu is None else float(mu), n)

    def slice_coefficients(self, mu: float | None = None) -> np.ndarray:
        """Spline coefficients (n_beta, 4) of the shape at one μ (linear in μ)."""
        i, w = self._mu_weights(mu)
        i, w = int(i), float(w)
        return self.coef[i] + w * (self.coef[min(i + 1, len(self.mu_grid) - 1)] - self.coef[i])


def _speed(loads: Loads) -> np.ndarray:
    v = np.asarray(loads.v_mps, dtype=float)
    if not (v > 0).all():  # also catches NaN
        raise ValueError(f"envelope: v_mps must be > 0 and finite, got {v[~(v > 0)].ravel()[:3]}")
    return v


def _road_loads(loads: Loads) -> list[np.ndarray]:
    return [np.asarray(getattr(loads, k), dtype=float) for k in ("g_x", "g_y", "g_z", "a_z")]


def _periodic_spline_coefficients(beta: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Coefficients (n_mu, n_beta, 4), lowest power first, of periodic cubic splines."""
    period = np.append(beta, beta[0] + 2 * np.pi)
    out = np.empty((rho.shape[0], len(beta), 4))
    for i, row in enumerate(rho):
        cs = CubicSpline(period, np.append(row, row[0]), bc_type="periodic")
        out[i] = cs.c[::-1].T  # scipy stores the highest power first
    return out


def _spline_cell(beta: Any, dbeta: float, n: int, xp: ModuleType):
    """Cell index j and offset t of angle β on the uniform periodic grid from −π."""
    u = (beta + np.pi) / dbeta
    j = xp.floor(u)
    t = (u - j) * dbeta
    if xp is np:
        return np.mod(j.astype(np.intp), n), t
    return xp.if_else(j >= n, j - n, xp.if_else(j < 0, j + n, j)), t


def _horner(c: Any, t: Any, stacked: bool = True) -> Any:
    c0, c1, c2, c3 = (c[..., k] for k in range(4)) if stacked else c
    return c0 + t * (c1 + t * (c2 + t * c3))


def _build(
    rider: RiderBike, mu_grid: tuple[float, ...], n_directions: int, path: Path, verbose: bool
) -> Envelope:
    """Build the table, cache it at ``path`` and load it (kept in memory where it cannot be cached)."""
    from descent_env.envelope.build import build_table

    if verbose:
        print(f"building the g-g database ({len(mu_grid)} μ x {n_directions} directions) ...", flush=True)
    table = build_table(rider, mu_grid, n_directions)
    _cached.cache_clear()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, **table)
    except OSError as e:  # a read-only or full cache: use the table without keeping it
        warnings.warn(
            f"{path}: cannot cache the g-g table ({e.strerror or e}); using it unsaved", stacklevel=3
        )
        return Envelope.from_table(rider, table, str(path))
    return _cached(path, rider, _stamp(path))


def _stamp(path: Path) -> tuple[int, int] | None:
    """The file's (mtime, size), None where there is no file (or it cannot be reached)."""
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size) if stat.S_ISREG(st.st_mode) else None


def _read(path: Path, rider: RiderBike, stamp: tuple[int, int]) -> Envelope | None:
    """The cached table, None (saying so) where it is damaged: the cache is ours to rebuild."""
    try:
        return _cached(path, rider, stamp)
    except EnvelopeFileError as e:  # truncated, corrupt or tampered
        warnings.warn(f"{e}; rebuilding it", stacklevel=3)
        return None


@lru_cache(maxsize=8)
def _cached(path: Path, rider: RiderBike, stamp: tuple[int, int]) -> Envelope:
    """The table at ``path`` as it was at ``stamp`` (mtime, size): a file changed since is read again."""
    return Envelope.load(path, rider)


_ROUNDED: dict[tuple[str, float], tuple[np.ndarray | None, np.ndarray | None]] = {}


def _rounded_table(env: Envelope, degrees: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The rounded radii and spline coefficients of :meth:`Envelope.rounded` (None, None
    when the window is a single cell), computed once per table content and angle: a tenth
    of a second that every OCP solve would otherwise repeat."""
    key = (hashlib.sha1(env.rho_tau.tobytes()).hexdigest(), degrees)
    if key in _ROUNDED:
        return _ROUNDED[key]
    dbeta = env.beta_rad[1] - env.beta_rad[0]
    # an odd window, centred on each node, keeps left and right turns symmetric
    width = 2 * int(round(0.5 * degrees / np.rad2deg(dbeta))) + 1
    if width <= 1:
        _ROUNDED[key] = (None, None)
        return _ROUNDED[key]
    from scipy.ndimage import minimum_filter1d, uniform_filter1d

    rho = uniform_filter1d(
        minimum_filter1d(env.rho_tau, width, axis=1, mode="wrap"), width, axis=1, mode="wrap"
    )
    # the spline through the rounded nodes may still overshoot the exact one between
    # nodes: shrink each μ slice by its largest overshoot on a 16x finer grid
    fine = np.linspace(-np.pi, np.pi, 16 * len(env.beta_rad), endpoint=False)
    j, t = _spline_cell(fine, dbeta, len(env.beta_rad), np)
    soft = _horner(_periodic_spline_coefficients(env.beta_rad, rho)[:, j], t)
    rho = rho - np.maximum((soft - _horner(env.coef[:, j], t)).max(axis=1), 0.0)[:, None] - 1e-12
    _ROUNDED[key] = (rho, _periodic_spline_coefficients(env.beta_rad, rho))
    return _ROUNDED[key]


@lru_cache(maxsize=32)
def _casadi_function(env: Envelope, margin_mps2: float, mu: float | None):
    import casadi as ca

    x = ca.SX.sym("x", 7)
    g_shape, g_power = env.casadi_constraints(
        x[0], x[1], Loads(*(x[i] for i in range(2, 7))), margin_mps2, mu
    )
    return ca.Function("gg", [x[0], x[1], x[2], x[3], x[4], x[5], x[6]], [g_shape, g_power])


@lru_cache(maxsize=32)
def _chord(env: Envelope, mu: float | None, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    beta = np.linspace(-np.pi, np.pi, 4 * len(env.beta_rad) + 1)
    rho = env.rho(beta, mu)
    px, py = env.center_tau[0] + rho * np.sin(beta), env.center_tau[1] + rho * np.cos(beta)
    inset = 1e-9 * (py.max() - py.min())  # every line of the uniform grid crosses the edge
    ty = np.linspace(py.min() + inset, py.max() - inset, n)
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    x0, x1, y0, y1 = px[:-1], px[1:], py[:-1], py[1:]
    for j, y in enumerate(ty):  # each edge crossing the line τ_y = y
        cross = (np.minimum(y0, y1) <= y) & (np.maximum(y0, y1) >= y) & (y0 != y1)
        xs = x0[cross] + (y - y0[cross]) * (x1[cross] - x0[cross]) / (y1[cross] - y0[cross])
        if xs.size:
            lo[j], hi[j] = xs.min(), xs.max()
    return ty, lo, hi
