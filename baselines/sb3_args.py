"""The Stable-Baselines3 keyword arguments a run may set, and their checks.

Every name a sweep row's ``sb3`` table, ``descent train --sb3``, a search's draw or a run's
``meta.json`` gives must be one descent knows for that algorithm, and every value must lie
in its range — checked where it enters, so a bad value is a ``ValueError`` naming the field
and the value, not SB3's error mid-training (``n_critics = 0``: "optimizer got an empty
parameter list") nor a run silently trained on nonsense (γ = 2, τ = 0, ``gradient_steps =
0``, a layer of width 0 all train without a word from SB3). Also the ``"lin_X"`` schedule
notation and the two arguments descent adds to SB3's (``normalize_reward``,
``action_noise_std``).

Imports: :mod:`descent_env.errors` only (checking needs no SB3 class).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from descent_env.errors import check_known_fields, check_number

#: names that descent sets itself, or that would name a class or a place to write: refused
REFUSED = {
    "seed": "the run's seed is the sweep's seeds / descent train --seed",
    "device": "descent trains on the CPU",
    "verbose": "descent sets SB3's verbosity",
    "tensorboard_log": "descent writes the run's logs into its folder",
    "env": "the env is the row's road and env table",
    "policy": "descent trains SB3's MlpPolicy",
    "action_noise": "give action_noise_std (a number or 'lin_X')",
    "replay_buffer_class": "a class is no JSON value",
    "replay_buffer_kwargs": "descent uses SB3's replay buffer as it is",
    "rollout_buffer_class": "a class is no JSON value",
    "rollout_buffer_kwargs": "descent uses SB3's rollout buffer as it is",
    "_init_setup_model": "descent builds the model",
}
#: policy_kwargs names that stand for a class or a function (no JSON value): refused
POLICY_CLASSES = ("activation_fn", "features_extractor_class", "features_extractor_kwargs",
                  "optimizer_class", "optimizer_kwargs")  # fmt: skip


def linear_start(value: str, name: str) -> float:
    """X of ``"lin_X"`` (a finite number); a ``ValueError`` naming ``name`` otherwise."""
    try:
        if not value.startswith("lin_"):
            raise ValueError
        start = float(value[4:])
        if not math.isfinite(start):
            raise ValueError
    except ValueError:
        raise ValueError(f"{name} {value!r}: give a number or 'lin_<start>' (linear to 0)") from None
    return start


def noise_std_start(std: Any, name: str = "train: action_noise_std") -> float:
    """The exploration noise's standard deviation at the start (a number or ``"lin_X"``),
    checked: a ``ValueError`` that names ``name`` and the value."""
    start = linear_start(std, name) if isinstance(std, str) else std
    check_number(name, start, 0.0, 2.0, low_open=True)
    return float(start)


def _bool(where: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{where}: must be true or false, got {value!r}")


def _int(low: int, high: int) -> Callable[[str, Any], None]:
    def check(where: str, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: must be an integer, got {value!r}")
        check_number(where, value, low, high, integer=True)

    return check


def _real(
    low: float, high: float, low_open: bool = False, optional: bool = False
) -> Callable[[str, Any], None]:
    def check(where: str, value: Any) -> None:
        check_number(where, value, low, high, low_open=low_open, optional=optional)

    return check


def _rate(high: float) -> Callable[[str, Any], None]:
    """A positive number up to ``high``, or ``"lin_X"`` with X so (a linear schedule to 0)."""

    def check(where: str, value: Any) -> None:
        start = linear_start(value, where) if isinstance(value, str) else value
        check_number(where, start, 0.0, high, low_open=True)

    return check


def _gradient_steps(where: str, value: Any) -> None:
    """SB3's ``gradient_steps``: n ≥ 1 updates per rollout, or -1 (as many as its steps)."""
    if value != -1 or isinstance(value, bool):
        _int(1, 10_000)(where, value)


def _ent_coef(where: str, value: Any) -> None:
    """SAC's ``ent_coef``: a number ≥ 0, ``"auto"`` or ``"auto_X"`` (learned from X > 0)."""
    if isinstance(value, str):
        if value == "auto":
            return
        try:
            start = float(value[5:]) if value.startswith("auto_") else None
        except ValueError:
            start = None
        if start is None or not (math.isfinite(start) and start > 0):
            raise ValueError(f"{where}: must be a number >= 0, 'auto' or 'auto_<start>', got {value!r}")
        return
    check_number(where, value, 0.0, 1e3)


def _target_entropy(where: str, value: Any) -> None:
    if value != "auto":
        check_number(where, value, -1e3, 1e3)


def _layers(where: str, value: Any) -> None:
    if not isinstance(value, list | tuple) or len(value) > 16:
        raise ValueError(f"{where}: must be a list of at most 16 layer widths, got {value!r}")
    for width in value:
        _int(1, 4096)(where, width)


def _net_arch(heads: tuple[str, ...]) -> Callable[[str, Any], None]:
    """A list of layer widths (shared by every head), or a table of one list per head."""

    def check(where: str, value: Any) -> None:
        if isinstance(value, dict):
            check_known_fields(value, set(heads), where)
            for head, layers in value.items():
                _layers(f"{where}.{head}", layers)
        else:
            _layers(where, value)

    return check


_OFF_POLICY = {
    "learning_rate": _rate(1.0),
    "buffer_size": _int(1, 10_000_000),
    "learning_starts": _int(0, 1_000_000_000),
    "batch_size": _int(1, 1_000_000),
    "tau": _real(0.0, 1.0, low_open=True),
    "gamma": _real(0.0, 1.0, low_open=True),
    "train_freq": _int(1, 1_000_000),  # steps (SB3's per-episode unit needs one env)
    "gradient_steps": _gradient_steps,
    "stats_window_size": _int(1, 1_000_000),
    "action_noise_std": lambda where, value: noise_std_start(value, where),
    "normalize_reward": _bool,
}
#: per algorithm, the SB3 arguments descent passes and each one's check
ARGUMENTS: dict[str, dict[str, Callable[[str, Any], None]]] = {
    "ppo": {
        "learning_rate": _rate(1.0),
        "n_steps": _int(1, 1_000_000),
        "batch_size": _int(1, 1_000_000),
        "n_epochs": _int(1, 1_000),
        "gamma": _real(0.0, 1.0, low_open=True),
        "gae_lambda": _real(0.0, 1.0),
        "clip_range": _rate(10.0),
        "clip_range_vf": _real(0.0, 10.0, low_open=True, optional=True),
        "normalize_advantage": _bool,
        "ent_coef": _real(0.0, 1e3),
        "vf_coef": _real(0.0, 1e3),
        "max_grad_norm": _real(0.0, 1e6, low_open=True),
        "use_sde": _bool,
        "sde_sample_freq": _int(-1, 1_000_000),
        "target_kl": _real(0.0, 1e3, low_open=True, optional=True),
        "stats_window_size": _int(1, 1_000_000),
        "normalize_reward": _bool,
    },
    "sac": _OFF_POLICY
    | {
        "ent_coef": _ent_coef,
        "target_update_interval": _int(1, 1_000_000),
        "target_entropy": _target_entropy,
        "use_sde": _bool,
        "sde_sample_freq": _int(-1, 1_000_000),
        "use_sde_at_warmup": _bool,
    },
    "td3": _OFF_POLICY
    | {
        "policy_delay": _int(1, 1_000_000),
        "target_policy_noise": _real(0.0, 10.0),
        "target_noise_clip": _real(0.0, 10.0),
    },
}
#: per algorithm, the MlpPolicy arguments (``policy_kwargs``) and their checks
POLICY_ARGUMENTS: dict[str, dict[str, Callable[[str, Any], None]]] = {
    "ppo": {
        "net_arch": _net_arch(("pi", "vf")),
        "log_std_init": _real(-20.0, 2.0),
        "ortho_init": _bool,
        "share_features_extractor": _bool,
    },
    "sac": {
        "net_arch": _net_arch(("pi", "qf")),
        "log_std_init": _real(-20.0, 2.0),
        "n_critics": _int(1, 32),
        "share_features_extractor": _bool,
        "use_expln": _bool,
        "clip_mean": _real(0.0, 100.0, low_open=True),
    },
    "td3": {
        "net_arch": _net_arch(("pi", "qf")),
        "n_critics": _int(1, 32),
        "share_features_extractor": _bool,
    },
}


def check_sb3_kwargs(algo: str, kwargs: Any, where: str) -> None:
    """A ``ValueError`` naming ``where.<field>`` and the value unless ``kwargs`` holds only
    SB3 arguments of ``algo`` that descent knows (with ``normalize_reward``, and
    ``action_noise_std`` for SAC and TD3), each in its range; ``policy_kwargs`` likewise."""
    if algo not in ARGUMENTS:
        raise ValueError(f"{where}: algo {algo!r} is none of {', '.join(sorted(ARGUMENTS))}")
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where}: must be a table of {algo} arguments, got {kwargs!r}")
    refused = sorted(set(kwargs) & set(REFUSED))
    if refused:
        raise ValueError(f"{where}.{refused[0]}: may not be set ({REFUSED[refused[0]]})")
    if algo == "ppo" and "action_noise_std" in kwargs:
        raise ValueError(f"{where}.action_noise_std: is for SAC and TD3 (PPO's noise is its policy's)")
    args = ARGUMENTS[algo]
    check_known_fields(kwargs, set(args) | {"policy_kwargs"}, where)
    for key, value in kwargs.items():
        if key != "policy_kwargs":
            args[key](f"{where}.{key}", value)
    policy = kwargs.get("policy_kwargs", {})
    if not isinstance(policy, dict):
        raise ValueError(f"{where}.policy_kwargs: must be a table, got {policy!r}")
    refused = sorted(set(policy) & set(POLICY_CLASSES))
    if refused:
        raise ValueError(
            f"{where}.policy_kwargs.{refused[0]}: may not be set (a class or a function is no JSON value)"
        )
    check_known_fields(policy, set(POLICY_ARGUMENTS[algo]), f"{where}.policy_kwargs")
    for key, value in policy.items():
        POLICY_ARGUMENTS[algo][key](f"{where}.policy_kwargs.{key}", value)
