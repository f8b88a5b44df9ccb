"""Parameters: the rider and bike as one rigid body (thesis ch. 3, table E)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

GRAVITY_MPS2 = 9.81

BrakingStrategy = Literal["optimal", "equal_engagement", "front_only"]
BRAKING_STRATEGIES: tuple[str, ...] = ("optimal", "equal_engagement", "front_only")


@dataclass(frozen=True)
class RiderBike:
    """Rider and bike: point mass at height h above the contact line, rear contact
    ``com_to_rear_m`` (b) behind the CoM's foot point, wheelbase w, roll angle free.

    Defaults are the thesis's: 80 kg, h = 1.0 m, w = 0.99 m (Canyon Ultimate CF SL),
    b = 0.45·w (45 % of the static load on the front wheel), C_dA 0.32 m², ρ 1.204 kg/m³,
    μ 0.75 (dry asphalt), P_max 500 W, optimal braking, no roll limit.

    ``braking``: ``optimal`` (free front/rear split), ``equal_engagement`` (both tyres at
    the same F_x/N when braking, the thesis's), ``front_only`` (the rear never brakes).
    ``roll_limit_rad``: the largest lean while pedalling (pedal strike), None for none;
    the thesis's value is 28.5° (:data:`PEDAL_STRIKE_ROLL_RAD`).
    """

    mass_kg: float = 80.0
    com_height_m: float = 1.0
    wheelbase_m: float = 0.99
    com_to_rear_m: float = 0.45 * 0.99
    cda_m2: float = 0.32
    air_density_kgpm3: float = 1.204
    mu: float = 0.75
    max_power_w: float = 500.0
    braking: BrakingStrategy = "optimal"
    roll_limit_rad: float | None = None

    def __post_init__(self) -> None:
        def bad(field: str, value: object, why: str) -> ValueError:
            return ValueError(f"RiderBike.{field}: {why}, got {value!r}")

        for field in ("mass_kg", "com_height_m", "wheelbase_m", "mu"):
            v = getattr(self, field)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise bad(field, v, "must be a finite number > 0")
        for field in ("cda_m2", "air_density_kgpm3", "max_power_w"):
            v = getattr(self, field)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise bad(field, v, "must be a finite number >= 0")
        if not (0 < self.com_to_rear_m < self.wheelbase_m):
            raise bad("com_to_rear_m", self.com_to_rear_m, f"b must lie in (0, w = {self.wheelbase_m})")
        if self.braking not in BRAKING_STRATEGIES:
            raise bad("braking", self.braking, f"must be one of {BRAKING_STRATEGIES}")
        if self.roll_limit_rad is not None and not (0 < self.roll_limit_rad < math.pi / 2):
            raise bad("roll_limit_rad", self.roll_limit_rad, "must lie in (0, π/2) or be None")

    @property
    def com_to_front_m(self) -> float:
        """w − b: the CoM's foot point to the front contact."""
        return self.wheelbase_m - self.com_to_rear_m

    @property
    def front_load_share(self) -> float:
        """Static share of the weight on the front wheel, b / w."""
        return self.com_to_rear_m / self.wheelbase_m

    def drag_n(self, v_mps: float) -> float:
        """Aerodynamic drag ½ ρ C_dA v² (N), acting at the CoM."""
        return 0.5 * self.air_density_kgpm3 * self.cda_m2 * v_mps**2

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


PEDAL_STRIKE_ROLL_RAD = math.radians(28.5)  # thesis §6.2.4

PRESETS: dict[str, RiderBike] = {
    "thesis": RiderBike(),
    "tuck": RiderBike(cda_m2=0.20),  # descending tuck, C_dA 0.19-0.21 m²
    "wet": RiderBike(mu=0.5),
    "front-brake": RiderBike(braking="front_only"),
    "equal-engagement": RiderBike(braking="equal_engagement"),
    "pedal-strike": RiderBike(roll_limit_rad=PEDAL_STRIKE_ROLL_RAD),
}


def preset(name: str) -> RiderBike:
    """A named rider preset (see :data:`PRESETS`)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown rider preset {name!r}; presets: {', '.join(PRESETS)}") from None
