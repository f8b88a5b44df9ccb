"""Versioned task suites: each task a bundled road, a rider, conditions and seeds, in a
``train`` or a held-out ``test`` split, with a Gymnasium id and a content hash.

A suite's tasks never change under its name: changing a road, a rider or a condition
makes a new suite (``descent-v2``), and the hash of each task (road samples, rider,
conditions) tells a stored optimum whether it still belongs to its task.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from descent_env.physics.params import RiderBike, preset
from descent_env.road.bundled import load_road

TRAIN, TEST = "train", "test"
SPLITS = (TRAIN, TEST)
MU_DROP = 0.8  # the μ −20 % variants: a wet road (the env and its optimum both at 0.8 μ)
GPS_NOISE_M = 2.0  # the GPS-noisy map variants: a survey of the road with this error (std)


@dataclass(frozen=True)
class Task:
    """One task of a suite: ``env_kwargs`` make its env (road, rider, conditions)."""

    name: str
    split: str
    road: str
    description: str
    conditions: tuple[tuple[str, Any], ...] = ()  # EnvConfig fields beyond the road and rider
    mu_scale: float = 1.0  # the rider's μ times this
    seeds: tuple[int, ...] = (0,)
    has_optimum: bool = True  # False: a distribution of roads (no one optimum)
    rider: RiderBike = field(default_factory=lambda: preset("thesis"))

    @property
    def true_rider(self) -> RiderBike:
        return replace(self.rider, mu=round(self.rider.mu * self.mu_scale, 6))

    def env_kwargs(self) -> dict[str, Any]:
        """The :class:`~descent_env.env.DescentEnv` keyword arguments of the task."""
        return {"road": self.road, "rider": self.true_rider, **dict(self.conditions)}

    def gym_id(self, suite: str) -> str:
        """``descent_env/Bench-<task>-v<suite version>``, e.g. ``descent_env/Bench-redebus-mu80-v1``."""
        return f"descent_env/Bench-{self.name}-v{suite.rsplit('-v', 1)[1]}"

    def content_hash(self) -> str:
        """SHA-256 (16 hex digits) of what the task is made of that has no rounding: the
        road's name and sample count, the rider and the conditions. The road's geometry is
        checked by :meth:`fingerprint`, within a tolerance (a hash of fitted floats would
        change with the last bits of a platform's arithmetic)."""
        n_points = load_road(self.road).n_points if self.has_optimum else 0
        blob = {"road": self.road, "n_points": n_points, "rider": self.true_rider.as_dict(),
                "conditions": dict(self.conditions)}  # fmt: skip
        return hashlib.sha256(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def fingerprint(self) -> dict[str, float]:
        """Integrals of the road's geometry (m, rad·m, m²): its length, drop, total turn,
        and the integrals of |pitch|, |bank| and width; any change of the road moves them."""
        if not self.has_optimum:
            return {}
        road = load_road(self.road)
        ds = road.spacing_m
        return {
            "length_m": road.length_m,
            "drop_m": road.drop_m,
            "turn_rad": float(np.abs(road.omega_z).sum() * ds),
            "pitch_rad_m": float(np.abs(road.pitch_rad).sum() * ds),
            "bank_rad_m": float(np.abs(road.bank_rad).sum() * ds),
            "width_m2": float(road.width_m.sum() * ds),
        }


def _real(road: str, what: str) -> list[Task]:
    return [
        Task(road, TEST, road, f"{what}, nominal"),
        Task(f"{road}-mu80", TEST, road, f"{what}, μ −20 % (wet)", mu_scale=MU_DROP),
        Task(
            f"{road}-gps2",
            TEST,
            road,
            f"{what}, observed through a GPS survey with {GPS_NOISE_M:g} m error (the ride on the true road)",
            conditions=(("survey_noise_m", GPS_NOISE_M), ("survey_seed", 1)),
        ),
    ]


SUITES: dict[str, tuple[Task, ...]] = {
    "descent-v1": (
        Task("l218-like", TRAIN, "l218-like", "synthetic L218-like descent, 1.85 km, nominal"),
        Task(
            "procedural",
            TRAIN,
            "procedural",  # (no bundled road: a new one each episode)
            "procedural descents (EnvConfig.procedural_* ranges), a new one every episode",
            conditions=(("procedural", True),),
            has_optimum=False,
        ),
        *_real("redebus", "Passo Redebus, 220 m"),
        *_real("sa-calobra", "Sa Calobra, 9.9 km"),
        *_real("mount-panorama", "Mount Panorama descent, 3.2 km"),
        Task("arcalis", TEST, "arcalis", "Ordino-Arcalis, 18.4 km, nominal"),
    ),
}
DEFAULT_SUITE = "descent-v1"


def tasks(suite: str = DEFAULT_SUITE, split: str | None = None) -> tuple[Task, ...]:
    """The tasks of ``suite`` (of one split when given), in the suite's order."""
    if suite not in SUITES:
        raise ValueError(f"suite {suite!r}: unknown; the suites are {', '.join(SUITES)}")
    if split is not None and split not in SPLITS:
        raise ValueError(f"split {split!r}: choose from {', '.join(SPLITS)}")
    return tuple(t for t in SUITES[suite] if split is None or t.split == split)


def task(suite: str, name: str) -> Task:
    found = [t for t in tasks(suite) if t.name == name]
    if not found:
        raise ValueError(
            f"task {name!r}: not in {suite}; its tasks are {', '.join(t.name for t in tasks(suite))}"
        )
    return found[0]
