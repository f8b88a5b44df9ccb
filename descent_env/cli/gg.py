"""``descent gg``: the g-g envelope at one condition, ``gg build``, ``gg sensitivity``."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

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
    p.add_argument("--speed-mps", type=float, default=10.0)
    p.add_argument("--pitch-deg", type=float, default=0.0, help="+ downhill")
    p.add_argument("--bank-deg", type=float, default=0.0, help="+ left edge up")
    p.add_argument("--normal-accel-mps2", type=float, default=0.0, help="a_z: + in a sag, - over a crest")
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS))
    p.add_argument("--mu", type=float)
    p.add_argument("--power-w", type=float)
    p.add_argument("--mass-kg", type=float)
    p.add_argument("--cda-m2", type=float)
    p.add_argument("--braking", choices=BRAKING_STRATEGIES)
    p.add_argument("--margin-mps2", type=float, default=0.0, help="safety margin δ")
    p.add_argument("--directions", type=int, default=72, help="boundary points (>= 72 recommended)")
    p.add_argument("--json", action="store_true")
    p.add_argument("-o", "--output", help="FILE.png for the diagram; DIR for sensitivity")
    p.set_defaults(func=_run)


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
        env = Envelope.for_rider(rider, rebuild=True, verbose=True)
        info = {"key": env.key, "build_s": round(env.build_s, 2), "directions": len(env.beta_rad)}
        print(json.dumps({**info, "mu_grid": [float(m) for m in env.mu_grid]}))
        return 0
    if args.action == "sensitivity":
        if not args.output:
            raise ValueError("gg sensitivity: give the output folder with -o DIR")
        for path in sensitivity_figures(rider, Path(args.output), args.speed_mps):
            print(path)
        return 0
    if not (math.isfinite(args.speed_mps) and args.speed_mps > 0):
        raise ValueError(f"--speed-mps must be > 0, got {args.speed_mps}")
    if args.directions < 8:
        raise ValueError(f"--directions must be >= 8, got {args.directions}")
    env = Envelope.for_rider(rider, verbose=not args.json)
    loads = Loads.on_road(args.speed_mps, math.radians(args.pitch_deg), math.radians(args.bank_deg))
    loads = replace(loads, a_z=args.normal_accel_mps2)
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

        title = (f"v {args.speed_mps:g} m/s, pitch {args.pitch_deg:g}°, bank {args.bank_deg:g}°, "
                 f"μ {rider.mu:g}, {rider.braking}, δ {args.margin_mps2:g}")  # fmt: skip
        _, pax, pay = env.boundary(loads, max(args.directions, 360), args.margin_mps2)
        out["plot"] = str(plot_gg([("envelope", pax, pay)], args.output, title))
    if args.json:
        print(json.dumps(out))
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
    from descent_env.figures import draw_gg, pyplot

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
        path = folder / f"gg_sensitivity_{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
