"""``descent train | rollout | select | compare | study``: RL baselines against the optimum."""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import replace
from pathlib import Path

from descent_env.physics.params import PRESETS, preset
from descent_env.road.bundled import BUNDLED

_ROAD_HELP = f"bundled name ({', '.join(BUNDLED)}) or a road file"


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _rider_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS))
    p.add_argument("--mu", type=float, help="the rider's friction coefficient (default the preset's)")


def _rider(args: argparse.Namespace):
    rider = preset(args.preset)
    return rider if args.mu is None else replace(rider, mu=args.mu)


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ray", metavar="ADDRESS", help="run the grid on a Ray cluster ('auto', 'local' or host:port)"
    )
    p.add_argument("--processes", type=int, default=None, help="local worker processes (default: CPU count)")


def register(sub: argparse._SubParsersAction) -> None:
    from baselines.hyperparams import ALGOS

    t = sub.add_parser("train", help="train an SB3 agent (PPO, SAC, TD3) on a road")
    t.add_argument("road", help=_ROAD_HELP)
    t.add_argument("--algo", required=True, help=f"one of {', '.join(ALGOS)}")
    t.add_argument("--timesteps", type=int, required=True)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, metavar="DIR")
    t.add_argument("--mu-range", type=_floats, help="domain randomisation of μ per episode, e.g. 0.5,0.9")
    t.add_argument("--procedural", action="store_true", help="train on random procedural roads")
    t.add_argument(
        "--eval-road", default="procedural", help="held-out road for the EvalCallback ('none': no eval)"
    )
    t.add_argument("--n-envs", type=int)
    t.add_argument(
        "--env", action="append", default=[], metavar="FIELD=VALUE",
        help="any EnvConfig field, VALUE in JSON (e.g. speed_preview=true, procedural_pool=512, "
        "'road_pool=[\"sa-calobra\"]'); repeatable",
    )  # fmt: skip
    t.add_argument(
        "--sb3", action="append", default=[], metavar="KWARG=VALUE",
        help="an SB3 keyword argument replacing the default, VALUE in JSON or text "
        "(e.g. learning_rate=lin_3e-4, ent_coef=0.01); repeatable",
    )  # fmt: skip
    _rider_args(t)
    t.set_defaults(func=_train)

    r = sub.add_parser("rollout", help="roll a controller out on a road")
    r.add_argument("road", help=_ROAD_HELP)
    r.add_argument(
        "--controller",
        required=True,
        help="heuristic | line[:DELTA] | ocp[:SOL.npz] | ocp-open[:SOL.npz] | ocp-resolve | sb3:MODEL",
    )
    r.add_argument("--episodes", type=int, default=1)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--json", action="store_true")
    _rider_args(r)
    r.set_defaults(func=_rollout)

    c = sub.add_parser("compare", help="controllers against the OCP optimum: table and plots")
    c.add_argument("road", help=_ROAD_HELP)
    c.add_argument(
        "--agents", nargs="+", required=True, metavar="SPEC", help="controller specs (see rollout)"
    )
    c.add_argument("--episodes", type=int, default=1)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", metavar="DIR")
    c.add_argument("--json", action="store_true")
    _rider_args(c)
    c.set_defaults(func=_compare)

    sel = sub.add_parser(
        "select", help="ride every checkpoint of a run on evaluation tasks, keep the best as RUN/selected"
    )
    sel.add_argument("run", metavar="RUN", help="a run folder of descent train")
    sel.add_argument(
        "--road", action="append", default=[], metavar="ROAD",
        help="a road ridden once from its start (repeatable; default: the run's training road)",
    )  # fmt: skip
    sel.add_argument(
        "--procedural", type=int, default=0, metavar="K",
        help="also K held-out procedural roads of the run's training distribution",
    )  # fmt: skip
    _executor_args(sel)
    sel.set_defaults(func=_select)

    s = sub.add_parser("study", help="margins, robustness and generalisation studies")
    studies = s.add_subparsers(dest="study", required=True)
    m = studies.add_parser("margins", help="time against the g-g and lateral safety margins")
    m.add_argument("road", help=_ROAD_HELP)
    m.add_argument("--controller", help="also roll this controller out under each margin")
    m.add_argument("--gg-margins", type=_floats, default=(0.0, 0.5, 1.0, 1.5, 2.0))
    m.add_argument("--lateral-margins", type=_floats, default=(0.0, 0.25, 0.5, 1.0))
    m.add_argument("--out", required=True, metavar="DIR")
    _rider_args(m)
    _executor_args(m)
    m.set_defaults(func=_study_margins)
    rb = studies.add_parser("robustness", help="planned/trained at one μ, evaluated at others")
    rb.add_argument("road", help=_ROAD_HELP)
    rb.add_argument(
        "--controllers", nargs="+", default=["ocp-open", "ocp", "ocp-resolve"], metavar="[LABEL=]SPEC"
    )
    rb.add_argument("--mus", type=_floats, default=(0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9))
    rb.add_argument("--plan-mu", type=float, default=0.75)
    rb.add_argument(
        "--preview-noise", type=float, default=0.0, help="noise on the road preview (scaled units)"
    )
    rb.add_argument(
        "--survey-noise-m", type=float, default=0.0,
        help="noisy road data: each controller's map is a GPS survey of the road with this error (m)",
    )  # fmt: skip
    rb.add_argument("--surveys", type=int, default=1, help="with --survey-noise-m: surveys (seeds) per cell")
    rb.add_argument("--episodes", type=int, default=1)
    rb.add_argument("--out", required=True, metavar="DIR")
    _rider_args(rb)
    _executor_args(rb)
    rb.set_defaults(func=_study_robustness)
    g = studies.add_parser("generalisation", help="controllers on roads they were not trained on")
    g.add_argument("--controllers", nargs="+", required=True, metavar="[LABEL=]SPEC")
    g.add_argument("--roads", nargs="+", default=["redebus", "sa-calobra"])
    g.add_argument("--out", required=True, metavar="DIR")
    _rider_args(g)
    _executor_args(g)
    g.set_defaults(func=_study_generalisation)


def _labelled(specs: list[str]) -> dict[str, str]:
    out = {}
    for item in specs:
        label, sep, spec = item.partition("=")
        out[label if sep else item] = spec if sep else item
    return out


def _assignments(items: list[str], flag: str, allowed: set[str] | None) -> dict:
    """``NAME=VALUE`` pairs, VALUE as JSON (lists become tuples) or else as text."""
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise ValueError(f"{flag} {item!r}: expected NAME=VALUE")
        if allowed is not None and name not in allowed:
            raise ValueError(
                f"{flag} {name!r}: not an EnvConfig field; choose from {', '.join(sorted(allowed))}"
            )
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[name] = tuple(value) if isinstance(value, list) else value
    return out


def _train(args: argparse.Namespace) -> int:
    from baselines.hyperparams import algo_defaults
    from baselines.train import train
    from descent_env.env import EnvConfig

    algo_defaults(args.algo)  # an unknown algorithm fails before anything is built
    env_kwargs = {"rider": _rider(args)}
    if args.mu_range:
        if len(args.mu_range) != 2:
            raise ValueError(f"--mu-range: expected LOW,HIGH, got {args.mu_range}")
        env_kwargs["mu_range"] = args.mu_range
    if args.procedural:
        env_kwargs["procedural"] = True
    fields = {f.name for f in dataclasses.fields(EnvConfig)} - {"road", "rider"}
    env_kwargs |= _assignments(args.env, "--env", fields)
    overrides = _assignments(args.sb3, "--sb3", None)
    eval_road = None if args.eval_road == "none" else args.eval_road
    path = train(args.road, args.algo, args.timesteps, args.seed, args.out, env_kwargs, eval_road,
                 n_envs=args.n_envs, overrides=overrides)  # fmt: skip
    print(json.dumps(json.loads((path / "meta.json").read_text()), indent=2))
    return 0


def _rollout(args: argparse.Namespace) -> int:
    from baselines.controllers import env_for, make_controller
    from baselines.rollout import rollout, summarise

    env = env_for(args.controller, road=args.road, rider=_rider(args))
    rows = rollout(env, make_controller(args.controller, env), args.episodes, args.seed)
    out = {"road": env.road.name, "controller": args.controller, **summarise(rows), "per_episode": rows}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for r in rows:
            end = (
                "finished"
                if r["finished"]
                else "crashed"
                if r["crashed"]
                else "stalled"
                if r["stalled"]
                else "cut"
            )
            print(
                f"episode {r['episode']}: {r['time_s']:8.2f} s  {end:8s}"
                f"  clipped {100 * r['clip_share']:.1f} %"
            )
        print(f"mean time {out['mean_time_s']} s, finish rate {out['finish_rate']:.2f}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from baselines.compare import compare

    result = compare(args.road, args.agents, args.episodes, args.seed, {"rider": _rider(args)}, args.out)
    if args.json:
        print(json.dumps(result, indent=2, default=str))
    else:
        print(f"{'controller':>28} {'time_s':>9} {'gap_%':>7} {'finish':>6} {'braking':>7} {'max|ay|':>7}")
        for r in result["rows"]:
            t = "-" if r["time_s"] is None else f"{r['time_s']:.2f}"
            g = "-" if r["gap_pct"] is None else f"{r['gap_pct']:.2f}"
            print(
                f"{r['controller'][-28:]:>28} {t:>9} {g:>7} {r['finish_rate']:6.2f} "
                f"{r['braking_share']:7.3f} {r['max_abs_ay_mps2']:7.2f}"
            )
    return 0


def _select(args: argparse.Namespace) -> int:
    from baselines.select import procedural_task, road_task, select_checkpoint
    from baselines.train import META

    roads = args.road
    if not roads and not args.procedural:
        trained = json.loads((Path(args.run) / META).read_text())["env_kwargs"]
        if trained.get("procedural"):
            raise ValueError(f"{args.run}: trained on procedural roads; give --road or --procedural K")
        roads = [trained["road"]]
    tasks = [road_task(args.run, r) for r in roads]
    if args.procedural:
        tasks.append(procedural_task(args.run, args.procedural))
    selection = select_checkpoint(args.run, tasks, _executor(args))
    for r in selection["models"]:
        done = f"{r['finished']}/{r['episodes']}"
        print(f"{r['steps']:>10d} steps  return {r['total_return']:10.2f}  finished {done}")
    best = selection["selected"]
    print(f"selected {best['model']} ({best['steps']} steps) -> {Path(args.run) / 'selected' / 'model.zip'}")
    return 0


def _executor(args: argparse.Namespace):
    from baselines.executor import make_executor

    return make_executor(args.ray, args.processes)


def _study_margins(args: argparse.Namespace) -> int:
    from baselines.studies import margins_study

    rows = margins_study(
        args.road,
        args.controller,
        args.gg_margins,
        args.lateral_margins,
        _rider(args),
        _executor(args),
        args.out,
    )
    print(json.dumps(rows, indent=2))
    return 0


def _study_robustness(args: argparse.Namespace) -> int:
    from baselines.studies import robustness_study

    rows = robustness_study(
        args.road,
        _labelled(args.controllers),
        mus=args.mus,
        plan_mu=args.plan_mu,
        preview_noise=args.preview_noise,
        survey_noise_m=args.survey_noise_m,
        survey_seeds=tuple(range(args.surveys)),
        episodes=args.episodes,
        rider=_rider(args),
        executor=_executor(args),
        out=args.out,
    )
    print(json.dumps(rows, indent=2))
    return 0


def _study_generalisation(args: argparse.Namespace) -> int:
    from baselines.studies import generalisation_study

    rows = generalisation_study(
        _labelled(args.controllers), tuple(args.roads), _rider(args), _executor(args), args.out
    )
    print(json.dumps(rows, indent=2))
    return 0
