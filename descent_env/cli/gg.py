"""``descent gg``: the g-g envelope at one condition, ``gg build``, ``gg sensitivity``."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from descent_env.cli.args import number, output_dir, output_file
from descent_env.envelope.query import Envelope
from descent_env.physics.loads import Loads
from descent_env.physics.params import BRAKING_STRATEGIES, PRESETS, RiderBike, preset


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "gg",
        help="the g-g envelope: query one condition, build the database, sensitivity figures",
        description="Without ACTION: the envelope at one condition. 'build': (re)build the database "
        "for the rider. 'sensitivity -o DIR': the thesis's chapter-4 figures.",
    )
    p.add_argument("action", nargs="?", choices=("build", "sensitivity"), help="optional action")
    p.add_argument("--speed-mps", type=number(0, 60, low_open=True), default=10.0, help="speed")
    p.add_argument("--pitch-deg", type=number(-45, 45), default=0.0, help="road pitch, + downhill")
    p.add_argument("--bank-deg", type=number(-45, 45), default=0.0, help="road bank, + left edge up")
    p.add_argument(
        "--normal-accel-mps2",
        type=number(-8, 30),
        default=0.0,
        help="a_z: + in a sag, - over a crest (below -g cos ϑ the rider would leave the road)",
    )
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS), help="the rider and bike")
    p.add_argument("--mu", type=number(0.2, 1.4), help="tyre-road friction (default: the preset's)")
    p.add_argument("--power-w", type=number(0, 3000), help="power (default: the preset's)")
    p.add_argument("--mass-kg", type=number(30, 200), help="rider and bike mass (default: the preset's)")
    p.add_argument("--cda-m2", type=number(0, 2), help="drag area C_dA (default: the preset's)")
    p.add_argument("--braking", choices=BRAKING_STRATEGIES, help="braking strategy (default: the preset's)")
    p.add_argument("--margin-mps2", type=number(0, 10), default=0.0, help="safety margin δ on the envelope")
    p.add_argument(
        "--directions",
        type=number(8, 20_000, integer=True),
        default=72,
        help="boundary points (>= 72 recommended)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("-o", "--output", help="FILE.png for the diagram; DIR for sensitivity")
    p.set_defaults(func=_run)


def env_file(rider: RiderBike) -> Path:
    """Where the rider's default database is cached."""
    from descent_env.envelope.build import N_DIRECTIONS, cache_dir, mu_grid_for, table_key

    return cache_dir() / f"gg_{table_key(rider, mu_grid_for(rider), N_DIRECTIONS)}.npz"


def rider_from_args(args: argparse.Namespace) -> RiderBike:
    rider = preset(args.preset)
    changes = {
        k: v
        for k, v in (
            ("mu", args.mu),
            ("max_power_w", args.power_w),
            ("mass_kg", args.mass_kg),
            ("cda_m2", args.cda_m2),
            ("braking", args.braking),
        )
        if v is not None
    }
    return replace(rider, **changes)


def _run(args: argparse.Namespace) -> int:
    rider = rider_from_args(args)
    if args.action == "build":
        env = Envelope.for_rider(rider, rebuild=True, verbose=not args.json)
        info = {"key": env.key, "file": str(env_file(rider)), "build_s": round(env.build_s, 2),
                "directions": len(env.beta_rad), "mu_grid": [float(m) for m in env.mu_grid]}  # fmt: skip
        if args.json:
            print(json.dumps(info))
        else:
            size = f"{len(info['mu_grid'])} μ x {info['directions']} directions"
            print(f"built the g-g database of {args.preset} in {info['build_s']} s ({size}): {info['file']}")
        return 0
    if args.action == "sensitivity":
        if not args.output:
            raise ValueError("gg sensitivity: give the output folder with -o DIR")
        folder = output_dir(args.output)
        for path in sensitivity_figures(rider, folder, args.speed_mps):
            print(path)
        return 0
    output = output_file(".png")(args.output) if args.output else None
    env = Envelope.for_rider(rider, verbose=not args.json)
    loads = Loads.on_road(args.speed_mps, math.radians(args.pitch_deg), math.radians(args.bank_deg))
    loads = replace(loads, a_z=args.normal_accel_mps2)
    if not loads.g_z + loads.a_z < 0:  # (a_z − g_z > 0: the road presses on the tyres)
        raise ValueError(f"--normal-accel-mps2 {args.normal_accel_mps2:g}: the rider would leave the road")
    room = env.margin_room_mps2(loads)
    if args.margin_mps2 >= room:
        raise ValueError(
            f"--margin-mps2 {args.margin_mps2:g}: the envelope has room for less than "
            f"{room:.2f} m/s² here (its smallest radius)"
        )
    alpha, ax, ay = env.boundary(loads, args.directions, args.margin_mps2)
    out = {
        "speed_mps": args.speed_mps,
        "pitch_deg": args.pitch_deg,
        "bank_deg": args.bank_deg,
        "normal_accel_mps2": args.normal_accel_mps2,
        "rider": rider.as_dict(),
        "margin_mps2": args.margin_mps2,
        **{k: round(v, 6) for k, v in env.limits(loads, args.margin_mps2).items()},
        "alpha_rad": np.round(alpha, 6).tolist(),
        "ax_mps2": np.round(ax, 6).tolist(),
        "ay_mps2": np.round(ay, 6).tolist(),
    }
    if args.output:
        from descent_env.figures import plot_gg

        title = (
            f"v {args.speed_mps:g} m/s, pitch {args.pitch_deg:g}°, bank {args.bank_deg:g}°, "
            f"μ {rider.mu:g}, {rider.braking}, δ {args.margin_mps2:g}"
        )
        _, pax, pay = env.boundary(loads, max(args.directions, 360), args.margin_mps2)
        out["plot"] = str(plot_gg([("envelope", pax, pay)], output, title))
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        for k in (
            "max_brake_mps2",
            "max_accel_mps2",
            "max_lateral_left_mps2",
            "max_lateral_right_mps2",
            "plot",
        ):
            if k in out:
                print(f"{k:>24}: {out[k]}")
    return 0


#: The thesis's chapter-4 study: one parameter at a time on a flat straight road.
SENSITIVITY = {
    "mass_kg": (60.0, 70.0, 80.0, 90.0),
    "wheelbase_m": (0.95, 0.99, 1.03, 1.07),
    "com_height_m": (0.9, 0.95, 1.0, 1.05),
    "front_load_share": (0.40, 0.45, 0.50, 0.55),
    "cda_m2": (0.20, 0.26, 0.32, 0.38),
    "mu": (0.5, 0.6, 0.75, 0.9),
    "pitch_deg": (-10.0, -5.0, 0.0, 5.0, 10.0),
    "bank_deg": (-10.0, -5.0, 0.0, 5.0, 10.0),
}


def sensitivity_figures(base: RiderBike, folder: Path, speed_mps: float = 10.0) -> list[Path]:
    """One figure per parameter: its values as curves, optimal braking beside front
    brake only. Shape parameters get their own (small, single-μ) tables."""
    from descent_env.figures import draw_gg, pyplot, save_figure

    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, values in SENSITIVITY.items():
        fig, axes = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
        for ax, braking in zip(axes, ("optimal", "front_only"), strict=True):
            for value in values:
                rider, pitch, bank = replace(base, braking=braking), 0.0, 0.0
                if name == "front_load_share":
                    rider = replace(rider, com_to_rear_m=value * rider.wheelbase_m)
                elif name == "wheelbase_m":
                    rider = replace(rider, wheelbase_m=value, com_to_rear_m=rider.front_load_share * value)
                elif name == "pitch_deg":
                    pitch = math.radians(value)
                elif name == "bank_deg":
                    bank = math.radians(value)
                else:
                    rider = replace(rider, **{name: value})
                env = Envelope.for_rider(rider, mu_grid=(rider.mu, rider.mu + 0.05))
                _, ax_, ay_ = env.boundary(Loads.on_road(speed_mps, pitch, bank), 144)
                draw_gg(ax, ax_, ay_, f"{name} = {value:g}")
            ax.set_title(f"{braking.replace('_', ' ')} braking, v = {speed_mps:g} m/s", fontsize=10)
            ax.legend(fontsize=8)
        paths.append(save_figure(fig, folder / f"gg_sensitivity_{name}.png"))
    return paths
