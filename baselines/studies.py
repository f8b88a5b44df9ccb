"""The studies: grids of independent runs through one executor, each writing a table
(CSV and JSON) and a figure.

- :func:`margins_study`: OCP time and a controller's time against the g-g margin δ and the
  lateral margin (thesis §5.5.2: what do margins cost?);
- :func:`robustness_study`: controllers planned or trained at the nominal μ, evaluated at
  other μ (and with noisy road preview), against the OCP re-solved at the true μ;
- :func:`generalisation_study`: controllers on roads they were not trained on, against
  each road's optimum.

Tasks are dicts of plain values and the workers module-level functions, so that local
processes and Ray run the same code.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from baselines.executor import LocalExecutor
from baselines.train import env_kwargs_from_json, env_kwargs_to_json
from descent_env.files import write_atomic, write_csv
from descent_env.physics.params import RiderBike


# ---------------------------------------------------------------------- workers
def ocp_task(task: dict) -> dict:
    """The optimum of the env task ``task["env_kwargs"]``: its time, or why there is none."""
    from baselines.controllers import solve_for_env
    from descent_env.env import DescentEnv

    env = DescentEnv(**env_kwargs_from_json(task["env_kwargs"]))
    try:
        sol = solve_for_env(env)
    except (RuntimeError, ValueError) as e:
        return {**task, "time_s": None, "error": str(e)}
    return {**task, "time_s": sol.time_s, "braking_share": sol.braking_share}


def rollout_task(task: dict) -> dict:
    """``task["controller"]`` rolled out ``task["episodes"]`` times in the env task."""
    from baselines.controllers import env_for, make_controller
    from baselines.rollout import rollout, summarise

    env = env_for(task["controller"], **env_kwargs_from_json(task["env_kwargs"]))
    try:
        rows = rollout(
            env, make_controller(task["controller"], env), task.get("episodes", 1), task.get("seed", 0)
        )
    except RuntimeError as e:  # e.g. an OCP to replay that did not converge
        return {**task, "error": str(e), "finish_rate": 0.0, "mean_time_s": None}
    return {**task, **summarise(rows)}


# ---------------------------------------------------------------------- helpers
def _rider_kwargs(rider: RiderBike | None) -> dict:
    return env_kwargs_to_json({"rider": rider or RiderBike()})


def _write(rows: list[dict], folder: Path, name: str) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    flat = [{k: v for k, v in r.items() if not isinstance(v, dict)} for r in rows]
    keys = list(dict.fromkeys(k for r in flat for k in r))
    write_csv(folder / f"{name}.csv", flat, keys)
    write_atomic(folder / f"{name}.json", json.dumps(rows, indent=2, default=str))
    return [folder / f"{name}.csv", folder / f"{name}.json"]


def mpc_planned_at(spec: str, plan_mu: float) -> str:
    """An ``mpc`` spec with its model at ``plan_mu`` (the env's rider is the true one here)."""
    kind, _, arg = spec.partition(":")
    if kind != "mpc" or "model_mu=" in arg:
        return spec
    if arg and "=" not in arg:
        arg = f"horizon_m={arg}"
    return f"mpc:{arg + ',' if arg else ''}model_mu={plan_mu:g}"


# ---------------------------------------------------------------------- studies
def margins_study(
    road: str,
    controller: str | None = None,
    gg_margins_mps2: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0),
    lateral_margins_m: tuple[float, ...] = (0.0, 0.25, 0.5, 1.0),
    rider: RiderBike | None = None,
    executor=None,
    out: str | Path | None = None,
) -> list[dict]:
    """Per (δ, lateral margin): the OCP's time and, with ``controller`` (a spec, e.g. an
    agent ``sb3:MODEL`` or ``ocp``), that controller's time in the env with those margins."""
    executor = executor or LocalExecutor()
    cells = [(d, m) for d in gg_margins_mps2 for m in lateral_margins_m]
    base = {"road": road, **_rider_kwargs(rider)}
    kw = [{**base, "gg_margin_mps2": d, "lateral_margin_m": m} for d, m in cells]
    ocp = executor.map(ocp_task, [{"env_kwargs": k} for k in kw])
    ctrl = (
        executor.map(rollout_task, [{"env_kwargs": k, "controller": controller} for k in kw])
        if controller
        else None
    )
    rows = []
    for i, (d, m) in enumerate(cells):
        row = {"gg_margin_mps2": d, "lateral_margin_m": m, "ocp_time_s": ocp[i]["time_s"]}
        if ctrl:
            row |= {
                "controller": controller,
                "time_s": ctrl[i]["mean_time_s"],
                "finish_rate": ctrl[i]["finish_rate"],
            }
        rows.append(row)
    free = next(r["ocp_time_s"] for r in rows if r["gg_margin_mps2"] == 0 and r["lateral_margin_m"] == 0)
    for r in rows:
        r["ocp_cost_s"] = None if r["ocp_time_s"] is None or free is None else r["ocp_time_s"] - free
    if out is not None:
        folder = Path(out)
        _write(rows, folder, "margins")
        _plot_margins(rows, folder / "margins.png", road)
    return rows


def robustness_study(
    road: str,
    controllers: dict[str, str],
    mus: tuple[float, ...] = (0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9),
    plan_mu: float = 0.75,
    preview_noise: float = 0.0,
    survey_noise_m: float = 0.0,
    survey_seeds: tuple[int, ...] = (0,),
    episodes: int = 1,
    rider: RiderBike | None = None,
    executor=None,
    out: str | Path = "out/robustness",
) -> list[dict]:
    """Controllers planned or trained at ``plan_mu`` evaluated at each true μ: finish
    rate and time loss against the OCP re-solved with the true μ.

    ``controllers`` maps a label to a spec; the specs ``ocp-open`` and ``ocp`` are planned
    at ``plan_mu`` here (saved to ``out``), ``ocp-resolve`` re-plans at the true μ, ``mpc``
    plans at ``plan_mu`` (unless its spec sets ``model_mu``), ``mpc-adaptive`` at the μ it
    estimates. The reference is the bare optimum at the true μ.
    ``preview_noise`` adds noise on the road preview (for agents). ``survey_noise_m``: noisy
    road data, each controller riding the true road with a GPS survey of it as its map
    (``EnvConfig.survey_noise_m``: the agents' preview, the OCP controllers' plans), one
    survey per seed in ``survey_seeds``; the reference stays the optimum on the true road."""
    from baselines.controllers import REPLAY_MARGINS, solve_for_env
    from descent_env.env import DescentEnv

    executor, rider = executor or LocalExecutor(), rider or RiderBike()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    seeds = survey_seeds if survey_noise_m > 0 else (0,)
    survey = {
        sd: {"survey_noise_m": survey_noise_m, "survey_seed": sd} if survey_noise_m > 0 else {}
        for sd in seeds
    }
    specs = {}  # (label, survey seed) → spec; the OCP plans at plan_mu on each survey
    for sd in seeds:
        plan_env = DescentEnv(
            **env_kwargs_from_json({"road": road, **_rider_kwargs(replace(rider, mu=plan_mu)), **survey[sd]})
        )
        plans = {}  # the bare plan (open loop) and the plan with the replay margins (closed loop)
        for spec, margins in (("ocp-open", (0.0, 0.0)), ("ocp", REPLAY_MARGINS)):
            name = f"{spec}_plan_mu{plan_mu:g}" + (
                f"_survey{survey_noise_m:g}m_seed{sd}" if survey[sd] else ""
            )
            plans[spec] = solve_for_env(plan_env, margins=margins).save(folder / f"{name}.npz")
        for label, spec in controllers.items():
            specs[label, sd] = f"{spec}:{plans[spec]}" if spec in plans else mpc_planned_at(spec, plan_mu)
    kw = {mu: {"road": road, **_rider_kwargs(replace(rider, mu=mu))} for mu in mus}
    reference = executor.map(ocp_task, [{"env_kwargs": kw[mu]} for mu in mus])
    tasks = [
        {"env_kwargs": {**kw[mu], "preview_noise": preview_noise, **survey[sd]}, "controller": spec,
         "label": label, "mu": mu, "survey_seed": sd, "episodes": episodes}
        for mu in mus
        for (label, sd), spec in specs.items()
    ]  # fmt: skip
    results = executor.map(rollout_task, tasks)
    ref = {mu: r["time_s"] for mu, r in zip(mus, reference, strict=True)}
    rows = []
    for r in results:
        t, best = r["mean_time_s"], ref[r["mu"]]
        rows.append(
            {
                "mu": r["mu"],
                "controller": r["label"],
                "finish_rate": r["finish_rate"],
                "time_s": t,
                "optimal_time_s": best,
                "time_loss_s": None if t is None or best is None else t - best,
                "preview_noise": preview_noise,
                "survey_noise_m": survey_noise_m,
                "survey_seed": r["survey_seed"],
                "error": r.get("error"),
            }
        )
    _write(rows, folder, "robustness")
    _plot_robustness(rows, folder / "robustness.png", road, plan_mu)
    return rows


def generalisation_study(
    controllers: dict[str, str],
    roads: tuple[str, ...] = ("redebus", "sa-calobra"),
    rider: RiderBike | None = None,
    executor=None,
    out: str | Path | None = None,
) -> list[dict]:
    """Each controller on each road (trained elsewhere): time, gap to the road's optimum."""
    executor = executor or LocalExecutor()
    kw = {road: {"road": road, **_rider_kwargs(rider)} for road in roads}
    reference = dict(zip(roads, executor.map(ocp_task, [{"env_kwargs": kw[r]} for r in roads]), strict=True))
    tasks = [
        {"env_kwargs": kw[r], "controller": s, "label": k, "road": r}
        for r in roads
        for k, s in controllers.items()
    ]
    rows = []
    for r in executor.map(rollout_task, tasks):
        best, t = reference[r["road"]]["time_s"], r["mean_time_s"]
        rows.append(
            {
                "road": r["road"],
                "controller": r["label"],
                "finish_rate": r["finish_rate"],
                "time_s": t,
                "optimal_time_s": best,
                "gap_pct": None if t is None or best is None else 100 * (t / best - 1),
            }
        )
    if out is not None:
        _write(rows, Path(out), "generalisation")
        _plot_generalisation(rows, Path(out) / "generalisation.png")
    return rows


# ---------------------------------------------------------------------- figures
def _plot_margins(rows: list[dict], path: Path, road: str) -> None:
    from descent_env.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    for m in sorted({r["lateral_margin_m"] for r in rows}):
        sub = sorted((r for r in rows if r["lateral_margin_m"] == m), key=lambda r: r["gg_margin_mps2"])
        d = [r["gg_margin_mps2"] for r in sub]
        line = ax.plot(d, [r["ocp_time_s"] for r in sub], "o-", label=f"OCP, lateral {m:g} m")[0]
        if "time_s" in sub[0]:
            ax.plot(
                d,
                [np.nan if r["time_s"] is None else r["time_s"] for r in sub],
                "s--",
                color=line.get_color(),
                label=f"{sub[0]['controller']}, lateral {m:g} m",
            )
    ax.set_xlabel("g-g margin δ [m/s²]")
    ax.set_ylabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{road}: what safety margins cost")
    save_figure(fig, path)


def _plot_robustness(rows: list[dict], path: Path, road: str, plan_mu: float) -> None:
    from descent_env.figures import pyplot, save_figure

    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for label in dict.fromkeys(r["controller"] for r in rows):  # means over the surveys
        mus = sorted({r["mu"] for r in rows if r["controller"] == label})
        cells = [[r for r in rows if r["controller"] == label and r["mu"] == mu] for mu in mus]
        a.plot(mus, [np.mean([r["finish_rate"] for r in c]) for c in cells], "o-", label=label)
        losses = [[r["time_loss_s"] for r in c if r["time_loss_s"] is not None] for c in cells]
        b.plot(mus, [np.mean(x) if x else np.nan for x in losses], "o-", label=label)
    for ax, title in ((a, "finish rate"), (b, "time lost to the OCP at the true μ [s]")):
        ax.axvline(plan_mu, color="0.5", ls=":", lw=0.8)
        ax.set_xlabel("true μ")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    a.legend(fontsize=7)
    noise = rows[0].get("survey_noise_m") if rows else 0
    fig.suptitle(
        f"{road}: planned / trained at μ = {plan_mu:g}"
        + (f", map from a ±{noise:g} m survey" if noise else "")
    )
    save_figure(fig, path)


def _plot_generalisation(rows: list[dict], path: Path) -> None:
    """Gap to each road's optimum per controller (bars); a crash is an ✗ at the top."""
    from descent_env.figures import pyplot, save_figure

    plt = pyplot()
    roads = list(dict.fromkeys(r["road"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(roads) * len(controllers) ** 0.5 + 3), 4.5),
                           constrained_layout=True)  # fmt: skip
    width = 0.8 / len(controllers)
    finished = [r["gap_pct"] for r in rows if r["gap_pct"] is not None]
    top = max(finished, default=10.0) * 1.15 + 1
    for k, name in enumerate(controllers):
        for j, road in enumerate(roads):
            r = next(x for x in rows if x["road"] == road and x["controller"] == name)
            x = j + (k - (len(controllers) - 1) / 2) * width
            if r["gap_pct"] is None:
                ax.plot(x, top, "x", color=f"C{k}", ms=10, mew=2)
            else:
                ax.bar(x, r["gap_pct"], width, color=f"C{k}", label=name if j == 0 else None)
        ax.plot([], [], "x", color=f"C{k}", label=f"{name}: crashed" if any(
            x["gap_pct"] is None for x in rows if x["controller"] == name) else None)  # fmt: skip
    ax.set_xticks(range(len(roads)), roads)
    ax.set_ylabel("time over the road's optimum [%] (✗: crashed)")
    ax.set_ylim(0, top * 1.08)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    ax.set_title("controllers on roads they were not trained on")
    save_figure(fig, path)
