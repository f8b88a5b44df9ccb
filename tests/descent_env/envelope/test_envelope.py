"""The g-g database against the NLP; clip, usage, margin; numpy = CasADi; file errors."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from descent_env.envelope.build import cache_dir, table_key
from descent_env.envelope.query import Envelope, EnvelopeFileError, table_digest
from descent_env.envelope.verify import compare_with_nlp, random_loads
from descent_env.physics.loads import Loads
from descent_env.physics.params import BRAKING_STRATEGIES, RiderBike


@pytest.mark.parametrize("braking", BRAKING_STRATEGIES)
def test_database_matches_the_nlp(envelopes, braking: str) -> None:
    report = compare_with_nlp(envelopes[braking], n_conditions=60, seed=7)
    assert report["n_disagree"] == 0  # both find the ray feasible, or both a miss
    assert report["n_compared_from_origin"] >= 40
    assert report["max_rel_error_from_origin"] <= 1e-3
    assert report["max_rel_error_from_center"] <= 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("braking", BRAKING_STRATEGIES)
def test_database_matches_the_nlp_2000(envelopes, braking: str) -> None:
    report = compare_with_nlp(envelopes[braking], n_conditions=2000, seed=11)
    assert report["n_disagree"] == 0
    assert report["max_rel_error_from_origin"] <= 1e-3
    assert report["max_rel_error_from_center"] <= 1e-3


def test_front_only_is_never_larger(envelopes) -> None:
    opt, front = envelopes["optimal"], envelopes["front_only"]
    beta = np.linspace(-np.pi, np.pi, 2001)
    for mu in (0.4, 0.75, 1.1):
        r_opt, r_front = opt.rho(beta, mu), front.rho(beta, mu)
        # at the table's nodes never larger (to solver precision); between nodes the two
        # splines round their different kinks differently, within the 1e-3 accuracy
        assert (front.rho_tau <= opt.rho_tau + 1e-9).all()
        assert (r_front <= r_opt * (1 + 1e-3)).all()
        # braking and turning (between pure braking and pure lateral): strictly smaller
        turning_brake = (np.abs(beta + np.pi / 2) > 0.3) & (np.abs(beta + np.pi / 2) < 1.2)
        assert (r_front[turning_brake] < r_opt[turning_brake] - 1e-3).any()
    # and in acceleration space at real conditions
    rng = np.random.default_rng(2)
    for _ in range(20):
        loads, _ = random_loads(rng)
        a = rng.uniform(-10, 10, (200, 2))
        assert (front.usage(a[:, 0], a[:, 1], loads) >= opt.usage(a[:, 0], a[:, 1], loads) * (1 - 1e-3)).all()


def test_clip_is_identity_inside_and_lands_on_the_edge(envelopes) -> None:
    env = envelopes["optimal"]
    rng = np.random.default_rng(5)
    loads = Loads.on_road(12.0, 0.08, -0.05)
    ax, ay = rng.uniform(-12, 12, 4000), rng.uniform(-12, 12, 4000)
    cx, cy, clipped = env.clip(ax, ay, loads)
    inside = env.usage(ax, ay, loads) <= 1
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(cx[inside], ax[inside])
    np.testing.assert_array_equal(cy[inside], ay[inside])
    np.testing.assert_array_equal(clipped, ~inside)
    np.testing.assert_allclose(env.usage(cx[~inside], cy[~inside], loads), 1.0, atol=1e-9)


def test_clip_is_continuous(envelopes) -> None:
    env = envelopes["equal_engagement"]
    loads = Loads(v_mps=9.0)
    t = np.linspace(0, 2 * np.pi, 20001)
    ax, ay = 9 * np.sin(t) - 1, 11 * np.cos(t)  # a loop through and around the envelope
    cx, cy, _ = env.clip(ax, ay, loads)
    step_in = np.hypot(np.diff(ax), np.diff(ay)).max()
    step_out = np.hypot(np.diff(cx), np.diff(cy)).max()
    assert step_out < 5 * step_in


def test_clip_rejects_nan(envelopes) -> None:
    with pytest.raises(ValueError, match="NaN"):
        envelopes["optimal"].clip(np.nan, 0.0, Loads(v_mps=5.0))
    for v in (np.nan, 0.0, -3.0):
        with pytest.raises(ValueError, match="v_mps must be > 0"):
            envelopes["optimal"].usage(0.0, 0.0, Loads(v_mps=np.array([5.0, v])))


def test_margin_shrinks_all_but_the_power_limit(envelopes) -> None:
    env = envelopes["optimal"]
    loads = Loads(v_mps=10.0)
    plain, safe = env.limits(loads), env.limits(loads, margin_mps2=1.2)
    assert safe["max_brake_mps2"] == pytest.approx(plain["max_brake_mps2"] - 1.2, rel=1e-6)
    assert safe["max_accel_mps2"] == pytest.approx(plain["max_accel_mps2"], rel=1e-9)  # power limited
    for side in ("left", "right"):
        assert plain[f"max_lateral_{side}_mps2"] - 1.3 < safe[f"max_lateral_{side}_mps2"]
        assert safe[f"max_lateral_{side}_mps2"] < plain[f"max_lateral_{side}_mps2"] - 1.0


def test_coasting_power_zero_keeps_the_origin_on_the_edge(envelopes) -> None:
    env = envelopes["optimal"].with_rider(RiderBike(max_power_w=0.0))
    # at walking pace drag is nil: a = 0 is (just) feasible, nothing forward is
    lim = env.limits(Loads(v_mps=0.5))
    assert lim["max_accel_mps2"] == pytest.approx(-RiderBike().drag_n(0.5) / 80.0, abs=1e-9)
    # at 20 m/s the rider cannot hold speed: the best is the drag deceleration
    lim = env.limits(Loads(v_mps=20.0))
    assert lim["max_accel_mps2"] == pytest.approx(-RiderBike().drag_n(20.0) / 80.0, rel=1e-6)
    alpha, ax, ay = env.boundary(Loads(v_mps=20.0), 72)
    assert np.isfinite(ax).all() and ax.max() <= lim["max_accel_mps2"] + 1e-9


def test_casadi_constraint_equals_numpy(envelopes) -> None:
    env = envelopes["optimal"]
    a = ca.SX.sym("a", 2)
    ld = ca.SX.sym("l", 5)
    loads_sym = Loads(ld[0], ld[1], ld[2], ld[3], ld[4])
    g_shape, g_power = env.casadi_constraints(a[0], a[1], loads_sym, margin_mps2=0.5)
    f = ca.Function("g", [a, ld], [g_shape, g_power, ca.jacobian(ca.vertcat(g_shape, g_power), a)])
    rng = np.random.default_rng(9)
    for _ in range(300):
        loads, _ = random_loads(rng)
        ax, ay = rng.uniform(-10, 10, 2)
        gs, gp, jac = f([ax, ay], [loads.v_mps, loads.g_x, loads.g_y, loads.g_z, loads.a_z])
        tx, ty, nu, pi = env.tau(ax, ay, loads)
        dx, dy = tx - env.center_tau[0], ty - env.center_tau[1]
        rho = env.rho(np.arctan2(dx, dy)) - 0.5 / nu
        assert float(gs) == pytest.approx((dx**2 + dy**2) / rho**2 - 1, rel=1e-10, abs=1e-12)
        assert float(gp) == pytest.approx(tx - pi, rel=1e-12, abs=1e-12)
        assert np.isfinite(np.array(jac)).all()
        # the same feasibility verdict as the numpy usage
        assert (float(gs) <= 0 and float(gp) <= 0) == bool(env.usage(ax, ay, loads, 0.5) <= 1)


def test_casadi_constraint_has_no_nan_at_zero_or_the_center(envelopes) -> None:
    env = envelopes["optimal"].with_rider(RiderBike(max_power_w=0.0))
    a = ca.SX.sym("a", 2)
    loads = Loads(v_mps=8.0)
    g_shape, g_power = env.casadi_constraints(a[0], a[1], loads)
    f = ca.Function("g", [a], [ca.vertcat(g_shape, g_power), ca.jacobian(ca.vertcat(g_shape, g_power), a)])
    tx0, ty0, nu, _ = env.tau(0.0, 0.0, loads)
    center = env._accel(*env.center_tau, loads, nu)
    for point in ([0.0, 0.0], [float(center[0]), float(center[1])]):
        value, jac = f(point)
        assert np.isfinite(np.array(value)).all() and np.isfinite(np.array(jac)).all()
    # C¹: the gradient changes little across a small step anywhere on a grid
    for ax in np.linspace(-6, 1, 8):
        for ay in np.linspace(-7, 7, 8):
            j1 = np.array(f([ax, ay])[1])
            j2 = np.array(f([ax + 1e-6, ay + 1e-6])[1])
            assert np.abs(j1 - j2).max() < 1e-3


def test_wrong_file_and_version(tmp_path, envelopes) -> None:
    env = envelopes["optimal"]
    centers = np.tile(env.center_tau, (len(env.mu_grid), 1))
    table = {
        "version": np.array(2), "shape_params": np.array('{"braking": "front_only"}'), "key": np.array("x"),
        "mu_grid": env.mu_grid, "beta_rad": env.beta_rad, "center_tau": centers, "rho_tau": env.rho_tau,
    }  # fmt: skip
    table["sha256"] = np.array(table_digest(table))
    path = tmp_path / "other.npz"
    np.savez(path, **table)
    with pytest.raises(EnvelopeFileError, match="other.npz: shape_params: built for other parameters"):
        Envelope.load(path, RiderBike())
    np.savez(path, **{**table, "version": np.array(99)})
    with pytest.raises(EnvelopeFileError, match="version: 99"):
        Envelope.load(path, RiderBike())
    (tmp_path / "junk.npz").write_text("junk")
    with pytest.raises(EnvelopeFileError, match="junk.npz: file"):
        Envelope.load(tmp_path / "junk.npz", RiderBike())
    with pytest.raises(ValueError, match="mu must lie"):
        env.usage(0.0, 0.0, Loads(v_mps=5.0), mu=2.0)


def test_cache_is_keyed_by_shape_parameters(envelopes) -> None:
    again = Envelope.for_rider(
        RiderBike(mass_kg=70.0, cda_m2=0.2, max_power_w=300.0)
    )  # same shape: cache hit
    assert again.key == envelopes["optimal"].key
    assert again.rider.mass_kg == 70.0


def test_non_converged_table_point_is_an_error(monkeypatch) -> None:
    import descent_env.envelope.build as gt

    monkeypatch.setattr(gt, "MAX_ITER", 2)
    with pytest.raises(RuntimeError, match="did not converge"):
        gt.solve_shape(RiderBike(), 0.75, np.linspace(-math.pi, math.pi, 16, endpoint=False), (-0.1, 0.0))


def test_rounded_envelope_is_never_larger(envelopes) -> None:
    env = envelopes["front_only"]
    rounded = env.rounded(2.0)
    beta = np.linspace(-np.pi, np.pi, 20001)
    for mu in (0.5, 0.75, 1.2):
        exact, soft = env.rho(beta, mu), rounded.rho(beta, mu)
        assert (soft <= exact + 1e-9).all()
        assert np.median((exact - soft) / exact) < 5e-3  # a slight, conservative shrink
        assert (exact - soft).max() > 1e-3
    assert env.rounded(0.0) is env


SMALL = {"mu_grid": (0.6, 0.75, 1.0), "n_directions": 36}  # a table built in a fraction of a second


def test_a_damaged_cache_table_is_rebuilt_saying_so(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("DESCENT_CACHE", str(tmp_path))
    rider = RiderBike(mu=0.75)
    good = Envelope.for_rider(rider, **SMALL)
    path = cache_dir() / f"gg_{table_key(rider, SMALL['mu_grid'], SMALL['n_directions'])}.npz"
    with np.load(path) as data:
        table = {k: data[k] for k in data.files}
    np.savez(path, **{**table, "rho_tau": 3 * table["rho_tau"]})  # tampered: a grip three times the truth
    with pytest.raises(EnvelopeFileError, match="sha256: the table's content does not match"):
        Envelope.load(path, rider)
    for damage in (lambda: np.savez(path, **{**table, "rho_tau": 3 * table["rho_tau"]}),
                   lambda: path.write_bytes(path.read_bytes()[:200]),  # truncated
                   lambda: path.write_bytes(b"")):  # fmt: skip
        damage()
        with pytest.warns(UserWarning, match="rebuilding it"):
            again = Envelope.for_rider(rider, **SMALL)
        np.testing.assert_array_equal(again.rho_tau, good.rho_tau)
    assert not [p for p in path.parent.iterdir() if ".tmp" in p.name]


def test_an_unwritable_cache_still_answers(monkeypatch, tmp_path) -> None:
    (tmp_path / "file").write_text("")  # a cache "folder" below a file: no one can write there, root neither
    monkeypatch.setenv("DESCENT_CACHE", str(tmp_path / "file" / "cache"))
    with pytest.warns(UserWarning, match="cannot cache the g-g table"):
        env = Envelope.for_rider(RiderBike(mu=0.75), **SMALL)
    assert env.limits(Loads(v_mps=10.0))["max_brake_mps2"] > 5


def test_table_is_built_without_fork_beside_a_running_ray(monkeypatch) -> None:
    """A forked pool hung after a local Ray ran in the process: the build stays in it."""
    import multiprocessing
    import sys
    from types import SimpleNamespace

    import descent_env.envelope.build as gt

    def no_fork(*args, **kwargs):
        raise AssertionError("forked beside a running Ray")

    monkeypatch.setitem(sys.modules, "ray", SimpleNamespace(is_initialized=lambda: True))
    monkeypatch.setattr(multiprocessing, "get_context", no_fork)
    table = gt.build_table(RiderBike(), mu_grid=(0.75,), n_directions=2 * gt._CHUNK, processes=2)
    assert table["rho_tau"].shape == (1, 2 * gt._CHUNK)
    assert np.isfinite(table["rho_tau"]).all()


_BUILD_AT_ONCE = f"""
import pathlib, sys, time
from descent_env.envelope.query import Envelope
from descent_env.physics.params import RiderBike
pathlib.Path(sys.argv[2]).touch()
while not pathlib.Path(sys.argv[1]).exists():
    time.sleep(0.002)
table = Envelope.for_rider(RiderBike(mu=0.75), verbose=True, **{SMALL!r})
print("table", table.rho_tau.tobytes().hex())
"""


def test_processes_that_ask_for_one_missing_table_at_once_build_it_once(tmp_path) -> None:
    """Two processes released together on an empty cache (a sweep's runs, the test workers):
    one builds the table, the other waits for it and reads it, and both get the same table."""
    import os
    import subprocess
    import sys
    import time

    env = {**os.environ, "DESCENT_CACHE": str(tmp_path / "cache")}
    go = tmp_path / "go"
    argv = [sys.executable, "-c", _BUILD_AT_ONCE, str(go)]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    procs = [subprocess.Popen([*argv, str(tmp_path / f"ready{i}")], env=env, **pipes) for i in range(2)]
    while not all((tmp_path / f"ready{i}").exists() for i in range(2)):
        assert all(p.poll() is None for p in procs), [p.communicate() for p in procs]
        time.sleep(0.01)
    go.touch()
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert sum(out.count("building the g-g database") for out, _ in outs) == 1, outs
    assert len({out.split("table ")[-1] for out, _ in outs}) == 1  # the built one and the one read
    tables = list((tmp_path / "cache" / "gg").glob("gg_*.npz"))
    assert len(tables) == 1
    assert not [p for p in tables[0].parent.iterdir() if ".tmp" in p.name]
