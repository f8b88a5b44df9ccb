"""``descent train | rollout | select | compare | study``: RL baselines against the optimum."""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import replace
from pathlib import Path

from descent_env.cli.args import input_dir, number, numbers, output_dir
from descent_env.physics.params import PRESETS, preset
from descent_env.road.bundled import BUNDLED

_ROAD_HELP = f"bundled name ({', '.join(BUNDLED)}) or a road file"


def _rider_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS), help="the rider and bike")
    p.add_argument(
        "--mu", type=number(0.2, 1.4), help="the rider's friction coefficient (default: the preset's)"
    )


def _rider(args: argparse.Namespace):
    rider = preset(args.preset)
    return rider if args.mu is None else replace(rider, mu=args.mu)


def _executor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ray", metavar="ADDRESS", help="run the grid on a Ray cluster ('auto', 'local' or host:port)"
    )
    p.add_argument(
        "--processes",
        type=number(1, 256, integer=True),
        default=None,
        help="local worker processes (default: the CPU count)",
    )


def _episodes_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--episodes", type=number(1, 10_000, integer=True), default=1, help="episodes per controller"
    )
    p.add_argument(
        "--seed", type=number(0, 2**31 - 1, integer=True), default=0, help="seed of the first episode"
    )


def register(sub: argparse._SubParsersAction) -> None:
    from baselines.controllers import SPEC_HELP
    from baselines.hyperparams import ALGOS

    t = sub.add_parser("train", help="train an SB3 agent (PPO, SAC, TD3) on a road")
    t.add_argument("road", help=_ROAD_HELP)
    t.add_argument("--algo", required=True, choices=sorted(ALGOS), help="the algorithm")
    t.add_argument(
        "--timesteps", type=number(1, 1e10, integer=True), required=True, help="env steps to train"
    )
    t.add_argument("--seed", type=number(0, 2**31 - 1, integer=True), default=0, help="training seed")
    t.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="the run's folder (an old run there is kept until the new one is complete)",
    )
    t.add_argument(
        "--mu-range", type=numbers(0.2, 1.4, count=2), help="domain randomisation of μ, e.g. 0.5,0.9"
    )
    t.add_argument("--procedural", action="store_true", help="train on random procedural roads")
    t.add_argument(
        "--eval-road", default="procedural", help="held-out road for the EvalCallback ('none': no eval)"
    )
    t.add_argument(
        "--eval-steps",
        type=number(1, 1e9, integer=True),
        default=50_000,
        help="env steps between held-out evaluations",
    )
    t.add_argument(
        "--checkpoint-steps",
        type=number(1, 1e9, integer=True),
        default=50_000,
        help="env steps between checkpoints (what descent select chooses among)",
    )
    t.add_argument(
        "--n-envs",
        type=number(1, 4096, integer=True),
        help="parallel riders (default: the algorithm's, 16 for PPO, 4 for SAC and TD3)",
    )
    t.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="any EnvConfig field, VALUE in JSON (e.g. speed_preview=true, procedural_pool=512, "
        "'road_pool=[\"sa-calobra\"]'); repeatable",
    )
    t.add_argument(
        "--sb3",
        action="append",
        default=[],
        metavar="KWARG=VALUE",
        help="an SB3 keyword argument replacing the default, VALUE in JSON or text "
        "(e.g. learning_rate=lin_3e-4, ent_coef=0.01); repeatable",
    )
    t.add_argument("--json", action="store_true", help="print the run's meta.json")
    _rider_args(t)
    t.set_defaults(func=_train)

    r = sub.add_parser("rollout", help="roll a controller out on a road")
    r.add_argument("road", help=_ROAD_HELP)
    r.add_argument("--controller", required=True, help=SPEC_HELP)
    _episodes_args(r)
    r.add_argument("--json", action="store_true", help="print the result as JSON")
    _rider_args(r)
    r.set_defaults(func=_rollout)

    c = sub.add_parser("compare", help="controllers against the OCP optimum: table and plots")
    c.add_argument("road", help=_ROAD_HELP)
    c.add_argument(
        "--agents", nargs="+", required=True, metavar="SPEC", help=f"controller specs: {SPEC_HELP}"
    )
    _episodes_args(c)
    c.add_argument(
        "--out", metavar="DIR", type=output_dir, help="write compare.csv, compare.json and figures"
    )
    c.add_argument("--json", action="store_true", help="print the result as JSON")
    _rider_args(c)
    c.set_defaults(func=_compare)

    sel = sub.add_parser(
        "select", help="ride every checkpoint of a run on evaluation tasks, keep the best as RUN/selected"
    )
    sel.add_argument("run", metavar="RUN", type=input_dir, help="a run folder of descent train")
    sel.add_argument(
        "--road",
        action="append",
        default=[],
        metavar="ROAD",
        help="a road ridden once from its start (repeatable; default: the run's training road)",
    )
    sel.add_argument(
        "--procedural",
        type=number(0, 10_000, integer=True),
        default=0,
        metavar="K",
        help="also K held-out procedural roads of the run's training distribution",
    )
    sel.add_argument("--json", action="store_true", help="print the selection as JSON")
    _executor_args(sel)
    sel.set_defaults(func=_select)

    s = sub.add_parser("study", help="margins, robustness and generalisation studies")
    studies = s.add_subparsers(dest="study", required=True)
    m = studies.add_parser("margins", help="time against the g-g and lateral safety margins")
    m.add_argument("road", help=_ROAD_HELP)
    m.add_argument("--controller", help=f"also roll this controller out under each margin ({SPEC_HELP})")
    m.add_argument(
        "--gg-margins",
        type=numbers(0, 10),
        default=(0.0, 0.5, 1.0, 1.5, 2.0),
        help="g-g margins δ (m/s²), comma-separated",
    )
    m.add_argument(
        "--lateral-margins",
        type=numbers(0, 10),
        default=(0.0, 0.25, 0.5, 1.0),
        help="lateral margins (m), comma-separated",
    )
    m.add_argument("--out", required=True, metavar="DIR", type=output_dir, help="write margins.csv/json/png")
    m.add_argument("--json", action="store_true", help="print the rows as JSON")
    _rider_args(m)
    _executor_args(m)
    m.set_defaults(func=_study_margins)
    rb = studies.add_parser("robustness", help="planned/trained at one μ, evaluated at others")
    rb.add_argument("road", help=_ROAD_HELP)
    rb.add_argument(
        "--controllers",
        nargs="+",
        default=["ocp-open", "ocp", "ocp-resolve"],
        metavar="[LABEL=]SPEC",
        help=f"controller specs, optionally labelled ({SPEC_HELP})",
    )
    rb.add_argument(
        "--mus",
        type=numbers(0.2, 1.4),
        default=(0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9),
        help="the true friction coefficients, comma-separated",
    )
    rb.add_argument("--plan-mu", type=number(0.2, 1.4), default=0.75, help="the μ controllers plan with")
    rb.add_argument(
        "--preview-noise", type=number(0, 10), default=0.0, help="noise on the road preview (scaled units)"
    )
    rb.add_argument(
        "--survey-noise-m",
        type=number(0, 20),
        default=0.0,
        help="noisy road data: each controller's map is a GPS survey of the road with this error (m)",
    )
    rb.add_argument(
        "--surveys",
        type=number(1, 100, integer=True),
        default=1,
        help="with --survey-noise-m: surveys (seeds) per cell",
    )
    rb.add_argument("--episodes", type=number(1, 10_000, integer=True), default=1, help="episodes per cell")
    rb.add_argument(
        "--out", required=True, metavar="DIR", type=output_dir, help="write robustness.csv/json/png"
    )
    rb.add_argument("--json", action="store_true", help="print the rows as JSON")
    _rider_args(rb)
    _executor_args(rb)
    rb.set_defaults(func=_study_robustness)
    g = studies.add_parser("generalisation", help="controllers on roads they were not trained on")
    g.add_argument(
        "--controllers",
        nargs="+",
        required=True,
        metavar="[LABEL=]SPEC",
        help=f"controller specs, optionally labelled ({SPEC_HELP})",
    )
    g.add_argument(
        "--roads", nargs="+", default=["redebus", "sa-calobra"], help="the roads (bundled or files)"
    )
    g.add_argument(
        "--out", required=True, metavar="DIR", type=output_dir, help="write generalisation.csv/json/png"
    )
    g.add_argument("--json", action="store_true", help="print the rows as JSON")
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


def _table(rows: list[dict], columns: list[tuple[str, str]]) -> None:
    """Rows as an aligned table on stdout: (key, header) per column; None reads '-'."""

    def cell(v) -> str:
        return "-" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v)

    cells = [[cell(r.get(k)) for k, _ in columns] for r in rows]
    widths = [max(len(h), *(len(c[j]) for c in cells)) for j, (_, h) in enumerate(columns)]
    print("  ".join(h.rjust(w) for (_, h), w in zip(columns, widths, strict=True)))
    for c in cells:
        print("  ".join(x.rjust(w) for x, w in zip(c, widths, strict=True)))


def _ending(row: dict) -> str:
    """How a rollout's episodes ended, in words."""
    if row.get("finish_rate", 0) == 1:
        return "finished"
    crash = row.get("crash_s_m")
    where = f" at s = {crash:.0f} m" if crash is not None else ""
    return (
        f"{row.get('finish_rate', 0):.0%} finished; crashed{where}"
        if row.get("crash_rate")
        else "not finished"
    )


def _check_specs(specs) -> None:
    from baselines.controllers import check_spec

    for spec in specs:
        check_spec(spec)


def _train(args: argparse.Namespace) -> int:
    from baselines.hyperparams import algo_defaults
    from baselines.train import train
    from descent_env.env import EnvConfig

    algo_defaults(args.algo)
    env_kwargs = {"rider": _rider(args)}
    if args.mu_range:
        env_kwargs["mu_range"] = args.mu_range
    if args.procedural:
        env_kwargs["procedural"] = True
    fields = {f.name for f in dataclasses.fields(EnvConfig)} - {"road", "rider"}
    env_kwargs |= _assignments(args.env, "--env", fields)
    overrides = _assignments(args.sb3, "--sb3", None)
    eval_road = None if args.eval_road == "none" else args.eval_road
    path = train(
        args.road,
        args.algo,
        args.timesteps,
        args.seed,
        args.out,
        env_kwargs,
        eval_road,
        eval_freq_steps=args.eval_steps,
        checkpoint_freq_steps=args.checkpoint_steps,
        n_envs=args.n_envs,
        overrides=overrides,
    )
    meta = json.loads((path / "meta.json").read_text())
    if args.json:
        print(json.dumps(meta, indent=2))
    else:
        print(
            f"trained {args.algo} on {args.road} for {meta['timesteps']} steps in {meta['train_wall_s']} s "
            f"({meta['steps_per_s']} steps/s): {path / 'model.zip'}"
        )
        print(f"learning curve: {path / 'learning_curve.png'}")
    return 0


def _rollout(args: argparse.Namespace) -> int:
    from baselines.controllers import check_spec, env_for, make_controller
    from baselines.rollout import rollout, summarise

    check_spec(args.controller)
    env = env_for(args.controller, road=args.road, rider=_rider(args))
    rows = rollout(env, make_controller(args.controller, env), args.episodes, args.seed)
    out = {"road": env.road.name, "controller": args.controller, **summarise(rows), "per_episode": rows}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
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
        where = "" if r["finished"] else f" at s = {r['s_end_m']:.0f} m of {env.road.length_m:.0f} m"
        print(
            f"episode {r['episode']}: {r['time_s']:8.2f} s  {end}{where}"
            f"  (clipped {100 * r['clip_share']:.1f} %)"
        )
    mean = "no episode finished" if out["mean_time_s"] is None else f"mean time {out['mean_time_s']:.2f} s"
    print(f"{args.controller} on {env.road.name}: {mean}, finish rate {out['finish_rate']:.2f}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from baselines.compare import compare

    _check_specs(args.agents)
    result = compare(args.road, args.agents, args.episodes, args.seed, {"rider": _rider(args)}, args.out)
    if args.json:
        print(json.dumps(result, indent=2, default=str))
        return 0
    for r in result["rows"]:
        r["ended"] = _ending(r) if r["controller"] != "OCP optimum" else "optimum"
    _table(
        result["rows"],
        [
            ("controller", "controller"),
            ("time_s", "time_s"),
            ("gap_pct", "gap_%"),
            ("ended", "how it ended"),
            ("braking_share", "braking"),
            ("max_abs_ay_mps2", "max|ay|"),
        ],
    )
    return 0


def _select(args: argparse.Namespace) -> int:
    from baselines.select import procedural_task, road_task, select_checkpoint
    from baselines.train import run_meta

    roads = args.road
    if not roads and not args.procedural:
        trained = run_meta(args.run)["env_kwargs"]
        if trained.get("procedural"):
            raise ValueError(f"{args.run}: trained on procedural roads; give --road or --procedural K")
        roads = [trained["road"]]
    tasks = [road_task(args.run, r) for r in roads]
    if args.procedural:
        tasks.append(procedural_task(args.run, args.procedural))
    selection = select_checkpoint(args.run, tasks, _executor(args))
    if args.json:
        print(json.dumps(selection, indent=2, default=str))
        return 0
    for r in selection["models"]:
        r["finished_of"] = f"{r['finished']}/{r['episodes']}"
    _table(selection["models"], [("steps", "steps"), ("total_return", "return"), ("finished_of", "finished")])
    best = selection["selected"]
    actor = " (its averaged actor)" if selection["actor"] == "averaged" else ""
    kept = Path(args.run) / "selected" / "model.zip"
    print(f"selected {best['model']} ({best['steps']} steps){actor} -> {kept}")
    return 0


def _executor(args: argparse.Namespace):
    from baselines.executor import make_executor

    return make_executor(args.ray, args.processes)


def _print_rows(args: argparse.Namespace, rows: list[dict], columns: list[tuple[str, str]]) -> int:
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
    else:
        _table(rows, columns)
        print(f"tables and figure: {args.out}")
    return 0


def _study_margins(args: argparse.Namespace) -> int:
    from baselines.studies import margins_study

    if args.controller:
        _check_specs([args.controller])
    rows = margins_study(
        args.road,
        args.controller,
        args.gg_margins,
        args.lateral_margins,
        _rider(args),
        _executor(args),
        args.out,
    )
    columns = [("gg_margin_mps2", "δ m/s²"), ("lateral_margin_m", "lateral m"), ("ocp_time_s", "OCP s"),
               ("ocp_cost_s", "cost s")]  # fmt: skip
    if args.controller:
        columns += [("time_s", "controller s"), ("finish_rate", "finished")]
    return _print_rows(args, rows, columns)


def _study_robustness(args: argparse.Namespace) -> int:
    from baselines.studies import robustness_study

    controllers = _labelled(args.controllers)
    _check_specs(controllers.values())
    rows = robustness_study(
        args.road,
        controllers,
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
    return _print_rows(
        args,
        rows,
        [
            ("controller", "controller"),
            ("mu", "true μ"),
            ("time_s", "time s"),
            ("optimal_time_s", "oracle s"),
            ("time_loss_s", "loss s"),
            ("finish_rate", "finished"),
        ],
    )


def _study_generalisation(args: argparse.Namespace) -> int:
    from baselines.studies import generalisation_study

    controllers = _labelled(args.controllers)
    _check_specs(controllers.values())
    rows = generalisation_study(controllers, tuple(args.roads), _rider(args), _executor(args), args.out)
    return _print_rows(
        args,
        rows,
        [
            ("controller", "controller"),
            ("road", "road"),
            ("time_s", "time s"),
            ("optimal_time_s", "optimum s"),
            ("gap_pct", "gap %"),
            ("finish_rate", "finished"),
        ],
    )
