"""Bad or odd input to the env, the vector env, the OCP, the CLI: each a clear error that
names the field and the value (exit status 2 from the CLI, never a traceback), or a right
answer."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from descent_env.cli import main
from descent_env.env.scalar import DescentEnv
from descent_env.env.vector import DescentVectorEnv

NAN, INF = float("nan"), float("inf")

ENV_CASES = [
    (dict(slow_reference_mps=0), r"EnvConfig.slow_reference_mps: must lie in \[0.1, 100\], got 0"),
    (dict(slow_reference_mps=-2), "EnvConfig.slow_reference_mps: must lie in"),
    (dict(lateral_margin_m=-5), "EnvConfig.lateral_margin_m: must lie in"),
    (dict(lateral_margin_m=4), "lateral margins 2 x 4.0 m are wider than the road"),
    (dict(preview_m=[NAN]), "EnvConfig.preview_m: must be a finite number, got nan"),
    (dict(preview_m=[-10.0]), "EnvConfig.preview_m: must lie in"),
    (dict(preview_m=[]), "EnvConfig.preview_m: must be a non-empty tuple"),
    (dict(preview_m=[0.0, 5000.0]), "longer than the road"),
    (dict(ax_scale_mps2=NAN), "EnvConfig.ax_scale_mps2: must be a finite number, got nan"),
    (dict(ax_scale_mps2=-8), r"EnvConfig.ax_scale_mps2: must lie in \(0, 100\], got -8"),
    (dict(ay_scale_mps2=0), "EnvConfig.ay_scale_mps2: must lie in"),
    (dict(ax_forward_scale_mps2=NAN), "EnvConfig.ax_forward_scale_mps2: must be a finite number, got nan"),
    (dict(ax_forward_scale_mps2=0), r"EnvConfig.ax_forward_scale_mps2: must lie in \(0, 100\], got 0"),
    (dict(ax_forward_scale_mps2=1e6), "EnvConfig.ax_forward_scale_mps2: must lie in"),
    (dict(heading_scale_rad=INF), "EnvConfig.heading_scale_rad: must be a finite number, got inf"),
    (dict(heading_scale_rad=0), "EnvConfig.heading_scale_rad: must lie in"),
    (dict(gg_margin_mps2=-5), "EnvConfig.gg_margin_mps2: must lie in"),
    (dict(gg_margin_mps2=NAN), "EnvConfig.gg_margin_mps2: must be a finite number"),
    (dict(gg_margin_mps2=9.5), "gg_margin_mps2 9.5 leaves nothing of the envelope"),
    (dict(ds_m=0), "EnvConfig.ds_m: must lie in"),
    (dict(ds_m=1e9), "EnvConfig.ds_m: must lie in"),
    (dict(substeps=0), "EnvConfig.substeps: must lie in"),
    (dict(substeps=1.5), "EnvConfig.substeps: must be an integer"),
    (dict(v0_mps=-1), "EnvConfig.v0_mps: must lie in"),
    (dict(v0_mps=0.5), r"EnvConfig.v0_mps: must exceed stall_mps \(1.0\)"),
    (dict(n0_m=NAN), "EnvConfig.n0_m: must be a finite number"),
    (dict(n0_m=3.5), "n0_m 3.5 lies off the road at the start"),
    (dict(max_steps=0), "EnvConfig.max_steps: must lie in"),
    (dict(mu_range=(0.9, 0.5)), "EnvConfig.mu_range: low must not exceed high"),
    (dict(mu_range=(0.1, 0.5)), "EnvConfig.mu_range: must lie in"),
    (dict(mu_range=(0.5,)), "EnvConfig.mu_range: must be a .low, high. pair"),
    (dict(mass_range_kg=(NAN, 90)), "EnvConfig.mass_range_kg: must be a finite number"),
    (dict(preview_noise=-1), "EnvConfig.preview_noise: must lie in"),
    (dict(procedural=True, procedural_grade=(0.0, 2.0)), "EnvConfig.procedural_grade: must lie in"),
    (dict(procedural=True, procedural_radius_m=(0.0, 10.0)), "EnvConfig.procedural_radius_m: must lie in"),
    (dict(survey_noise_m=INF), "EnvConfig.survey_noise_m: must be a finite number"),
    (dict(survey_share=float("nan")), "EnvConfig.survey_share: must be a finite number"),
    (dict(survey_share=1.5), "EnvConfig.survey_share: must lie in"),
    (dict(survey_share=-0.1), "EnvConfig.survey_share: must lie in"),
    (dict(survey_share=0.5), "EnvConfig.survey_share: 0.5 is the share of procedural roads"),
    (dict(procedural=True, survey_share=0.5), "it needs procedural=True and survey_noise_m > 0"),
    (dict(residual_line_scale=-1), "EnvConfig.residual_line_scale: must lie in"),
    (dict(residual_line_margin_mps2=float("nan")), "EnvConfig.residual_line_margin_mps2: must"),
    (dict(residual_line_margin_mps2=-0.1), "EnvConfig.residual_line_margin_mps2: must lie in"),
    (dict(random_start="yes"), "EnvConfig.random_start: must be True or False"),
    (dict(road=""), "EnvConfig.road: must be a road's name or file"),
    (dict(road_pool=("",)), "EnvConfig.road_pool: must be a tuple of road names"),
]


@pytest.mark.parametrize(("kwargs", "match"), ENV_CASES, ids=[str(c[0]) for c in ENV_CASES])
def test_env_config(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DescentEnv(**kwargs)


def test_a_list_from_json_is_the_tuple_it_stands_for() -> None:
    env = DescentEnv(mu_range=[0.6, 0.8], preview_m=[0, 20])
    assert env.config.mu_range == (0.6, 0.8) and env.config.preview_m == (0, 20)
    hash(env.config)


def test_stepping_an_ended_episode_needs_a_reset() -> None:
    env = DescentEnv(road="redebus")
    with pytest.raises(gym.error.ResetNeeded, match="no episode has begun"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    for _ in range(500):  # full left: off the road within a few steps
        _, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0]))
        if terminated or truncated:
            break
    assert info["crashed"]
    s, t = env.s_m, env.state[3]
    with pytest.raises(gym.error.ResetNeeded, match=r"the episode ended \(crashed at s = "):
        env.step(np.zeros(2))
    assert (env.s_m, env.state[3]) == (s, t)  # the rider did not move on, nothing paid again
    env.reset(seed=0)
    env.step(np.zeros(2))


def test_a_wrong_sized_action_is_refused() -> None:
    env = DescentEnv(road="redebus")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"must hold 2 numbers \(a_x, a_y\), got shape \(3,\)"):
        env.step(np.zeros(3))


@pytest.fixture(scope="module")
def venv():
    return DescentVectorEnv(num_envs=4, road="redebus")


def test_vector_actions_of_the_wrong_shape_are_refused(venv) -> None:
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 2\), .* got \(2, 4\)"):
        venv.step(np.zeros((2, 4)))  # (reshaped, riders would get each other's actions)
    with pytest.raises(ValueError, match="got \\(8,\\)"):
        venv.step(np.zeros(8))


def test_vector_nan_names_the_rider(venv) -> None:
    venv.reset(seed=0)
    a = np.zeros((4, 2))
    a[2, 1] = NAN
    with pytest.raises(ValueError, match=r"rider 2's action must be finite, got \[0.0, nan\]"):
        venv.step(a)


@pytest.mark.parametrize("seed", [[1, 2], [1, 2, 3, 4, 5], [0, 1, -2, 3], [0.5, 1, 2, 3], "7"])
def test_vector_seeds_are_checked_and_later_resets_work(venv, seed) -> None:
    with pytest.raises(ValueError, match="seed must be an int >= 0 or 4 of them"):
        venv.reset(seed=seed)
    obs, _ = venv.reset(seed=[3, 4, 5, 6])
    again, _ = venv.reset(seed=[3, 4, 5, 6])
    np.testing.assert_array_equal(obs, again)


# ---------------------------------------------------------------------- the CLI
CLI_CASES = [
    (["gg", "--pitch-deg", "90"], "--pitch-deg"),
    (["gg", "--pitch-deg", "180"], "--pitch-deg"),
    (["gg", "--pitch-deg", "nan"], "--pitch-deg"),
    (["gg", "--bank-deg", "80"], "--bank-deg"),
    (["gg", "--bank-deg", "-90"], "--bank-deg"),
    (["gg", "--normal-accel-mps2", "-20"], "--normal-accel-mps2"),
    (["gg", "--normal-accel-mps2", "nan"], "--normal-accel-mps2"),
    (["gg", "--margin-mps2", "50"], "--margin-mps2"),
    (["gg", "--margin-mps2", "nan"], "--margin-mps2"),
    (["gg", "--margin-mps2", "-1"], "--margin-mps2"),
    (["gg", "--directions", "1e8"], "--directions"),
    (["gg", "sensitivity"], "give the output folder with -o DIR"),
    (["gg", "sensitivity", "-o", "pyproject.toml"], "pyproject.toml: exists and is not a folder"),
    (["solve", "redebus", "--out", "x.csv"], "x.csv"),
    (["road", "nope-road"], "nope-road"),
    (["solve", "l218-like", "--v0-mps", "0.1"], "v0_mps: must be at least v_min_mps"),
    (["solve", "l218-like", "--v0-mps", "1e-6"], "v0_mps: must be at least v_min_mps"),
    (["solve", "l218-like", "--gg-margin-mps2", "50"], "--gg-margin-mps2"),
    (["solve", "l218-like", "--gg-margin-mps2", "8"], "leaves nothing of the envelope"),
    (["solve", "l218-like", "--spacing-m", "inf"], "--spacing-m"),
    (["solve", "l218-like", "--spacing-m", "1e6"], "--spacing-m"),
    (["solve", "l218-like", "--spacing-m", "1e-9"], "spacing_m: must lie in [0.05, 50], got 1e-09"),
    (["solve", "l218-like", "--nodes", "1e8"], "--nodes"),
    (["solve", "l218-like", "--s-start-m", "1700", "--s-end-m", "1600"], "must be below s_end_m"),
    (["rollout", "redebus", "--controller", "line:nan"], "line's g-g margin must be a number"),
    (["rollout", "redebus", "--controller", "line:-1"], "line's g-g margin must be a number"),
    (["rollout", "redebus", "--controller", "nope"], "unknown controller 'nope'"),
    (["rollout", "redebus", "--controller", "ocp:missing.npz"], "missing.npz: no such solution file"),
    (["rollout", "redebus", "--controller", "sb3:runs/nope"], "runs/nope"),
]


@pytest.mark.parametrize(("argv", "match"), CLI_CASES, ids=[" ".join(c[0]) for c in CLI_CASES])
def test_cli(argv: list[str], match: str, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err, err
    assert "Traceback" not in err


def test_a_solution_of_another_road_is_not_replayed(tmp_path, capsys) -> None:
    assert (
        main(["solve", "redebus", "--spacing-m", "2", "--out", str(tmp_path / "redebus.npz"), "--json"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["converged"] and math.isfinite(summary["time_s"])
    argv = ["rollout", "l218-like", "--controller", f"ocp:{tmp_path / 'redebus.npz'}"]
    assert main(argv) == 2
    assert "a solution for road 'redebus'" in capsys.readouterr().err
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04junk")
    assert main(["rollout", "redebus", "--controller", f"ocp:{tmp_path / 'junk.npz'}"]) == 2
    assert "junk.npz: not a descent Solution file" in capsys.readouterr().err


def test_count() -> None:
    assert len(ENV_CASES) + len(CLI_CASES) >= 60
