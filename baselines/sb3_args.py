"""The Stable-Baselines3 keyword arguments a run may set, and their checks.

Every name a sweep row's ``sb3`` table, ``descent train --sb3``, a search's draw or a run's
``meta.json`` gives must be one descent knows for that algorithm, and every value must lie
in its range — checked where it enters, so a bad value is a ``ValueError`` naming the field
and the value, not SB3's error mid-training (``n_critics = 0``: "optimizer got an empty
parameter list") nor a run silently trained on nonsense (γ = 2, τ = 0, ``gradient_steps =
0``, a layer of width 0 all train without a word from SB3). Also the ``"lin_X"`` schedule
notation and the arguments descent adds to SB3's (``normalize_reward``, ``clip_reward``,
``reward_scale_s``, ``action_noise_std``, ``critic_layer_norm``, TD3's ``action_noise_beta``,
``clip_q_target`` and ``eval_target_actor``).

Imports: :mod:`descent_env.errors` and :mod:`baselines.hyperparams` only (checking needs
no SB3 class).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from itertools import pairwise
from typing import Any

from baselines.hyperparams import ALGOS, CLIP_REWARD, algo_defaults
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
POLICY_CLASSES = ("activation_fn", "features_extractor_class", "features_extractor_kwargs", "optimizer_class")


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
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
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


def _train_freq(where: str, value: Any) -> None:
    if isinstance(value, list | tuple):  # SB3's (n, "episode") asserts one env; (n, "step") is n
        raise ValueError(f"{where}: give the number of steps between updates (an integer), got {value!r}")
    _int(1, 1_000_000)(where, value)


def _gradient_steps(where: str, value: Any) -> None:
    """SB3's ``gradient_steps``: n ≥ 1 updates per rollout, or -1 (as many as its steps)."""
    if not (type(value) is int and value == -1):
        _int(1, 10_000)(where, value)


def _ent_coef(where: str, value: Any) -> None:
    """SAC's ``ent_coef``: a number ≥ 0, ``"auto"`` or ``"auto_X"`` (learned from X > 0)."""
    if not isinstance(value, str):
        check_number(where, value, 0.0, 1e3)
        return
    head, *start = value.split("_")  # as SB3 reads it
    try:
        ok = head == "auto" and (not start or (len(start) == 1 and 0 < float(start[0]) <= 1e3))
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"{where}: must be a number in [0, 1000], 'auto' or 'auto_<start>', got {value!r}")


def _target_entropy(where: str, value: Any) -> None:
    if value != "auto":
        check_number(where, value, -1e3, 1e3)


def _layers(where: str, value: Any) -> None:
    if not isinstance(value, list | tuple) or len(value) > 16:
        raise ValueError(f"{where}: must be a list of at most 16 layer widths, got {value!r}")
    for width in value:
        _int(1, 4096)(where, width)


def _net_arch(heads: tuple[str, ...], every_head: bool) -> Callable[[str, Any], None]:
    """A list of layer widths (shared by every head), or a table of one list per head (each
    head given, with ``every_head``: SB3's SAC and TD3 assert both)."""

    def check(where: str, value: Any) -> None:
        if not isinstance(value, dict):
            _layers(where, value)
            return
        check_known_fields(value, set(heads), where)
        missing = sorted(set(heads) - set(value)) if every_head else []
        if missing:
            raise ValueError(f"{where}: a table of layers needs {' and '.join(heads)}, got {value!r}")
        for head, layers in value.items():
            _layers(f"{where}.{head}", layers)

    return check


def _adam(where: str, value: Any) -> None:
    """``optimizer_kwargs`` of SB3's Adam, plain numbers (the RL Zoo's ``eps``)."""
    if not isinstance(value, dict):
        raise ValueError(f"{where}: must be a table, got {value!r}")
    check_known_fields(value, {"eps", "weight_decay", "betas", "amsgrad"}, where)
    if "eps" in value:
        check_number(f"{where}.eps", value["eps"], 0.0, 1.0, low_open=True)
    if "weight_decay" in value:
        check_number(f"{where}.weight_decay", value["weight_decay"], 0.0, 1.0)
    if "betas" in value:
        betas = value["betas"]
        if not isinstance(betas, list | tuple) or len(betas) != 2:
            raise ValueError(f"{where}.betas: must be a pair, got {betas!r}")
        for beta in betas:
            check_number(f"{where}.betas", beta, 0.0, 1.0)
            if beta == 1.0:
                raise ValueError(f"{where}.betas: must lie in [0, 1), got {betas!r}")
    if "amsgrad" in value:
        _bool(f"{where}.amsgrad", value["amsgrad"])


_COMMON = {
    "learning_rate": _rate(1.0),
    "gamma": _real(0.0, 1.0, low_open=True),
    "stats_window_size": _int(1, 1_000_000),
    "normalize_reward": _bool,
    # VecNormalize's clip of a scaled reward (SB3's 10): a crash's lump of up to −925 s is
    # 30-60 return scales; clipped at 10 it can cost less than riding (docs/BENCHMARK.md)
    "clip_reward": _real(1.0, 1e6),  # (a ride is ~ -5 units: below 1 a crash costs less than riding on)
    # a fixed return scale (s) dividing every reward, for VecNormalize's running std of the
    # discounted return, which moves with the policy (12.9 and 239.9 s under two runs' last
    # checkpoints: docs/BENCHMARK.md)
    "reward_scale_s": _real(1e-3, 1e6),
}
_SDE = {"use_sde": _bool, "sde_sample_freq": _int(-1, 1_000_000)}
_OFF_POLICY = _COMMON | {
    "buffer_size": _int(1, 5_000_000),
    "learning_starts": _int(0, 1_000_000_000),
    "batch_size": _int(1, 1_000_000),
    "tau": _real(0.0, 1.0, low_open=True),
    "train_freq": _train_freq,
    "gradient_steps": _gradient_steps,
    "n_steps": _int(1, 1_000),  # n-step returns
    "action_noise_std": lambda where, value: noise_std_start(value, where),
    "critic_layer_norm": _bool,  # baselines.critics: LayerNorm in every hidden layer of the critics
}
#: per algorithm, the SB3 arguments descent passes and each one's check
ARGUMENTS: dict[str, dict[str, Callable[[str, Any], None]]] = {
    "ppo": _COMMON
    | _SDE
    | {
        "n_steps": _int(2, 1_000_000),  # (SB3 asserts n_steps × envs > 1)
        "batch_size": _int(2, 1_000_000),  # (SB3 asserts > 1)
        "n_epochs": _int(1, 1_000),
        "gae_lambda": _real(0.0, 1.0),
        "clip_range": _rate(10.0),
        "clip_range_vf": _real(0.0, 10.0, low_open=True, optional=True),
        "normalize_advantage": _bool,
        "ent_coef": _real(0.0, 1e3),
        "vf_coef": _real(0.0, 1e3),
        "max_grad_norm": _real(0.0, 1e6, low_open=True),
        "target_kl": _real(0.0, 1e3, low_open=True, optional=True),
    },
    "sac": _OFF_POLICY
    | _SDE
    | {
        "ent_coef": _ent_coef,
        "target_update_interval": _int(1, 1_000),
        "target_entropy": _target_entropy,
        "use_sde_at_warmup": _bool,
    },
    "td3": _OFF_POLICY
    | {
        "policy_delay": _int(1, 1_000),
        "target_policy_noise": _real(0.0, 10.0),
        "target_noise_clip": _real(0.0, 10.0),
        # the exploration noise's colour: power spectral density ∝ f^-β along a rider's steps
        # (0 white, 1 pink: baselines.noise.ColoredNoise)
        "action_noise_beta": _real(0.0, 2.0),
        "clip_q_target": _bool,  # baselines.critics: the target critics' values clipped at 0
        "eval_target_actor": _bool,  # baselines.target_actor: evaluate and save the averaged actor
    },
}
_SHARED_POLICY = {"share_features_extractor": _bool, "optimizer_kwargs": _adam}
#: per algorithm, the MlpPolicy arguments (``policy_kwargs``) and their checks
POLICY_ARGUMENTS: dict[str, dict[str, Callable[[str, Any], None]]] = {
    "ppo": _SHARED_POLICY
    | {
        "net_arch": _net_arch(("pi", "vf"), every_head=False),
        "log_std_init": _real(-20.0, 2.0),
        "ortho_init": _bool,
        "use_expln": _bool,
        "full_std": _bool,
    },
    "sac": _SHARED_POLICY
    | {
        "net_arch": _net_arch(("pi", "qf"), every_head=True),
        "log_std_init": _real(-20.0, 2.0),
        "n_critics": _int(1, 32),
        "use_expln": _bool,
        "clip_mean": _real(0.0, 100.0, low_open=True),
    },
    "td3": _SHARED_POLICY
    | {
        "net_arch": _net_arch(("pi", "qf"), every_head=True),
        "n_critics": _int(1, 32),
    },
}
#: the arguments that act only with ``use_sde = true`` (SB3 ignores them otherwise)
_ONLY_WITH_SDE = {
    "ppo": ({"sde_sample_freq"}, {"use_expln", "full_std"}),
    "sac": ({"sde_sample_freq", "use_sde_at_warmup"}, {"log_std_init", "use_expln", "clip_mean"}),
    "td3": (set(), set()),
}
#: the sb3 options of :mod:`baselines.critics` (each true or false, off by default)
CRITIC_OPTIONS = ("critic_layer_norm", "clip_q_target")
#: descent's true-or-false sb3 options, each off by default: the critics' and TD3's
#: ``eval_target_actor`` (:mod:`baselines.target_actor`)
SWITCHES = (*CRITIC_OPTIONS, "eval_target_actor")
#: weights of the networks (hidden layers and the critics' ensemble): ~ 200 MB of float32
_MAX_WEIGHTS = 50_000_000


def with_defaults(algo: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` over what a run of ``algo`` is trained with where they are silent: the
    algorithm's tuned SB3 arguments (:mod:`baselines.hyperparams`; merged shallowly, as
    ``train`` merges them) and descent's own options' defaults (``normalize_reward``,
    ``clip_reward``, the switches off). SB3's own defaults are not filled in."""
    own = {"normalize_reward": ALGOS[algo]["normalize_reward"], "clip_reward": CLIP_REWARD}
    own |= {k: False for k in SWITCHES if k in ARGUMENTS[algo]}
    return own | algo_defaults(algo)["kwargs"] | kwargs  # (a copy: the defaults stay as they are)


def check_sb3_kwargs(algo: str, kwargs: Any, where: str) -> None:
    """A ``ValueError`` naming ``where`` (and ``.<field>``) and the value unless ``kwargs``
    holds only SB3 arguments of ``algo`` that descent knows (with ``normalize_reward``,
    ``clip_reward`` and ``reward_scale_s`` for every algorithm, ``action_noise_std`` and
    ``critic_layer_norm`` for SAC and TD3, ``action_noise_beta``, ``clip_q_target`` and
    ``eval_target_actor`` for TD3), each in its range;
    ``policy_kwargs`` likewise."""
    if algo not in ARGUMENTS:
        raise ValueError(f"{where}: algo {algo!r} is none of {', '.join(sorted(ARGUMENTS))}")
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where}: must be a table of {algo} arguments, got {kwargs!r}")
    refused = sorted(set(kwargs) & set(REFUSED))
    if refused:
        raise ValueError(f"{where}.{refused[0]}: may not be set ({REFUSED[refused[0]]})")
    if algo == "ppo" and "action_noise_std" in kwargs:
        raise ValueError(f"{where}.action_noise_std: is for SAC and TD3 (PPO's noise is its policy's)")
    if algo != "td3" and "action_noise_beta" in kwargs:  # SAC: SB3 would add it to the sampled action
        raise ValueError(f"{where}.action_noise_beta: is for TD3 (SAC's and PPO's noise is their policy's)")
    if "action_noise_beta" in kwargs and not isinstance(kwargs.get("action_noise_std"), numbers.Real):
        raise ValueError(
            f"{where}.action_noise_beta: colours a constant noise; give action_noise_std as a number "
            f"(got {kwargs.get('action_noise_std')!r})"
        )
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
    if not kwargs.get("use_sde", False):
        own, of_policy = _ONLY_WITH_SDE[algo]
        idle = sorted(set(kwargs) & own) + sorted(f"policy_kwargs.{k}" for k in set(policy) & of_policy)
        if idle:
            raise ValueError(f"{where}.{idle[0]}: acts only with use_sde = true (SB3 ignores it otherwise)")
    for key in ("clip_reward", "reward_scale_s"):
        if key in kwargs and not kwargs.get("normalize_reward", ALGOS[algo]["normalize_reward"]):
            raise ValueError(f"{where}.{key}: acts on the normalised rewards; normalize_reward is false")
    if "reward_scale_s" in kwargs:  # a riding step (-0.1 … -1 s, 1 s at the stall speed) within the clip
        clip = kwargs.get("clip_reward", CLIP_REWARD)
        scale = kwargs["reward_scale_s"]
        if scale * clip < 1.0:
            raise ValueError(
                f"{where}.reward_scale_s: {scale!r} s times clip_reward {clip!r} is below 1 s: a riding "
                "step's reward would be clipped, every step alike"
            )
    _check_size(algo, policy, where)
    if "buffer_size" in kwargs and "batch_size" in kwargs and kwargs["buffer_size"] < kwargs["batch_size"]:
        batch, size = kwargs["batch_size"], kwargs["buffer_size"]
        raise ValueError(f"{where}.buffer_size: must hold a batch (batch_size {batch}), got {size}")


def _check_size(algo: str, policy: dict[str, Any], where: str) -> None:
    """The hidden layers' weights of the actor and the critics (PPO: the value net) within
    :data:`_MAX_WEIGHTS`: each width and depth may be fine and their product not."""
    arch = policy.get("net_arch", [])
    critics = 1 if algo == "ppo" else policy.get("n_critics", 2)
    pi, critic = (
        (arch.get("pi", []), arch.get("vf", arch.get("qf", []))) if isinstance(arch, dict) else (arch, arch)
    )
    weights = sum(a * b for a, b in pairwise(pi)) + critics * sum(a * b for a, b in pairwise(critic))
    if weights > _MAX_WEIGHTS:
        raise ValueError(
            f"{where}.policy_kwargs: net_arch {arch!r} and {critics} critic(s) hold {weights:,} hidden "
            f"weights, more than {_MAX_WEIGHTS:,}"
        )


def check_sb3_with_env(kwargs: dict[str, Any], env: dict[str, Any], where: str) -> None:
    """A ``ValueError`` naming ``where`` where an SB3 argument contradicts the env's options:
    ``clip_q_target`` (targets at most 0, every return's bound when every reward is ≤ 0)
    with ``qss_shaping`` (rewards above 0)."""
    if kwargs.get("clip_q_target") is True and env.get("qss_shaping") is True:
        raise ValueError(
            f"{where}.clip_q_target: clips the targets at 0, the returns' bound when every reward is <= 0; "
            "env.qss_shaping = true adds rewards above 0"
        )
