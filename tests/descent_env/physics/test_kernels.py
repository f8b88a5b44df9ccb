"""The compiled kernels against the same formulas evaluated by numpy."""

from __future__ import annotations

import numpy as np

from descent_env.env import EnvConfig, advance, road_args
from descent_env.physics import dynamics as dyn
from descent_env.physics import kernels
from descent_env.physics.loads import Loads
from descent_env.physics.params import RiderBike
from descent_env.road.bundled import load_road


def test_compiled_state_equations_equal_numpy() -> None:
    """Plumbing: the compiled cores and numpy evaluate the same source alike."""
    rng = np.random.default_rng(0)
    n, chi, v, ax, ay, oz, ox, oy, dox, doz = (rng.uniform(lo, hi, 50) for lo, hi in
                                     ((-3, 3), (-1, 1), (2, 30), (-8, 4), (-9, 9), (-0.1, 0.1), (-0.01, 0.01),
                                      (-0.01, 0.01), (-1e-3, 1e-3), (-1e-3, 1e-3)))  # fmt: skip
    ref = np.array(dyn.state_derivatives(n, chi, v, ax, ay, ox, oz))
    got = []
    for k in range(50):
        rho, ce, se = kernels._contact(n[k], ox[k], oz[k])
        c, sn = np.cos(chi[k]), np.sin(chi[k])
        got.append(kernels._derivatives(c, sn, v[k], ax[k], ay[k], ox[k], oz[k], rho, ce, se))
    np.testing.assert_allclose(np.array(got).T, ref, rtol=1e-13)
    ref_az = dyn.normal_acceleration(v, chi, n, ox, oy, oz, dox, doz)
    rho = [kernels._contact(n[k], ox[k], oz[k])[0] for k in range(50)]
    got_az = [kernels._normal_acceleration(n[k], np.cos(chi[k]), np.sin(chi[k]), v[k], ox[k], oy[k], oz[k],
                                           dox[k], doz[k], rho[k]) for k in range(50)]  # fmt: skip
    np.testing.assert_allclose(got_az, ref_az, rtol=1e-12, atol=1e-15)


def test_compiled_road_loads_equal_the_numpy_road() -> None:
    road = load_road("redebus")  # a real road: pitch, bank and all three curvatures vary
    table, geom = road_args(road)
    s = np.linspace(0.0, road.length_m, 97)
    n, chi, v = 0.3 * np.sin(s), 0.2 * np.cos(s), 8.0 + s / 50
    ref = Loads.at(road, s, n, chi, v)
    got = np.array([kernels._loads(s[k], n[k], chi[k], v[k], table, geom) for k in range(len(s))]).T
    np.testing.assert_allclose(got, np.array([ref.g_x, ref.g_y, ref.g_z, ref.a_z]), rtol=1e-12, atol=1e-12)


def test_step_applies_the_envelopes_clip(envelopes) -> None:
    # the step's applied acceleration is Envelope.clip of its request under the same loads
    road = load_road("l218-like")
    env = envelopes["optimal"].with_rider(RiderBike())
    cfg = EnvConfig()
    rng = np.random.default_rng(1)
    s = rng.uniform(0, road.length_m - 5, 64)
    y = np.column_stack(
        [rng.uniform(-2, 2, 64), rng.uniform(-0.3, 0.3, 64), rng.uniform(3, 25, 64), np.zeros(64)]
    )
    a = rng.uniform(-1, 1, (64, 2))
    out = advance(road, env, cfg, s, y, a, None)
    loads = Loads.at(road, s, y[:, 0], y[:, 1], y[:, 2])
    ax, ay, clipped = env.clip(a[:, 0] * cfg.ax_scale_mps2, a[:, 1] * cfg.ay_scale_mps2, loads)
    np.testing.assert_allclose(out["applied_mps2"], np.column_stack([ax, ay]), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out["clipped"], clipped)
    assert clipped.any() and not clipped.all()


def test_an_edit_of_the_shared_physics_recompiles_the_kernels(tmp_path) -> None:
    """numba's own cache checks a kernel only against its own file; ours is keyed by every
    source the kernels compile: an edited copy of dynamics.py gives the new result."""
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import descent_env

    pkg = tmp_path / "src" / "descent_env"
    shutil.copytree(Path(descent_env.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    import numba

    # -S: no site hooks, so the copy is imported and not the installed package
    path = os.pathsep.join([str(tmp_path / "src"), str(Path(numba.__file__).parents[1])])
    env = {**os.environ, "PYTHONPATH": path, "DESCENT_CACHE": str(tmp_path / "cache"),
           "DESCENT_KERNEL_CACHE": ""}  # fmt: skip
    probe = "\n".join(
        [
            "import descent_env.physics.kernels as k, descent_env.physics.kernel_cache as c",
            "print(k.__file__, c.source_key(), k._derivatives(1.0, 0, 10.0, 2.0, 0, 0, 0, 1.0, 1.0, 0))",
        ]
    )  # (cos χ, sin χ, v, a_x, a_y, Ω_x, Ω_z, ρ, cos ε, sin ε)

    def run() -> list[str]:  # (from tmp_path: the checkout's own folder is not on the path)
        out = subprocess.run([sys.executable, "-S", "-c", probe], env=env, cwd=tmp_path, capture_output=True,
                             text=True, check=True)  # fmt: skip
        return out.stdout.split()

    first = run()
    assert first[0].startswith(str(pkg)) and first[-1] == "0.1)"  # dt/ds = 1 / ṡ = 1 / 10 m/s
    assert run() == first  # read back from the cache
    assert any((tmp_path / "cache" / "numba" / first[1]).rglob("*.nbi"))
    source = (pkg / "physics" / "dynamics.py").read_text()
    assert "ax / sd, 1 / sd" in source
    (pkg / "physics" / "dynamics.py").write_text(source.replace("ax / sd, 1 / sd", "ax / sd, 2 / sd"))
    second = run()
    assert second[1] != first[1] and second[-1] == "0.2)"
