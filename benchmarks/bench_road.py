"""Import + smoothing time of real roads (target: under 1 s each on 2 cores), as JSON.

    python benchmarks/bench_road.py [--repeat 5]

Each figure is the best of ``--repeat`` runs of reading the file and fitting the ribbon.
Beside it: the time numpy's ``loadtxt`` takes just to parse the same file, as a ratio.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import descent_env
from descent_env.road.bundled import DATA_DIR
from descent_env.road.files import road_from_file

TRACKS = Path(descent_env.__file__).parent / "data" / "tracks"  # bundled (LGPL-3.0: see its LICENSES.md)
TARGET_S = 1.0


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cases = {
        "arcalis (18 km OSM + SRTM3 CSV)": DATA_DIR / "arcalis_cg3_descent_osm_srtm3.csv",
        "mount_panorama (6.25 km 3D bounds)": TRACKS / "mount_panorama_bounds_3d.csv",
    }
    out = {}
    for label, path in cases.items():
        if not path.is_file():
            out[label] = {"skipped": f"{path} absent"}
            continue
        road = road_from_file(path)
        fit_s = best_of(lambda p=path: road_from_file(p), args.repeat)
        parse_s = best_of(lambda p=path: np.loadtxt(p, delimiter=",", skiprows=1), args.repeat)
        out[label] = {
            "import_and_smoothing_s": round(fit_s, 4),
            "target_s": TARGET_S,
            "meets_target": fit_s < TARGET_S,
            "numpy_loadtxt_parse_s": round(parse_s, 4),
            "ratio_to_loadtxt": round(fit_s / parse_s, 1),
            "length_m": round(road.length_m, 1),
            "n_input_points": road.smoothing.n_input,
            "n_grid_points": road.n_points,
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
