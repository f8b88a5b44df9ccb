"""Training SB3 agents on the descent: PPO, SAC, TD3 with the defaults of
:mod:`baselines.hyperparams`, an EvalCallback on a held-out road, checkpoints, CSV (and
TensorBoard, when installed) logs and a progress bar; and loading them back.

A run's folder holds ``model.zip``, ``meta.json`` (algorithm, hyperparameter version, the
env's keyword arguments and observation layout, budget, seed, wall time), ``progress.csv``
(SB3's logger) and its ``learning_curve.png``, ``eval/evaluations.npz`` (the held-out
road's returns over training),
``best/best_model.zip`` and ``checkpoints/``.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.hyperparams import CLIP_REWARD, VERSION, algo_defaults
from baselines.sb3_args import (
    CRITIC_OPTIONS,
    check_sb3_kwargs,
    check_sb3_with_env,
    linear_start,
    noise_std_start,
)
from baselines.vec_env import SameEpisodes, make_vec_env
from descent_env.bench.evaluate import POLICY_ENV_FIELDS
from descent_env.files import replace_folder, work_folder, write_atomic
from descent_env.physics.params import RiderBike

META = "meta.json"
#: the EnvConfig fields of an agent's action scales, recorded in its meta.json apart (as
#: ``action_scale_mps2``: a_x, a_y, and a_x forward where it differs from a_x's)
ACTION_SCALE_FIELDS = ("ax_scale_mps2", "ay_scale_mps2", "ax_forward_scale_mps2")
#: the EnvConfig fields that lay out what an agent observes and what its actions mean
#: (recorded in its meta.json's env_kwargs): an env must match its training in these.
#: What the benchmark lets a policy set of its env, less the action scales
LAYOUT_FIELDS = tuple(f for f in POLICY_ENV_FIELDS if f not in ACTION_SCALE_FIELDS)


def action_scales(cfg) -> list[float]:
    """The accelerations (m/s²) an action of 1 asks for, as a run records them: a_x and a_y,
    and a_x forward where it differs from a_x's (a run of before it has two)."""
    scales = [cfg.ax_scale_mps2, cfg.ay_scale_mps2]
    return scales if cfg.forward_scale_mps2 == cfg.ax_scale_mps2 else [*scales, cfg.forward_scale_mps2]


def algo_class(name: str):
    """The SB3 class of ``name`` (``"ppo"``, ``"sac"``, ``"td3"``)."""
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[name]


def env_kwargs_to_json(kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(kwargs)
    if isinstance(out.get("rider"), RiderBike):
        out["rider"] = {"RiderBike": out["rider"].as_dict()}
    return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


def env_kwargs_from_json(kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(kwargs)
    if isinstance(out.get("rider"), dict):
        out["rider"] = RiderBike(**out["rider"]["RiderBike"])
    return {k: tuple(v) if isinstance(v, list) else v for k, v in out.items()}


def _plain(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays as Python numbers and tuples (inside dicts,
    lists and tuples too): a run's options go into its JSON meta, which takes no NumPy type."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.item() if value.ndim == 0 else tuple(_plain(v) for v in value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(_plain(v) for v in value)
    return value


def schedule(value: Any, name: str = "value") -> Any:
    """A hyperparameter as SB3 takes it: ``"lin_X"`` (the RL Zoo's notation) is a linear
    schedule from X at the start to 0 at the end of training; numbers pass unchanged."""
    if not isinstance(value, str):
        return value
    from stable_baselines3.common.utils import LinearSchedule

    return LinearSchedule(linear_start(value, name), 0.0, 1.0)


def train(
    road: str,
    algo: str,
    timesteps: int,
    seed: int,
    out: str | Path,
    env_kwargs: dict[str, Any] | None = None,
    eval_road: str | None = "procedural",
    eval_freq_steps: int = 50_000,
    eval_episodes: int = 3,
    n_envs: int | None = None,
    progress_bar: bool = True,
    overrides: dict[str, Any] | None = None,
    checkpoint_freq_steps: int = 50_000,
    after_eval=None,
    optimum: bool = True,
) -> Path:
    """Train ``algo`` on ``road`` for ``timesteps`` env steps; returns the run's folder.

    ``env_kwargs``: :class:`~descent_env.env.EnvConfig` fields (e.g. ``mu_range`` for domain
    randomisation, ``procedural=True`` to train on random roads). ``eval_road``: the held-out
    road of the EvalCallback ("procedural": fresh roads of the training's distribution, none
    of its pool's, the same ``eval_episodes`` roads at every evaluation and in every run,
    :data:`HELD_OUT_ROADS_SEED`; None: no eval).
    ``overrides``: SB3 keyword arguments replacing the defaults. ``eval_freq_steps`` and
    ``checkpoint_freq_steps``: env steps (over all riders) between held-out evaluations and
    between checkpoints. ``after_eval``: an SB3 callback called after each held-out
    evaluation (its ``parent`` the EvalCallback; returning False stops the training).
    ``overrides["action_noise_std"]`` (SAC, TD3): Gaussian exploration noise of that
    standard deviation on each action (SB3's ``NormalActionNoise``); ``"lin_X"``: X decayed
    linearly to 0 over the run; ``overrides["action_noise_beta"]`` (TD3, with a numeric
    ``action_noise_std``): that noise coloured, its power spectral density ∝ f^−β along a
    rider's steps (1: pink noise, :class:`~baselines.noise.ColoredNoise`).
    ``overrides["normalize_reward"]``: False trains on the raw rewards (seconds) instead of
    the defaults' VecNormalize-scaled ones (every algorithm's default: True);
    ``overrides["clip_reward"]``: VecNormalize's clip of a scaled reward
    (default :data:`CLIP_REWARD`, SB3's); ``overrides["reward_scale_s"]``: every reward
    divided by this fixed scale (seconds) instead of VecNormalize's running std of the
    discounted return, then clipped as above; ``overrides["critic_layer_norm"]`` (SAC, TD3): True
    builds the critics of :mod:`baselines.critics` (LayerNorm in each hidden layer);
    ``overrides["clip_q_target"]`` (TD3): True clips the target critics' values at 0;
    ``overrides["eval_target_actor"]`` (TD3): True evaluates the Polyak-averaged target actor
    instead of the actor, and saves it as ``best/best_model.zip``'s actor
    (:mod:`baselines.target_actor`; exploration and training stay the actor's).
    ``optimum``: solve the training road's OCP for the learning curve's line (and ``meta.json``).

    Nothing is lost: the run is trained in a fresh folder beside ``out`` and moved into
    place only once its model is saved; an earlier run in ``out`` stays whole until then
    (and is replaced whole)."""
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.critics import policy_for
    from baselines.target_actor import TargetActorEvalCallback

    spec = algo_defaults(algo)
    kwargs = {**spec["kwargs"], **_plain(overrides or {})}
    check_sb3_kwargs(algo, kwargs, "train: sb3")
    check_sb3_with_env(kwargs, env_kwargs or {}, "train: sb3")
    schedules = {k: schedule(kwargs[k], k) for k in ("learning_rate", "clip_range") if k in kwargs}
    n = int(n_envs or spec["n_envs"])
    noise_std = kwargs.pop("action_noise_std", None)
    noise_beta = kwargs.pop("action_noise_beta", None)
    normalize = kwargs.pop("normalize_reward", spec["normalize_reward"])
    clip_reward = kwargs.pop("clip_reward", CLIP_REWARD)
    reward_scale = kwargs.pop("reward_scale_s", None)
    critics = {k: kwargs.pop(k, False) for k in CRITIC_OPTIONS}
    policy, policy_extra = policy_for(algo, **critics)
    eval_target = kwargs.pop("eval_target_actor", False)
    if eval_target and eval_road is None:
        raise ValueError("train: sb3.eval_target_actor: evaluates on the eval road, and there is none")
    if timesteps < 1:
        raise ValueError(f"train: timesteps must be >= 1, got {timesteps}")
    noise = _action_noise(noise_std, noise_beta, draws=max(1, timesteps // n))  # a draw a rider a step
    for name, steps in (
        ("eval_freq_steps", eval_freq_steps),
        ("checkpoint_freq_steps", checkpoint_freq_steps),
    ):
        if not (isinstance(steps, int) and steps >= 1):
            raise ValueError(f"train: {name} must be an integer >= 1, got {steps!r}")
    starts = kwargs.get("learning_starts", 0)
    if timesteps <= starts:
        warnings.warn(
            f"train: {algo} collects {starts} steps before it learns (learning_starts); {timesteps} steps "
            "train nothing: the model stays random",
            stacklevel=2,
        )
    env_kwargs = {"road": road, **_plain(env_kwargs or {})}
    final = Path(out)
    if final.exists() and not final.is_dir():
        raise FileExistsError(f"{final}: exists and is not a folder")
    final.parent.mkdir(parents=True, exist_ok=True)
    folder = work_folder(final.parent, f".{final.name}.training-")
    vec = None
    try:  # from here on, any exit removes the temporary folder
        vec = make_vec_env(n, seed=seed, **env_kwargs)
        if normalize:
            vec = VecNormalize(
                vec, norm_obs=False, norm_reward=True, gamma=kwargs["gamma"], clip_reward=clip_reward
            )
            if reward_scale is not None:  # every reward over a fixed scale: no running statistics
                vec.ret_rms.var = np.full_like(vec.ret_rms.var, reward_scale**2 - vec.epsilon)
                vec.training = False
        if algo == "ppo":  # a rollout of n_steps per rider; keep the batch a divisor of it
            kwargs["batch_size"] = min(kwargs["batch_size"], kwargs["n_steps"] * n)
        model_kwargs = copy.deepcopy(kwargs) | schedules | noise  # a copy: SB3's SAC adds use_sde to
        model_kwargs["policy_kwargs"] |= policy_extra  # policy_kwargs, in place
        model = algo_class(algo)(policy, vec, seed=seed, verbose=0, device="cpu", **model_kwargs)
        formats = ["csv"]
        try:
            import tensorboard  # noqa: F401

            formats.append("tensorboard")
        except ImportError:
            pass
        model.set_logger(configure(str(folder), formats))
        callbacks = [
            CheckpointCallback(max(checkpoint_freq_steps // n, 1), str(folder / "checkpoints"), "model")
        ]
        if eval_road is not None:
            held_out = held_out_kwargs(env_kwargs, eval_road)
            eval_vec = make_vec_env(1, seed=10_000 + seed, **held_out)
            if eval_road == "procedural":  # the same fresh roads at every evaluation, in every run
                eval_vec = SameEpisodes(eval_vec, HELD_OUT_ROADS_SEED)
            if normalize:
                eval_vec = VecNormalize(eval_vec, norm_obs=False, norm_reward=False, training=False)
            callbacks.append(
                (TargetActorEvalCallback if eval_target else EvalCallback)(
                    eval_vec,
                    n_eval_episodes=eval_episodes,
                    eval_freq=max(eval_freq_steps // n, 1),
                    log_path=str(folder / "eval"),
                    best_model_save_path=str(folder / "best"),
                    deterministic=True,
                    callback_after_eval=after_eval,
                    verbose=int(progress_bar),
                )
            )
        elif after_eval is not None:
            raise ValueError("train: after_eval needs a held-out evaluation (an eval_road)")
        obs_dim = int(vec.observation_space.shape[0])
        env_config = vec.get_attr("config")[0]
        meta = {
            "algo": algo,
            "hyperparams_version": VERSION,
            "sb3_kwargs": {k: v for k, v in kwargs.items() if k != "policy_kwargs"}
            | ({} if noise_std is None else {"action_noise_std": noise_std})
            | ({} if noise_beta is None else {"action_noise_beta": noise_beta})
            | {"normalize_reward": normalize}
            | ({"clip_reward": clip_reward} if normalize else {})
            | ({} if reward_scale is None else {"reward_scale_s": reward_scale})
            | {k: True for k, on in critics.items() if on}
            | ({"eval_target_actor": True} if eval_target else {})
            | {
                "policy_kwargs": {
                    k: list(v) if isinstance(v, tuple) else v for k, v in kwargs["policy_kwargs"].items()
                }
            },
            "n_envs": n,
            "env_kwargs": env_kwargs_to_json(env_kwargs),
            "observation_dim": obs_dim,
            "action_scale_mps2": action_scales(env_config),
            "timesteps": int(timesteps),
            "seed": seed,
            "eval_road": eval_road,
        }
        write_atomic(folder / META, json.dumps(meta, indent=2))  # now: checkpoints load during training
        optimum_s = None
        t0 = time.perf_counter()
        model.learn(total_timesteps=int(timesteps), callback=callbacks, progress_bar=progress_bar)
        wall = time.perf_counter() - t0
        model.save(folder / "model.zip")
        meta |= {"train_wall_s": round(wall, 2), "steps_per_s": round(timesteps / wall, 1)}
        if optimum and not env_kwargs.get("procedural"):
            optimum_s = _optimum_s(env_kwargs)
            meta["optimal_time_s"] = optimum_s
        write_atomic(folder / META, json.dumps(meta, indent=2))
        plot_learning_curves([folder], folder / "learning_curve.png", optimum_s=optimum_s)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)  # the interrupted run; an earlier one in `out` is untouched
        raise
    finally:
        if vec is not None:
            vec.close()
    replace_folder(folder, final)
    return final


#: the seed of the fresh roads a run's held-out evaluations on "procedural" ride, whatever
#: the training seed: runs of different seeds (a search's trials) are scored on the same
#: roads (``descent select``'s are seeded 30_000 on: other roads)
HELD_OUT_ROADS_SEED = 20_000


def held_out_kwargs(env_kwargs: dict[str, Any], eval_road: str) -> dict[str, Any]:
    """The env options of a run's held-out evaluations on ``eval_road``, each from its start,
    rewards −Δt (no shaping): the named road (:func:`named_road_kwargs`), or for
    "procedural" fresh roads of the run's distribution (its ranges, rider and
    randomisation), none of its pool's (a pool's roads are seeds 0…K−1 of that
    distribution, the training roads themselves)."""
    if eval_road == "procedural":
        fresh = {"road": "l218-like", "procedural": True, "procedural_pool": 0, "road_pool": ()}
        held_out = {**env_kwargs, **fresh, "random_start": False}
    else:
        held_out = named_road_kwargs(env_kwargs, eval_road)
    return held_out | {"qss_shaping": False}


def named_road_kwargs(env_kwargs: dict[str, Any], road: str) -> dict[str, Any]:
    """A run's env options (``env_kwargs``) on the named ``road`` from its start: no
    random starts, no pool, the road through its own survey where the run's pool was seen
    through surveys (``survey_share`` is a pool's)."""
    return {**env_kwargs, "road": road, "random_start": False, "procedural": False, "road_pool": (),
            "survey_share": 1.0}  # fmt: skip


def _action_noise(std: Any, beta: float | None, draws: int) -> dict[str, Any]:
    """SB3's ``action_noise`` argument for a noise standard deviation (none for None); for
    ``"lin_X"``, X decayed linearly to 0 over each rider's ``draws`` draws; with ``beta``,
    coloured noise of that exponent (:class:`~baselines.noise.ColoredNoise`)."""
    if std is None:
        return {}
    from stable_baselines3.common.noise import NormalActionNoise

    from baselines.noise import ColoredNoise, DecayingNormalNoise

    start = noise_std_start(std)
    if beta is not None:
        return {"action_noise": ColoredNoise(start, float(beta))}
    if isinstance(std, str):
        return {"action_noise": DecayingNormalNoise(start, draws)}
    return {"action_noise": NormalActionNoise(np.zeros(2), np.full(2, float(start)))}


def _optimum_s(env_kwargs: dict[str, Any]) -> float | None:
    """The OCP optimum of the training task (its road, rider and start), for the learning
    curve's line; None where it does not converge."""
    from baselines.controllers import solve_for_env
    from descent_env.env import DescentEnv

    try:
        return round(solve_for_env(DescentEnv(**{**env_kwargs, "random_start": False})).time_s, 4)
    except (RuntimeError, ValueError):
        return None


@dataclass
class Agent:
    """A trained policy and what it was trained on."""

    model: Any
    meta: dict[str, Any]
    path: Path

    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def check_env(self, env) -> None:
        """A clear error when ``env``'s observations are not laid out as in training, or its
        actions' scales are not the training's."""
        dim = int(env.observation_space.shape[0])
        if dim != self.meta["observation_dim"]:
            preview = self.meta["env_kwargs"].get("preview_m", "the default preview")
            raise ValueError(
                f"{self.path}: the model was trained on observations of {self.meta['observation_dim']} "
                f"values (preview {preview}); this env gives {dim}"
            )
        from descent_env.env import EnvConfig

        trained = self.meta["env_kwargs"]
        for name in LAYOUT_FIELDS:  # the same size can still mean other values
            want = trained.get(name, getattr(EnvConfig(), name))
            have = getattr(env.config, name)
            if not np.array_equal(np.asarray(want, dtype=float), np.asarray(have, dtype=float)):
                raise ValueError(
                    f"{self.path}: the model was trained with {name} = {want}; this env has {have} "
                    "(build it with baselines.controllers.env_for)"
                )
        scale = action_scales(env.config)
        if self.meta.get("action_scale_mps2") != scale:
            raise ValueError(
                f"{self.path}: the model's actions mean {self.meta.get('action_scale_mps2')} m/s² "
                f"(a_x, a_y[, a_x forward]) at 1; this env's mean {scale}"
            )


def load_agent(path: str | Path) -> Agent:
    """A model saved by :func:`train`: its folder, or a ``.zip`` in it (or in its ``best``,
    ``checkpoints``, ``selected``).

    Safe to use on a downloaded run: nothing in it is unpickled. SB3's own ``load`` would
    ``cloudpickle.loads`` the objects serialised in the zip's ``data`` (spaces, schedules,
    the policy class), which runs any code a crafted file holds. Here the model is built
    anew from the run's ``meta.json`` (plain JSON, checked) and only its weights are read,
    with ``torch.load(weights_only=True)`` (SB3's ``set_parameters``)."""
    path = Path(path)
    if path.is_dir():
        zip_path = next(
            (path / z for z in ("model.zip", "best_model.zip") if (path / z).is_file()), path / "model.zip"
        )
    else:
        zip_path = path
    if not zip_path.is_file():
        raise FileNotFoundError(f"{zip_path}: no such model file")
    meta_path = _meta_path(path)
    meta = _checked_meta(run_meta(path), meta_path)
    _check_weights_zip(zip_path)
    import pickle

    try:
        model = _model_from_meta(meta)
    except (TypeError, ValueError, KeyError, AttributeError, AssertionError) as e:  # a value SB3 refuses
        raise ValueError(f"{meta_path}: sb3_kwargs / policy_kwargs cannot build the model ({e})") from None
    try:
        model.set_parameters(str(zip_path), exact_match=True, device="cpu")
    except (RuntimeError, KeyError, ValueError, TypeError, EOFError, pickle.UnpicklingError) as e:
        raise ValueError(
            f"{zip_path}: its weights are not plain tensors that fit the network of {meta_path} "
            f"({type(e).__name__}); refused"
        ) from None
    return Agent(model, meta, zip_path)


def _checked_meta(meta: dict[str, Any], where: Path) -> dict[str, Any]:
    """The fields of a run's meta.json the loader relies on, each checked."""
    from baselines.hyperparams import ALGOS

    if meta.get("hyperparams_version") != VERSION:
        raise ValueError(
            f"{where}: trained with hyperparameter version {meta.get('hyperparams_version')!r}, "
            f"this code is version {VERSION}"
        )
    if meta.get("algo") not in ALGOS:
        raise ValueError(f"{where}: algo {meta.get('algo')!r} is none of {', '.join(sorted(ALGOS))}")
    dim = meta.get("observation_dim")
    if not (isinstance(dim, int) and 0 < dim < 100_000):
        raise ValueError(f"{where}: observation_dim must be a positive integer, got {dim!r}")
    for key in ("sb3_kwargs", "env_kwargs"):
        if not isinstance(meta.get(key), dict):
            raise ValueError(f"{where}: {key} must be an object, got {type(meta.get(key)).__name__}")
    check_sb3_kwargs(meta["algo"], meta["sb3_kwargs"], f"{where}: sb3_kwargs")  # (plain JSON values only)
    check_sb3_with_env(meta["sb3_kwargs"], meta["env_kwargs"], f"{where}: sb3_kwargs")
    scale = meta.get("action_scale_mps2")
    if not (
        isinstance(scale, list)
        and len(scale) in (2, 3)
        and all(type(a) in (int, float) and math.isfinite(a) and a > 0 for a in scale)
    ):
        raise ValueError(
            f"{where}: action_scale_mps2 must be two or three positive numbers (a_x, a_y[, a_x forward]), "
            f"got {scale!r}"
        )
    return meta


def _check_weights_zip(zip_path: Path) -> None:
    """A zip with the policy's weights in it (a clear error for anything else)."""
    import zipfile

    try:
        with zipfile.ZipFile(zip_path) as z:
            names = set(z.namelist())
    except (zipfile.BadZipFile, OSError) as e:
        raise ValueError(f"{zip_path}: not a model file ({e})") from None
    if "policy.pth" not in names:
        raise ValueError(f"{zip_path}: no policy.pth inside: not a Stable-Baselines3 model")


def _model_from_meta(meta: dict[str, Any]):
    """The run's algorithm and network, built from its meta (weights still random)."""
    from baselines.critics import policy_for

    kwargs = dict(meta["sb3_kwargs"])
    policy = dict(kwargs.pop("policy_kwargs", {}))
    if "net_arch" in policy:
        arch = policy["net_arch"]
        policy["net_arch"] = {k: list(v) for k, v in arch.items()} if isinstance(arch, dict) else list(arch)
    for k in ("learning_rate", "clip_range"):
        if k in kwargs:
            kwargs[k] = schedule(kwargs[k], k)
    # not needed to act: the exploration, the training env's wrapper, and the EvalCallback's
    # choice (a saved best holds that actor already)
    for key in ("action_noise_std", "action_noise_beta", "normalize_reward", "clip_reward", "reward_scale_s",
                "eval_target_actor"):  # fmt: skip
        kwargs.pop(key, None)
    # the critics' layout (their weights are loaded) and the targets' clip
    policy_class, extra = policy_for(meta["algo"], **{k: kwargs.pop(k, False) for k in CRITIC_OPTIONS})
    if "buffer_size" in kwargs:  # off-policy: no replay buffer is needed to act
        kwargs["buffer_size"] = 1
    algo = algo_class(meta["algo"])
    with warnings.catch_warnings():  # PPO's batch against n_steps × 1 placeholder env: no rollouts here
        warnings.filterwarnings("ignore", "You have specified a mini-batch size", UserWarning)
        return algo(
            policy_class,
            _spaces_env(meta["observation_dim"]),
            device="cpu",
            policy_kwargs=policy | extra,
            **kwargs,
        )


def _spaces_env(observation_dim: int):
    """A one-env VecEnv with the env's spaces, never stepped: what SB3 needs to build a model."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from descent_env.env import OBS_BOUND

    class Env(gym.Env):
        observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (observation_dim,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def reset(self, *, seed=None, options=None):  # pragma: no cover - never called
            raise RuntimeError("a model's placeholder env is not stepped")

        def step(self, action):  # pragma: no cover - never called
            raise RuntimeError("a model's placeholder env is not stepped")

    return DummyVecEnv([Env])


def _meta_path(path: Path) -> Path:
    """The meta.json of a run given by its folder or a model file in it (or in its
    ``best``/``checkpoints``/``selected``)."""
    folder = path if path.is_dir() else path.parent
    meta_path = folder / META
    if not meta_path.is_file() and folder.name in ("best", "checkpoints", "selected"):
        meta_path = folder.parent / META
    if not meta_path.is_file():
        raise FileNotFoundError(f"{meta_path}: the model's meta.json (written by descent train) is missing")
    return meta_path


def run_meta(path: str | Path) -> dict[str, Any]:
    """The meta.json of a run (its folder, or a model file in it), read without loading
    the model: a clear error naming what is missing or unreadable."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such run folder or model file")
    meta_path = _meta_path(path)
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{meta_path}: not a run's meta.json ({e})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{meta_path}: not a run's meta.json (a {type(meta).__name__}, not an object)")
    return meta


def observation_kwargs(path: str | Path) -> dict[str, Any]:
    """The env options that shape a trained model's observations and actions
    (:data:`LAYOUT_FIELDS`: its preview points, the speed and line previews, the heading
    scale, the residual, the envelope-relative action) and its actions' scales, from its
    run's meta.json: an env built with them observes the road and acts as the model was
    trained to. Empty where there is no run there (loading it then says what is missing)."""
    path = Path(path)
    try:
        meta = _checked_meta(run_meta(path), _meta_path(path))
    except FileNotFoundError:
        return {}
    layout = {
        k: tuple(v) if isinstance(v, list) else v for k, v in meta["env_kwargs"].items() if k in LAYOUT_FIELDS
    }
    return layout | {
        k: float(a) for k, a in zip(ACTION_SCALE_FIELDS, meta["action_scale_mps2"], strict=False)
    }


def plot_learning_curves(runs: list[str | Path], path: str | Path, optimum_s: float | None = None) -> Path:
    """Minus the mean episode return (the time, for finished episodes; crash penalties
    included) against the env steps: each run's training episodes (``progress.csv``; not
    for a run on shaped rewards, whose returns are no times), its held-out evaluations
    (``eval/evaluations.npz``, where logged) and the optimum as a line."""
    import csv

    from matplotlib.ticker import LogLocator, ScalarFormatter

    from descent_env.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    for k, run in enumerate(runs):
        run = Path(run)
        with (run / "progress.csv").open() as f:
            rows = [r for r in csv.DictReader(f) if r.get("rollout/ep_rew_mean")]
        meta = run / META
        if not (meta.is_file() and json.loads(meta.read_text())["env_kwargs"].get("qss_shaping")):
            steps = [int(float(r["time/total_timesteps"])) for r in rows]
            ax.plot(steps, [-float(r["rollout/ep_rew_mean"]) for r in rows], lw=1.0, alpha=0.7,
                    color=f"C{k}", label=f"{run.name}: training episodes")  # fmt: skip
        evals = run / "eval" / "evaluations.npz"
        if evals.is_file():
            with np.load(evals, allow_pickle=False) as e:
                ax.plot(e["timesteps"], -e["results"].mean(axis=1), "o-", ms=3, lw=1.6, color=f"C{k}",
                        label=f"{run.name}: held-out evaluation")  # fmt: skip
    if optimum_s is not None:
        ax.axhline(optimum_s, color="k", ls="--", lw=1, label=f"OCP optimum {optimum_s:.1f} s")
    ax.set_yscale("log")  # crash penalties span decades above the times of finished runs
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(plt.NullFormatter())
    ax.set_xlabel("env steps")
    ax.set_ylabel("− mean episode return [s] (crash penalties included)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return save_figure(fig, path)
