"""An analytic twisted ribbon and a path on it, with the path's exact acceleration from
world coordinates: the reference of the kinematics tests.

Nothing here calls the package's kinematics. The ribbon's frame is built here from its
Euler angles (R = Rz(θ) Ry(ϑ) Rx(γ), DESIGN §2), the centerline integrated from its
tangent, the contact point P(t) = c(s(t)) + n(t) l(s(t)) differentiated numerically in
world coordinates, the surface normal taken from the cross product of P's partial
derivatives, and the driving frame from P's velocity. Only the :class:`Road` built at the
end is the package's: the road model under test, sampled from the same angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from descent_env.road.ribbon import Road

G = 9.81
LENGTH_M = 260.0


@dataclass(frozen=True)
class Angles:
    """θ, ϑ, γ (rad) and their first derivatives in s (rad/m) as sums of sines:
    value = c0 + c1 s + Σ a sin(2π s / λ + φ)."""

    heading: tuple = (0.3, 0.012, ((0.55, 90.0, 0.4), (0.15, 37.0, 1.0)))
    pitch: tuple = (0.07, 0.0, ((0.035, 120.0, 0.2), (0.01, 45.0, 2.0)))
    bank: tuple = (0.01, 0.0, ((0.14, 70.0, 0.7), (0.04, 29.0, 2.5)))  # ±8° over 70 m, and a faster twist

    @staticmethod
    def _eval(spec, s, order):
        c0, c1, waves = spec
        s = np.asarray(s, dtype=float)
        out = np.zeros_like(s) + (c0 + c1 * s if order == 0 else c1 if order == 1 else 0.0)
        for a, lam, phi in waves:
            k = 2 * np.pi / lam
            out = out + a * k**order * np.sin(k * s + phi + order * np.pi / 2)
        return out

    def at(self, s, order: int = 0):
        return tuple(self._eval(spec, s, order) for spec in (self.heading, self.pitch, self.bank))


ANGLES = Angles()


def frame(s) -> np.ndarray:
    """R(s) = Rz(θ) Ry(ϑ) Rx(γ), shape s.shape + (3, 3); columns t, l, m."""
    th, pi, ga = ANGLES.at(s)
    ct, st, cp, sp, cg, sg = np.cos(th), np.sin(th), np.cos(pi), np.sin(pi), np.cos(ga), np.sin(ga)
    one, zero = np.ones_like(ct), np.zeros_like(ct)

    def matrix(rows):
        return np.stack([np.stack(r, -1) for r in rows], -2)

    rz = matrix([(ct, -st, zero), (st, ct, zero), (zero, zero, one)])
    ry = matrix([(cp, zero, sp), (zero, one, zero), (-sp, zero, cp)])
    rx = matrix([(one, zero, zero), (zero, cg, -sg), (zero, sg, cg)])
    return rz @ ry @ rx


_CENTER = solve_ivp(lambda s, c: frame(np.array(s))[:, 0], (0.0, LENGTH_M), np.zeros(3), method="DOP853",
                    rtol=1e-13, atol=1e-12, dense_output=True)  # fmt: skip


def centerline(s) -> np.ndarray:
    """c(s) = ∫ t ds, shape s.shape + (3,)."""
    s = np.asarray(s, dtype=float)
    return _CENTER.sol(s.ravel()).T.reshape(*s.shape, 3)


def point(s, n) -> np.ndarray:
    """P(s, n) = c(s) + n l(s) in world coordinates."""
    return centerline(s) + np.asarray(n, dtype=float)[..., None] * frame(s)[..., :, 1]


def road(spacing_m: float = 0.1, width_m: float = 4.0) -> Road:
    """The package's Road of this ribbon on a uniform grid (angles and rates exact)."""
    s = np.linspace(0.0, LENGTH_M, int(round(LENGTH_M / spacing_m)) + 1)
    c = centerline(s)
    (th, pi, ga), (dth, dpi, dga) = ANGLES.at(s), ANGLES.at(s, 1)
    w = np.full_like(s, width_m)
    return Road("twisted ribbon", s, c[:, 0], c[:, 1], c[:, 2], th, pi, ga, dth, dpi, dga, w, w)


@dataclass(frozen=True)
class Path:
    """s(t) = s0 + u t + b sin(ω_s t); n(t) = n0 + a sin(ω_n t + φ): a rider weaving
    across the road while it speeds up and slows down."""

    s0: float = 20.0
    u: float = 19.0
    b: float = 6.0
    w_s: float = 0.45
    n0: float = 0.4
    a: float = 2.5
    w_n: float = 0.9
    phi: float = 0.3

    def s(self, t, order: int = 0):
        t = np.asarray(t, dtype=float)
        wave = self.b * self.w_s**order * np.sin(self.w_s * t + order * np.pi / 2)
        return wave + (self.s0 + self.u * t if order == 0 else self.u if order == 1 else 0.0)

    def n(self, t, order: int = 0):
        t = np.asarray(t, dtype=float)
        wave = self.a * self.w_n**order * np.sin(self.w_n * t + self.phi + order * np.pi / 2)
        return wave + (self.n0 if order == 0 else 0.0)


def _d(f, x, h, order):
    """Central differences of f at x, sixth order in h (first or second derivative)."""
    w = {1: ((3, 1 / 60), (2, -3 / 20), (1, 3 / 4)), 2: ((3, 1 / 90), (2, -3 / 20), (1, 3 / 2))}[order]
    out = -49 / 18 * f(x) if order == 2 else 0.0
    for k, c in w:
        out = out + c * (f(x + k * h) + (f(x - k * h) if order == 2 else -f(x - k * h)))
    return out / h**order


def world_reference(path: Path, t: np.ndarray) -> dict[str, np.ndarray]:
    """The path's exact kinematics from world coordinates at times t: speed, heading
    against the surface's own t̃ = ∂P/∂s / |∂P/∂s|, acceleration and gravity in the driving
    frame (x along the velocity, z the surface normal), and d/ds of (n, χ, v, t)."""
    pos = lambda tt: point(path.s(tt), path.n(tt))  # noqa: E731
    vel = _d(pos, t, 2e-3, 1)
    acc = _d(pos, t, 2e-3, 2)
    s, n = path.s(t), path.n(t)
    p_s = _d(lambda ss: point(ss, n), s, 1e-2, 1)
    p_n = frame(s)[..., :, 1]
    normal = np.cross(p_s, p_n)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    v = np.linalg.norm(vel, axis=-1)
    x_d = vel / v[..., None]
    y_d = np.cross(normal, x_d)
    t_tilde = p_s / np.linalg.norm(p_s, axis=-1, keepdims=True)
    chi = np.arctan2(np.sum(x_d * p_n, -1), np.sum(x_d * t_tilde, -1))
    g = np.array([0.0, 0.0, -G])
    axes = (x_d, y_d, normal)
    out = {"v": v, "chi": chi, "s": s, "n": n}
    out["a"] = np.stack([np.sum(acc * e, -1) for e in axes], -1)
    out["g"] = np.stack([np.sum(g * e, -1) for e in axes], -1)
    # d/ds of the states along the path: time derivatives over ṡ
    s_dot = path.s(t, 1)
    v_of = lambda tt: np.linalg.norm(_d(pos, tt, 2e-3, 1), axis=-1)  # noqa: E731
    chi_of = lambda tt: world_heading(path, tt)  # noqa: E731
    rates = (path.n(t, 1), _d(chi_of, t, 1e-2, 1), _d(v_of, t, 1e-2, 1), 1.0)
    out["d_ds"] = np.stack([r / s_dot for r in rates], -1)
    return out


def world_heading(path: Path, t: np.ndarray) -> np.ndarray:
    """χ(t) from world coordinates alone (see :func:`world_reference`)."""
    pos = lambda tt: point(path.s(tt), path.n(tt))  # noqa: E731
    vel = _d(pos, t, 2e-3, 1)
    s, n = path.s(t), path.n(t)
    p_s = _d(lambda ss: point(ss, n), s, 1e-2, 1)
    p_n = frame(s)[..., :, 1]
    t_tilde = p_s / np.linalg.norm(p_s, axis=-1, keepdims=True)
    return np.arctan2(np.sum(vel * p_n, -1), np.sum(vel * t_tilde, -1))


def line_reference(n_of_s, s: np.ndarray) -> dict[str, np.ndarray]:
    """A line n(s) ridden at unit speed, from world coordinates: a_y / v² and a_z / v²
    (the lateral curvature on the surface and the normal curvature), and ds_path / ds."""
    curve = lambda ss: point(ss, n_of_s(ss))  # noqa: E731
    d1, d2 = _d(curve, s, 1e-2, 1), _d(curve, s, 1e-2, 2)
    p_s = _d(lambda ss: point(ss, n_of_s(s)), s, 1e-2, 1)
    normal = np.cross(p_s, frame(s)[..., :, 1])
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    speed = np.linalg.norm(d1, axis=-1)
    x_d = d1 / speed[..., None]
    y_d = np.cross(normal, x_d)
    # along the arc length σ of the curve: P_σσ = (d2 − (d2·x_D) x_D) / |d1|²
    return {
        "kappa": np.sum(d2 * y_d, -1) / speed**2,
        "az_per_v2": np.sum(d2 * normal, -1) / speed**2,
        "path_per_s": speed,
    }
