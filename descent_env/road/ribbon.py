"""The road as a ribbon on a uniform arc-length grid (DESIGN §2).

Frames: inertial x east, y north, z up. The road frame at arc length s has the tangent t,
the lateral axis l pointing LEFT and the normal m = t × l; its orientation is Euler Z-Y-X,
R = Rz(heading)·Ry(pitch)·Rx(bank), with pitch positive nose-down (downhill) and bank
positive left-edge-up. The lateral offset n is positive to the left, on the road when
-width_right_m <= n <= width_left_m.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from descent_env.errors import RoadDataError, check_finite
from descent_env.road.cache import derived

# what a road can be: the steepest paved streets are about 37 % (20°), banked tracks and
# velodromes up to about 45°; beyond these a fit is wrong (a bad elevation, a glitch)
MAX_PITCH_RAD = float(np.arctan(1.0))  # a grade of 100 %
MAX_BANK_RAD = float(np.radians(55.0))
#: Least 1 − n Ω_z a path may keep (n: its offset, toward the centre of curvature): nearer,
#: the (s, n) frame folds (Road.folds for the edges, planning.qss.line_geometry for a line)
MIN_FRAME_STRETCH = 0.05
_ARRAY_FIELDS = (
    "s_m",
    "x_m",
    "y_m",
    "z_m",
    "heading_rad",
    "pitch_rad",
    "bank_rad",
    "dheading_radpm",
    "dpitch_radpm",
    "dbank_radpm",
    "width_left_m",
    "width_right_m",
)


@dataclass(frozen=True)
class SmoothingReport:
    """How far the smoothed centerline lies from the input points: nearest distance in 3D
    (``rms_m``, ``max_m``) and in the plan view (``*_plan_m``), metres."""

    rms_m: float
    max_m: float
    rms_plan_m: float
    max_plan_m: float
    n_input: int
    method: str

    @staticmethod
    def exact(n_input: int, method: str = "exact (no smoothing)") -> SmoothingReport:
        return SmoothingReport(0.0, 0.0, 0.0, 0.0, n_input, method)


@dataclass(frozen=True)
class RoadSegment:
    """A named stretch of road, [s_start_m, s_end_m), e.g. for segment times."""

    name: str
    s_start_m: float
    s_end_m: float


@dataclass(frozen=True, eq=False)
class Road:
    """A 3D road ribbon sampled on a uniform arc-length grid.

    The Euler-angle rates ``d*_radpm`` are derivatives with respect to s (rad/m); the
    angular velocity of the road frame per metre (``omega_x/y/z``, road axes) is derived
    from them (DESIGN §2). All arrays are read-only.
    """

    name: str
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    heading_rad: np.ndarray
    pitch_rad: np.ndarray
    bank_rad: np.ndarray
    dheading_radpm: np.ndarray
    dpitch_radpm: np.ndarray
    dbank_radpm: np.ndarray
    width_left_m: np.ndarray
    width_right_m: np.ndarray
    closed: bool = False
    smoothing: SmoothingReport = field(default_factory=lambda: SmoothingReport.exact(0))
    source: str = ""
    notes: tuple[str, ...] = ()
    segments: tuple[RoadSegment, ...] = ()
    origin_deg: tuple[float, float] | None = None  # (lat, lon) of x = y = 0 for geographic data

    def __post_init__(self) -> None:
        where = self.source or self.name
        n = None
        for name in _ARRAY_FIELDS:
            a = np.array(getattr(self, name), dtype=float)
            if a.ndim != 1:
                raise RoadDataError(where, name, f"must be a 1-D array, got shape {a.shape}")
            if n is None:
                n = a.size
            elif a.size != n:
                raise RoadDataError(where, name, f"has {a.size} samples, s_m has {n}")
            check_finite(a, where, name)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if n is None or n < 2:
            raise RoadDataError(where, "s_m", f"needs at least 2 grid points, got {n}")
        ds = np.diff(self.s_m)
        if ds.min() <= 0 or ds.max() - ds.min() > 1e-6 * ds.mean() + 1e-9:
            raise RoadDataError(
                where, "s_m", f"must be a uniform increasing grid (steps {ds.min()}..{ds.max()})"
            )
        for name in ("width_left_m", "width_right_m"):
            w = getattr(self, name)
            if w.min() < 0:
                i = int(np.argmin(w))
                raise RoadDataError(where, name, f"negative width {w[i]} at s = {self.s_m[i]:.1f} m")
        for name, limit, what in (("pitch_rad", MAX_PITCH_RAD, "grade"), ("bank_rad", MAX_BANK_RAD, "bank")):
            a = np.abs(getattr(self, name))
            if a.max() > limit:
                i = int(np.argmax(a))
                shown = f"{100 * np.tan(a[i]):.0f} %" if what == "grade" else f"{np.degrees(a[i]):.0f}°"
                raise RoadDataError(
                    where, name, f"a {what} of {shown} at s = {self.s_m[i]:.1f} m is no road "
                    f"(limit {np.degrees(limit):.0f}°): check the elevations or the bank there",
                )  # fmt: skip

    # ------------------------------------------------------------------ derived
    @cached_property
    def omega_x(self) -> np.ndarray:
        """Twist (bank) rate of the road frame about t, 1/m: γ' − θ' sin ϑ."""
        return _ro(self.dbank_radpm - self.dheading_radpm * np.sin(self.pitch_rad))

    @cached_property
    def omega_y(self) -> np.ndarray:
        """Pitch rate about l, 1/m (> 0 over a crest): ϑ' cos γ + θ' cos ϑ sin γ."""
        return _ro(
            self.dpitch_radpm * np.cos(self.bank_rad)
            + self.dheading_radpm * np.cos(self.pitch_rad) * np.sin(self.bank_rad)
        )

    @cached_property
    def omega_z(self) -> np.ndarray:
        """Geodesic curvature about m, 1/m (> 0 turning left): θ' cos ϑ cos γ − ϑ' sin γ."""
        return _ro(
            self.dheading_radpm * np.cos(self.pitch_rad) * np.cos(self.bank_rad)
            - self.dpitch_radpm * np.sin(self.bank_rad)
        )

    @cached_property
    def domega_x(self) -> np.ndarray:
        """dΩ_x/ds, 1/m² (second-order differences on the grid; periodic on closed roads)."""
        return _ro(self._ds(self.omega_x))

    @cached_property
    def domega_z(self) -> np.ndarray:
        """dΩ_z/ds, 1/m² (second-order differences on the grid; periodic on closed roads)."""
        return _ro(self._ds(self.omega_z))

    def _ds(self, a: np.ndarray) -> np.ndarray:
        """d/ds of grid values: central differences, second-order one-sided at open ends."""
        h = self.spacing_m
        if self.closed:  # the last node repeats the first (s = L is s = 0)
            loop = a[:-1]
            d = (np.roll(loop, -1) - np.roll(loop, 1)) / (2 * h)
            return np.append(d, d[0])
        return np.gradient(a, h, edge_order=2) if a.size > 2 else np.gradient(a, h)

    @cached_property
    def grade(self) -> np.ndarray:
        """Grade tan(pitch), positive downhill (0.05 = a 5 % descent)."""
        return _ro(np.tan(self.pitch_rad))

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def spacing_m(self) -> float:
        return self.length_m / (self.s_m.size - 1)

    @property
    def n_points(self) -> int:
        return int(self.s_m.size)

    @property
    def drop_m(self) -> float:
        """Elevation lost from start to finish (positive for a descent)."""
        return float(self.z_m[0] - self.z_m[-1])

    @cached_property
    def horizontal_length_m(self) -> float:
        return float(np.sum(np.hypot(np.diff(self.x_m), np.diff(self.y_m))))

    @property
    def mean_grade(self) -> float:
        """Drop over horizontal distance (positive for a descent)."""
        return self.drop_m / self.horizontal_length_m

    @property
    def max_grade(self) -> float:
        """Steepest downhill grade on the grid."""
        return float(self.grade.max())

    @property
    def min_radius_m(self) -> float:
        """Smallest radius of geodesic curvature 1/|Ω_z| (inf on a straight road)."""
        k = float(np.abs(self.omega_z).max())
        return float("inf") if k == 0 else 1.0 / k

    @property
    def width_m(self) -> np.ndarray:
        return self.width_left_m + self.width_right_m

    @property
    def folds(self) -> bool:
        """Whether an edge comes near the centre of curvature somewhere (1 − w Ω_z ≤
        :data:`MIN_FRAME_STRETCH` on the inner side): a bend tighter than the road is wide,
        where the ribbon's (s, n) frame folds."""
        inner = np.where(self.omega_z > 0, self.width_left_m, self.width_right_m)
        return bool((1 - inner * np.abs(self.omega_z) <= MIN_FRAME_STRETCH).any())

    # ------------------------------------------------------------------ queries
    def interp(self, s: np.ndarray | float, name: str) -> np.ndarray:
        """Linear interpolation of the grid quantity ``name`` (a field or ``omega_*``,
        ``grade``) at arc lengths s. Closed roads wrap s; open roads clamp to the ends."""
        i, w = self._locate(s)
        a = getattr(self, name)
        if name == "heading_rad" and self.closed:
            # heading is unwrapped: add the whole turns of the laps that s wrapped over
            laps = np.floor((np.asarray(s, dtype=float) - self.s_m[0]) / self.length_m)
            turn = self.heading_rad[-1] - self.heading_rad[0]
            return a[i] * (1 - w) + a[i + 1] * w + laps * turn
        return a[i] * (1 - w) + a[i + 1] * w

    def sample(self, s: np.ndarray | float, names: tuple[str, ...]) -> np.ndarray:
        """Several quantities at once (shape s.shape + (len(names),)): one cell lookup for
        all, the env's per-step path. Heading is not wrapped on closed roads here."""
        i, w = self._locate(s)
        base, slope = np.split(self.cell_table(names)[i], 2, axis=-1)  # one gather for both
        return base + np.asarray(w)[..., None] * slope

    def cell_table(self, names: tuple[str, ...]) -> np.ndarray:
        """Per cell (n − 1 rows): the quantities ``names`` at its start, then their change
        over it, side by side (built once per road and names)."""

        def build() -> np.ndarray:
            table = np.column_stack([getattr(self, k) for k in names])
            return np.hstack([table[:-1], np.diff(table, axis=0)])

        return derived(self, ("cell table", names), build)

    def _locate(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Grid cell index and weight of s on the uniform grid."""
        s = np.asarray(s, dtype=float)
        u = (s - self.s_m[0]) / self.spacing_m
        last = self.s_m.size - 1
        u = np.mod(u, last) if self.closed else np.clip(u, 0.0, last)
        i = np.minimum(u.astype(np.intp), last - 1)
        return i, u - i

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """Unit tangent t at s, shape (..., 3)."""
        return tangent_vector(self.interp(s, "heading_rad"), self.interp(s, "pitch_rad"))

    def lateral(self, s: np.ndarray | float) -> np.ndarray:
        """Unit lateral axis l (pointing left) at s, shape (..., 3)."""
        return lateral_vector(
            self.interp(s, "heading_rad"), self.interp(s, "pitch_rad"), self.interp(s, "bank_rad")
        )

    def world(self, s: np.ndarray | float, n: np.ndarray | float = 0.0) -> np.ndarray:
        """World coordinates (x, y, z) of the point at arc length s and lateral offset n
        (left positive), p(s) + n·l(s), on the ribbon plane; shape (..., 3)."""
        p = np.stack([self.interp(s, k) for k in ("x_m", "y_m", "z_m")], axis=-1)
        return p + np.asarray(n, dtype=float)[..., None] * self.lateral(s)

    # ------------------------------------------------------------------ transforms
    def reversed(self) -> Road:
        """The same road ridden the other way: s' = L − s, left and right swapped."""
        flip = slice(None, None, -1)
        return replace(
            self,
            s_m=self.s_m[-1] - self.s_m[flip] + self.s_m[0],
            x_m=self.x_m[flip],
            y_m=self.y_m[flip],
            z_m=self.z_m[flip],
            heading_rad=self.heading_rad[flip] + np.pi,
            pitch_rad=-self.pitch_rad[flip],
            bank_rad=-self.bank_rad[flip],
            dheading_radpm=-self.dheading_radpm[flip],
            dpitch_radpm=self.dpitch_radpm[flip],
            dbank_radpm=self.dbank_radpm[flip],
            width_left_m=self.width_right_m[flip],
            width_right_m=self.width_left_m[flip],
            segments=tuple(
                RoadSegment(g.name, self.s_m[-1] - g.s_end_m, self.s_m[-1] - g.s_start_m)
                for g in reversed(self.segments)
            ),
            notes=(*self.notes, "reversed"),
        )

    def section(self, s_start_m: float, s_end_m: float, name: str | None = None) -> Road:
        """The open road from ``s_start_m`` to ``s_end_m``, cut at the nearest grid points
        (the samples themselves, nothing re-interpolated), its s starting at 0."""
        i, j = (int(round((s - self.s_m[0]) / self.spacing_m)) for s in (s_start_m, s_end_m))
        if not 0 <= i < j < self.n_points:
            raise ValueError(
                f"{self.name}: section [{s_start_m}, {s_end_m}] m must lie within [0, {self.length_m:.1f}] m"
            )
        cut = slice(i, j + 1)
        a = self.s_m[i]
        return replace(
            self,
            name=name or self.name,
            closed=False,
            **{k: getattr(self, k)[cut] for k in _ARRAY_FIELDS if k != "s_m"},
            s_m=self.s_m[cut] - a,
            segments=tuple(
                RoadSegment(g.name, max(g.s_start_m, a) - a, min(g.s_end_m, self.s_m[j]) - a)
                for g in self.segments
                if g.s_end_m > a and g.s_start_m < self.s_m[j]
            ),
            notes=(*self.notes, f"section s = {a:.1f} .. {self.s_m[j]:.1f} m of {self.name}"),
        )

    def mirrored(self) -> Road:
        """The road mirrored left to right (y → −y): curvature, bank and widths swap sides."""
        return replace(
            self,
            y_m=-self.y_m,
            heading_rad=-self.heading_rad,
            bank_rad=-self.bank_rad,
            dheading_radpm=-self.dheading_radpm,
            dbank_radpm=-self.dbank_radpm,
            width_left_m=self.width_right_m,
            width_right_m=self.width_left_m,
            notes=(*self.notes, "mirrored"),
            origin_deg=None,
        )

    def summary(self) -> dict[str, object]:
        """The figures of ``descent road info`` (plain JSON-serialisable values)."""
        return {
            "name": self.name,
            "source": self.source,
            "closed": self.closed,
            "length_m": round(self.length_m, 3),
            "drop_m": round(self.drop_m, 3),
            "mean_grade": round(self.mean_grade, 5),
            "max_grade": round(self.max_grade, 5),
            "min_radius_m": round(self.min_radius_m, 3),
            "n_points": self.n_points,
            "spacing_m": round(self.spacing_m, 4),
            "z_start_m": round(float(self.z_m[0]), 2),
            "z_end_m": round(float(self.z_m[-1]), 2),
            "width_min_m": round(float(self.width_m.min()), 3),
            "width_max_m": round(float(self.width_m.max()), 3),
            "bank_min_rad": round(float(self.bank_rad.min()), 5),
            "bank_max_rad": round(float(self.bank_rad.max()), 5),
            "smoothing_rms_m": round(self.smoothing.rms_m, 4),
            "smoothing_max_m": round(self.smoothing.max_m, 4),
            "smoothing_rms_plan_m": round(self.smoothing.rms_plan_m, 4),
            "smoothing_max_plan_m": round(self.smoothing.max_plan_m, 4),
            "smoothing_method": self.smoothing.method,
            "n_input_points": self.smoothing.n_input,
            "notes": list(self.notes),
        }


def concatenate(roads: list[Road], name: str, spacing_m: float = 1.0) -> tuple[Road, np.ndarray, np.ndarray]:
    """Roads end to end on one uniform grid, each resampled at ``spacing_m`` (and cut to a
    whole number of steps): the joined road and each road's start and end s. The cell
    between two roads joins unrelated ends, so nothing may cross it: riders on road k start
    at its start and finish at its end (what :class:`descent_env.env.DescentVectorEnv` does
    with a pool of procedural roads, to batch riders on different roads)."""
    parts: dict[str, list[np.ndarray]] = {k: [] for k in _ARRAY_FIELDS}
    starts, ends, s0 = [], [], 0.0
    for road in roads:
        local = np.arange(int(np.floor(road.length_m / spacing_m + 1e-9)) + 1) * spacing_m
        for k in _ARRAY_FIELDS[1:]:
            parts[k].append(road.interp(road.s_m[0] + local, k))
        parts["s_m"].append(s0 + local)
        starts.append(s0)
        ends.append(s0 + local[-1])
        s0 += local[-1] + spacing_m
    joined = Road(name=name, **{k: np.concatenate(v) for k, v in parts.items()})
    return joined, np.array(starts), np.array(ends)


def tangent_vector(heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """R·e_x for R = Rz(θ)Ry(ϑ)Rx(γ): (cos θ cos ϑ, sin θ cos ϑ, −sin ϑ)."""
    heading, pitch = np.asarray(heading), np.asarray(pitch)
    cp = np.cos(pitch)
    return np.stack([np.cos(heading) * cp, np.sin(heading) * cp, -np.sin(pitch)], axis=-1)


def lateral_vector(heading: np.ndarray, pitch: np.ndarray, bank: np.ndarray) -> np.ndarray:
    """R·e_y: the road's left-pointing lateral axis."""
    heading, pitch, bank = np.asarray(heading), np.asarray(pitch), np.asarray(bank)
    ch, sh = np.cos(heading), np.sin(heading)
    sp, sb, cb = np.sin(pitch), np.sin(bank), np.cos(bank)
    return np.stack([ch * sp * sb - sh * cb, sh * sp * sb + ch * cb, np.cos(pitch) * sb], axis=-1)


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a
