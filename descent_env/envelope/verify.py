"""Check the database against the full steady-motion NLP at random conditions.

Conditions are drawn over the thesis's ranges (its table H.1): v 3-30 m/s, pitch and bank
±0.26 rad, Ω_z ±0.3 1/m, n ±3 m, χ ±π/2 (kept to ±1.3 rad, where ṡ stays away from 0),
twist and pitch rates ±0.4 1/m. Those rates at speed impose normal accelerations of many g
that no rider survives, so draws with |a_z| > a_z_max (default 0.5 g) are rejected and
counted. Each condition gets one random direction α, measured from a = 0 (the thesis's
radius; both the database and the NLP take the first exit of the ray) and from the
envelope's interior point (the reduction itself).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from descent_env.envelope.model import solve_boundary
from descent_env.envelope.query import Envelope
from descent_env.physics.loads import Loads
from descent_env.physics.params import GRAVITY_MPS2


def random_loads(rng: np.random.Generator, a_z_max: float = 0.5 * GRAVITY_MPS2) -> tuple[Loads, int]:
    """One condition over the thesis's ranges, and how many draws were rejected."""
    rejected = 0
    while True:
        v = rng.uniform(3.0, 30.0)
        n, omega_z = rng.uniform(-3.0, 3.0), rng.uniform(-0.3, 0.3)
        loads = Loads.on_road(
            v,
            pitch_rad=rng.uniform(-0.26, 0.26),
            bank_rad=rng.uniform(-0.26, 0.26),
            chi_rad=rng.uniform(-1.3, 1.3),
            n_m=n,
            omega_x=rng.uniform(-0.4, 0.4),
            omega_y=rng.uniform(-0.4, 0.4),
            omega_z=omega_z,
        )
        if 1 - n * omega_z > 0.1 and abs(float(loads.a_z)) <= a_z_max:
            return replace(
                loads, **{k: float(getattr(loads, k)) for k in ("g_x", "g_y", "g_z", "a_z")}
            ), rejected
        rejected += 1


def compare_with_nlp(env: Envelope, n_conditions: int, seed: int = 0) -> dict[str, float | int]:
    """Relative errors of the database's boundary radius against the NLP's."""
    rng = np.random.default_rng(seed)
    rider = env.rider
    errors_origin, errors_center = [], []
    rejected = agree_miss = disagree = 0
    nlp_s = 0.0
    for _ in range(n_conditions):
        loads, rej = random_loads(rng)
        rejected += rej
        alpha = rng.uniform(-math.pi, math.pi)
        t0 = time.perf_counter()
        ref = solve_boundary(rider, loads, alpha)
        nlp_s += time.perf_counter() - t0
        mine = float(env.radius_from_origin(alpha, loads))
        if ref.success and math.isfinite(mine):
            errors_origin.append(abs(mine / ref.r_mps2 - 1))
        elif not ref.success and not math.isfinite(mine):
            agree_miss += 1
        else:
            disagree += 1
        # from the interior point: the database's direct lookup
        a_c = env.center_accel(loads)
        ref_c = solve_boundary(rider, loads, alpha, origin_mps2=(float(a_c[0]), float(a_c[1])))
        if ref_c.success:
            errors_center.append(abs(float(env.radius(alpha, loads)) / ref_c.r_mps2 - 1))
        else:
            disagree += 1
    return {
        "n_conditions": n_conditions,
        "rejected_draws": rejected,
        "n_compared_from_origin": len(errors_origin),
        "n_both_miss": agree_miss,
        "n_disagree": disagree,
        "max_rel_error_from_origin": float(max(errors_origin, default=0.0)),
        "max_rel_error_from_center": float(max(errors_center, default=0.0)),
        "nlp_solve_ms": 1000 * nlp_s / n_conditions,
    }
