"""What an episode rides: its road (fixed, procedural, or drawn from a pool) and its start."""

from __future__ import annotations

import functools
import warnings

import numpy as np

from descent_env.env.config import EnvConfig
from descent_env.env.core import qss_speed
from descent_env.envelope.query import Envelope
from descent_env.road.ribbon import Road
from descent_env.road.survey import surveyed_road
from descent_env.road.synthetic import procedural_road


def draw_pool_road(rng: np.random.Generator, cfg: EnvConfig, named: list[Road]) -> int:
    """The pool road of an episode: a procedural seed k < K (uniform), or K + j for the
    named road j, drawn with the named roads' share of the pool's length."""
    if not named:
        return int(rng.integers(cfg.procedural_pool))
    lengths = np.array([r.length_m for r in named])
    share = lengths.sum() / (lengths.sum() + cfg.procedural_pool * cfg.procedural_length_m)
    if rng.uniform() < share:
        return cfg.procedural_pool + int(rng.choice(len(named), p=lengths / lengths.sum()))
    return int(rng.integers(cfg.procedural_pool))


def procedural(seed: int, cfg: EnvConfig, pooled: bool) -> Road:
    """The procedural road ``seed`` of ``cfg``'s distribution (a pool's roads built once)."""
    build = _pooled_road if pooled else procedural_road
    ranges = {name: tuple(getattr(cfg, f"procedural_{name}"))
              for name in ("radius_m", "width_m", "grade", "straight_m", "angle_deg")}  # fmt: skip
    return build(seed, cfg.procedural_length_m, **ranges)


#: Surveys drawn for a procedural road until one is a ribbon (one that does not fold)
SURVEY_DRAWS = 10


def pool_map(road: Road, k: int, cfg: EnvConfig) -> Road:
    """The map procedural road ``k`` (a pool's index or a fresh road's seed) is observed
    through: with ``survey_noise_m``, on a ``survey_share`` of the roads, its own GPS survey
    (:func:`surveyed_road`), both drawn from (``survey_seed``, k); else the road itself.
    A survey that folds (:attr:`Road.folds`: a fit's end curling at a bend of the finish
    made a 2.2 m radius on a 3.2 m lane) is drawn again, up to :data:`SURVEY_DRAWS` times,
    then the road is seen through itself."""
    if not cfg.survey_noise_m:
        return road
    rng = np.random.default_rng((cfg.survey_seed, k))
    if rng.uniform() >= cfg.survey_share:
        return road
    for _ in range(SURVEY_DRAWS):
        survey = surveyed_road(road, cfg.survey_noise_m, seed=int(rng.integers(2**63)))
        if not survey.folds:
            return survey
    warnings.warn(
        f"{road.name}: {SURVEY_DRAWS} surveys with {cfg.survey_noise_m:g} m error all fold: "
        "the road is its own map", stacklevel=2,
    )  # fmt: skip
    return road


def safe_start(road: Road, envelope: Envelope, cfg: EnvConfig, s_m: float, mu: float) -> float:
    """A random start's speed: v0, or less where the centerline's quasi-steady speed at
    ``s_m`` is lower (scaled by √(μ/μ_rider) for a randomised μ: the friction limits')."""
    v_qss = float(np.interp(s_m, road.s_m, qss_speed(road, envelope, cfg.gg_margin_mps2)))
    return float(min(cfg.v0_mps, v_qss * np.sqrt(min(1.0, mu / envelope.rider.mu))))


_pooled_road = functools.lru_cache(maxsize=1024)(procedural_road)
