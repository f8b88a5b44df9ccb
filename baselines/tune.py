"""Hyperparameter search for PPO, SAC and TD3 with Optuna, in the RL Zoo's manner: a TPE
sampler, a median pruner fed by the held-out evaluations during training (a trial whose
evaluations trail the median of earlier trials at the same step is stopped, once a third
of its evaluations are in: :func:`median_pruner`), a budget in
trials and wall time, and the study in SQLite (``OUT/study.db``) so that a search can be
resumed or run by several processes at once (each with its own ``seed``: the sampler's
seed, and the first training seed; a resumed study's sampler is seeded from ``seed`` and
the number of trials it holds, so that its start-up draws are not those of its first
trials again). Trained on the benchmark's train split only.

The objective is the best held-out evaluation return of the trial (minus the time on the
eval road, crash penalties included), the model the benchmark's sweeps score (``model =
"best"``); with ``seeds`` > 1, each trial trains that many seeds one after another and
scores the mean of their bests (a setting that peaks for one seed alone scores less), the
pruner seeing their evaluations in order, seed after seed. With ``eval_road =
"procedural"`` each evaluation rides ``eval_episodes`` fresh roads of the training's
distribution, the same at every evaluation and in every trial
(:func:`baselines.train.held_out_kwargs`, ``HELD_OUT_ROADS_SEED``): the objective is then
the mean return on roads none of the trial's pool, generalisation, where on l218-like it
is one train road's time. ``OUT/best.json`` holds the
best trial's SB3 arguments, ready for a sweep row's ``sb3`` table or ``descent train
--sb3``; ``OUT/trials.csv`` every trial.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from baselines.sb3_args import check_sb3_kwargs, check_sb3_with_env
from descent_env.errors import check_number
from descent_env.files import csv_text, write_atomic

NETS = {"small": [64, 64], "medium": [128, 128], "big": [256, 256]}
#: random draws of the search the fixed arguments are checked with before a study begins
#: (each categorical choice of a search, at most five, is missed by all 64 with p < 1e-6)
PROBE_DRAWS = 64


def _draw(fixed: dict[str, Any], space: dict[str, Callable[[str], Any]]) -> dict[str, Any]:
    """Each argument of ``space`` suggested by its function (given the argument's name, which
    Optuna's parameter takes), unless ``fixed`` holds it: a fixed argument is no dimension
    of the search."""
    return {name: fixed[name] if name in fixed else suggest(name) for name, suggest in space.items()}


def _with_fixed(drawn: dict[str, Any], policy: dict[str, Any], fixed: dict[str, Any]) -> dict[str, Any]:
    """The drawn arguments with every fixed one over them, ``policy_kwargs`` merged key by key."""
    return {**drawn, **fixed, "policy_kwargs": {**policy, **fixed.get("policy_kwargs", {})}}


def sample_ppo(trial, fixed: dict[str, Any] | None = None) -> dict[str, Any]:
    fixed = fixed or {}
    drawn = _draw(fixed, {
        "n_steps": lambda n: trial.suggest_categorical(n, [64, 128, 256, 512, 1024]),
        "learning_rate": lambda n: trial.suggest_float(n, 1e-5, 1e-3, log=True),
        "batch_size": lambda n: trial.suggest_categorical(n, [64, 128, 256, 512]),
        "n_epochs": lambda n: trial.suggest_categorical(n, [5, 10, 20]),
        "gamma": lambda n: trial.suggest_categorical(n, [0.98, 0.99, 0.995, 0.998]),
        "gae_lambda": lambda n: trial.suggest_categorical(n, [0.9, 0.95, 0.98]),
        "clip_range": lambda n: trial.suggest_categorical(n, [0.1, 0.2, 0.3]),
        "ent_coef": lambda n: trial.suggest_float(n, 1e-8, 1e-2, log=True),
    })  # fmt: skip
    policy = _draw(fixed.get("policy_kwargs", {}), {
        "net_arch": lambda n: NETS[trial.suggest_categorical(n, list(NETS))],
        "log_std_init": lambda n: trial.suggest_float(n, -2.0, 0.0),
    })  # fmt: skip
    drawn = {"learning_rate": drawn["learning_rate"], **drawn}  # (drawn second, listed first)
    return _with_fixed(drawn, policy, fixed)


def _off_policy(trial, fixed: dict[str, Any]) -> dict[str, Any]:
    drawn = _draw(fixed, {
        "train_freq": lambda n: trial.suggest_categorical(n, [1, 4, 8]),
        "learning_rate": lambda n: trial.suggest_float(n, 1e-5, 2e-3, log=True),
        "batch_size": lambda n: trial.suggest_categorical(n, [128, 256, 512]),
        "buffer_size": lambda n: trial.suggest_categorical(n, [100_000, 300_000, 1_000_000]),
        "learning_starts": lambda n: trial.suggest_categorical(n, [1_000, 2_000, 5_000, 10_000]),
        "gamma": lambda n: trial.suggest_categorical(n, [0.98, 0.99, 0.995, 0.998]),
        "tau": lambda n: trial.suggest_categorical(n, [0.005, 0.01, 0.02]),
    })  # fmt: skip
    drawn["train_freq"] = drawn.pop("train_freq")  # (drawn first, listed after tau)
    drawn["gradient_steps"] = drawn["train_freq"]  # a gradient step per env step, as the RL Zoo's
    policy = _draw(fixed.get("policy_kwargs", {}), {
        "net_arch": lambda n: NETS[trial.suggest_categorical(n, list(NETS))],
    })  # fmt: skip
    return _with_fixed(drawn, policy, fixed)


def sample_sac(trial, fixed: dict[str, Any] | None = None) -> dict[str, Any]:
    return _off_policy(trial, fixed or {})


def sample_td3(trial, fixed: dict[str, Any] | None = None) -> dict[str, Any]:
    fixed = fixed or {}
    noise = {"action_noise_std": lambda n: trial.suggest_float(n, 0.05, 0.5)}
    return _off_policy(trial, fixed) | _draw(fixed, noise)  # (drawn last, as before fixed arguments)


SAMPLERS = {"ppo": sample_ppo, "sac": sample_sac, "td3": sample_td3}


def _pruning_callback(trial, first_step: int = 0):
    """Called after each held-out evaluation: reports it to the trial (as step
    ``first_step`` + its number: a trial's later seeds go on from its earlier ones') and
    stops the training where the pruner says so."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Report(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.evaluations = 0
            self.pruned = False

        @property
        def best(self) -> float:
            """The best held-out evaluation so far (the EvalCallback's own record)."""
            return float(self.parent.best_mean_reward) if self.evaluations else float("-inf")

        def _on_step(self) -> bool:
            self.evaluations += 1
            trial.report(float(self.parent.last_mean_reward), first_step + self.evaluations)
            if trial.should_prune():
                self.pruned = True
                return False
            return True

    return Report()


def median_pruner(startup_trials: int, evaluations: int):
    """Optuna's median pruner, idle in the first ``startup_trials`` trials and, in each
    trial, over the first third of a seed's ``evaluations`` (at least the first one), the
    RL Zoo's warm-up: an evaluation before a setting's ``learning_starts`` (10 k steps in
    TD3's space, two evaluations of 5 k) rates the untrained actor, not the setting.
    (Optuna prunes from step ``n_warmup_steps`` on; the reports count from 1.)"""
    import optuna

    warmup = max(2, evaluations // 3 + 1)
    return optuna.pruners.MedianPruner(n_startup_trials=startup_trials, n_warmup_steps=warmup)


def tune(
    algo: str,
    out: str | Path,
    road: str = "l218-like",
    trials: int = 20,
    timeout_s: float | None = None,
    timesteps: int = 200_000,
    eval_steps: int = 20_000,
    eval_road: str = "l218-like",
    eval_episodes: int = 1,
    env_kwargs: dict[str, Any] | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    startup_trials: int = 5,
    threads: int | None = None,
    seeds: int = 1,
    fixed: dict[str, Any] | None = None,
    enqueue: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Search ``algo``'s hyperparameters on the train task ``road`` (see the module
    docstring); returns what ``OUT/best.json`` holds. ``threads``: torch's threads (two
    searches side by side on two cores: one each). ``seeds``: training seeds a trial
    (``seed``, ``seed + 1``, …; their runs in ``trials/NNNN/sK``, one seed's in
    ``trials/NNNN``). ``fixed``: SB3 arguments every trial trains with (as ``descent train
    --sb3``'s), as the RL Zoo's hyperparameter file fixes them: a searched argument given
    here is not searched; one outside the search (``policy_kwargs.n_critics``,
    ``eval_target_actor``) is added; a fixed ``policy_kwargs`` is merged key by key with
    the drawn one. A study keeps its fixed arguments:
    resuming it with others is refused. ``enqueue``: a point of the search (its parameters by
    Optuna's names, ``trials.csv``'s ``params``, e.g. the defaults of :mod:`baselines.hyperparams`),
    tried as the study's next trial unless a trial holds it already: the search's reference,
    scored in the same study."""
    import optuna

    from baselines.sweep import train_env
    from baselines.train import HELD_OUT_ROADS_SEED, _plain, train
    from descent_env.bench.suite import TRAIN, tasks

    if algo not in SAMPLERS:
        raise ValueError(f"tune: algo {algo!r} is none of {', '.join(sorted(SAMPLERS))}")
    train_roads = {t.road for t in tasks(split=TRAIN)}
    for name, value in (("road", road), ("eval_road", eval_road)):
        if value not in train_roads:
            raise ValueError(f"tune: {name} {value!r} is not a train task ({', '.join(sorted(train_roads))})")
    check_number("tune: trials", trials, 1, 100_000, integer=True)
    check_number("tune: timeout_s", timeout_s, 1, 1e7, optional=True)
    check_number("tune: timesteps", timesteps, 1, 1e10, integer=True)
    check_number("tune: eval_steps", eval_steps, 1, 1e9, integer=True)
    check_number("tune: seed", seed, 0, 2**31 - 1, integer=True)
    check_number("tune: startup_trials", startup_trials, 0, 10_000, integer=True)
    check_number("tune: threads", threads, 1, 256, integer=True, optional=True)
    check_number("tune: seeds", seeds, 1, 100, integer=True)
    check_number("tune: eval_episodes", eval_episodes, 1, 1_000, integer=True)
    eval_episodes = int(eval_episodes)
    check_sb3_kwargs(algo, fixed or {}, "tune: fixed")
    fixed = json.loads(json.dumps(_plain(fixed or {})))  # (as the study stores it: tuples as lists)
    if seed + seeds - 1 > 2**31 - 1:
        raise ValueError(f"tune: seeds {seed} … {seed + seeds - 1} go past 2**31 - 1")
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
    out = Path(out)
    base_road, kwargs = train_env(road, env_kwargs or {})
    check_sb3_with_env(fixed, kwargs, "tune: fixed")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    probe = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))  # (in memory)
    for _ in range(PROBE_DRAWS):  # a fixed buffer under a drawn batch: refused now, not trial by trial
        check_sb3_kwargs(algo, SAMPLERS[algo](probe.ask(), fixed), "tune: fixed, with the search's draws")
    if enqueue is not None:
        _check_enqueued(algo, enqueue, fixed, probe)
    out.mkdir(parents=True, exist_ok=True)

    def objective(trial) -> float:
        params = SAMPLERS[algo](trial, fixed)
        trial.set_user_attr("sb3", params)  # (listed in trials.csv, failed or not: train checks them)
        folder = out / "trials" / f"{trial.number:04d}"
        t0, bests, reported = time.perf_counter(), [], 0
        for k in range(seeds):
            report = _pruning_callback(trial, first_step=reported)
            train(base_road, algo, timesteps, seed + k, folder / f"s{seed + k}" if seeds > 1 else folder,
                  env_kwargs=kwargs, eval_road=eval_road, eval_freq_steps=eval_steps,
                  eval_episodes=eval_episodes, n_envs=n_envs, progress_bar=False, overrides=params,
                  checkpoint_freq_steps=timesteps, after_eval=report, optimum=False)  # fmt: skip
            trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 1))
            if report.pruned:
                raise optuna.TrialPruned()
            if report.evaluations == 0:
                raise ValueError(
                    f"tune: no held-out evaluation in {timesteps} steps (eval_steps {eval_steps})"
                )
            bests.append(report.best)
            reported += report.evaluations
        trial.set_user_attr("seed_bests", bests)
        return sum(bests) / len(bests)

    study = optuna.create_study(
        study_name=f"{algo}-{road}",
        storage=f"sqlite:///{out / 'study.db'}",
        load_if_exists=True,
        direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup_trials),
        pruner=median_pruner(startup_trials, timesteps // eval_steps),
    )
    if study.trials:  # resumed: seeded anew, or its start-up trials would be drawn again, each one
        resumed = np.random.SeedSequence([seed, len(study.trials)]).generate_state(1)[0]
        study.sampler = optuna.samplers.TPESampler(seed=int(resumed), n_startup_trials=startup_trials)
    stored = study.user_attrs.get("seeds", 1 if study.trials else None)  # (a study before seeds: one)
    if stored is not None and stored != seeds:
        raise ValueError(
            f"tune: {out / 'study.db'} scores {stored} seed(s) a trial; seeds {seeds} would mix them"
        )
    stored = study.user_attrs.get("fixed", {} if study.trials else None)  # (a study before fixed: none)
    if stored is not None and stored != fixed:
        raise ValueError(
            f"tune: {out / 'study.db'} fixes {json.dumps(stored)}; fixed {json.dumps(fixed)} would mix them"
        )
    evaluation: dict[str, Any] = {"eval_road": eval_road, "eval_episodes": eval_episodes}
    if eval_road == "procedural":
        evaluation["roads_seed"] = HELD_OUT_ROADS_SEED
    stored = study.user_attrs.get("evaluation")
    if stored is None and study.trials and evaluation != {"eval_road": eval_road, "eval_episodes": 1}:
        raise ValueError(  # (before it: one episode an evaluation, and "procedural" on a pool's roads)
            f"tune: {out / 'study.db'} was scored before eval_episodes, one episode an evaluation (on "
            f"'procedural': the pool's roads); {json.dumps(evaluation)} would mix them"
        )
    if stored is not None and stored != evaluation:
        raise ValueError(
            f"tune: {out / 'study.db'} evaluates {json.dumps(stored)}; "
            f"{json.dumps(evaluation)} would mix them"
        )
    study.set_user_attr("evaluation", evaluation)
    if enqueue is not None:
        study.enqueue_trial(enqueue, skip_if_exists=True)
    study.set_user_attr("seeds", seeds)
    study.set_user_attr("fixed", fixed)

    def stoppable(trial) -> float:
        try:
            return objective(trial)
        except (SystemExit, KeyboardInterrupt) as e:  # SIGTERM (the CLI's SystemExit), Ctrl-C
            study.tell(trial, state=optuna.trial.TrialState.FAIL)  # (Optuna leaves a SystemExit's
            raise _Stopped(e) from None  # trial RUNNING, and logs a Ctrl-C's with its traceback)

    try:
        study.optimize(stoppable, n_trials=trials, timeout=timeout_s, catch=(ValueError, RuntimeError))
    except _Stopped as stop:
        write_results(study, algo, road, out)  # the stopped trial listed as failed
        raise stop.args[0] from None
    return write_results(study, algo, road, out)


def _check_enqueued(algo: str, point: Any, fixed: dict[str, Any], probe) -> None:
    """``point`` a point of ``algo``'s search under ``fixed``: a table of its parameters,
    each a value the search may draw (a float in its range, a choice among its choices)."""
    import warnings

    if not isinstance(point, dict):
        raise ValueError(f"tune: enqueue: must be a table of the search's parameters, got {point!r}")
    names = set(probe.trials[0].params)
    held = sorted(set(point) & (set(fixed) | set(fixed.get("policy_kwargs", {}))))
    if held:
        raise ValueError(f"tune: enqueue: {held} are fixed (--sb3), not searched")
    unknown = sorted(set(point) - names)
    if unknown:
        raise ValueError(f"tune: enqueue: {unknown} are none of the search's parameters {sorted(names)}")
    probe.enqueue_trial(point)
    trial = probe.ask()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # (Optuna warns of a float outside its range, and uses it)
            drawn = SAMPLERS[algo](trial, fixed)
    except (ValueError, TypeError, UserWarning) as e:
        raise ValueError(f"tune: enqueue: {point!r}: {e}") from None
    check_sb3_kwargs(algo, drawn, "tune: enqueue")


class _Stopped(BaseException):
    """A trial stopped by SIGTERM or Ctrl-C (the exception it carries), past Optuna's handlers."""


def write_results(study, algo: str, road: str, out: Path) -> dict[str, Any]:
    import optuna

    states = optuna.trial.TrialState
    done = [t for t in study.trials if t.state == states.COMPLETE]
    rows = []
    for t in study.trials:
        bests = t.user_attrs.get("seed_bests")
        rows.append([t.number, t.state.name, t.value, None if bests is None else json.dumps(bests),
                     t.user_attrs.get("wall_s"), json.dumps(t.user_attrs.get("sb3")),
                     json.dumps(t.params)])  # fmt: skip
    write_atomic(
        out / "trials.csv",
        csv_text(["trial", "state", "value", "seed_bests", "wall_s", "sb3", "params"], rows),
    )
    result: dict[str, Any] = {
        "algo": algo,
        "road": road,
        "trials": len(study.trials),
        "complete": len(done),
        "pruned": sum(t.state == states.PRUNED for t in study.trials),
        "failed": sum(t.state == states.FAIL for t in study.trials),
        "fixed": study.user_attrs.get("fixed", {}),
    }
    if done:
        best = max(done, key=lambda t: t.value)
        result |= {"best_trial": best.number, "value": best.value, "sb3": best.user_attrs["sb3"],
                   "folder": str(out / "trials" / f"{best.number:04d}")}  # fmt: skip
        if "seed_bests" in best.user_attrs:
            result["seed_bests"] = best.user_attrs["seed_bests"]
    write_atomic(out / "best.json", json.dumps(result, indent=2))
    return result
