"""The examples run unchanged with their clients, a few thousand steps each."""

from __future__ import annotations

import importlib.util
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _main(name: str):
    return runpy.run_path(str(EXAMPLES / name))["main"]


def test_cleanrl_style_ppo() -> None:
    argv = ["--total-timesteps", "1024", "--num-steps", "256", "--num-envs", "2",
            "--env-id", "descent_env/Descent-redebus-v0", "--update-epochs", "2"]  # fmt: skip
    out = _main("cleanrl_ppo.py")(argv)
    assert out["episodes"] >= 1 and all(r < 0 for r in out["last_returns"])  # returns are minus times


def test_sb3_make_vec_env_vecnormalize_evalcallback() -> None:
    out = _main("sb3_vecnormalize.py")(["--timesteps", "2048", "--n-envs", "2", "--eval-freq", "1024",
                                        "--env-id", "descent_env/Descent-redebus-v0"])  # fmt: skip
    assert out["timesteps"] >= 2048 and out["best_mean_reward"] < 0


@pytest.mark.skipif(
    importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 is not installed (pip install rl_zoo3)"
)
def test_rl_zoo_trains_with_the_shipped_conf(tmp_path) -> None:
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "descent_env/Bench-l218-like-v1",
           "--gym-packages", "descent_env", "--conf-file", str(EXAMPLES / "rlzoo" / "descent.yml"),
           "-n", "4096", "--log-folder", str(tmp_path), "--eval-freq", "-1"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
