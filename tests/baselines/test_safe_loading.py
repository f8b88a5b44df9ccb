"""A downloaded agent runs no code: the loader never unpickles what a model zip holds."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import zipfile

import numpy as np
import pytest

from baselines.train import load_agent, train


class _Touch:
    """Unpickling this runs ``os.system("touch PATH")``: what a crafted agent would do."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    tiny = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    return train("redebus", "ppo", 64, 0, out / "run", eval_road=None, n_envs=1, progress_bar=False,
                 overrides=tiny)  # fmt: skip


def test_a_run_recorded_with_two_action_scales_rides_with_its_own(run, tmp_path) -> None:
    """A meta.json of before the forward scale (two scales): its forward scale is its a_x's."""
    from baselines.controllers import env_for

    old = tmp_path / "old"
    shutil.copytree(run, old)
    meta = json.loads((old / "meta.json").read_text())
    assert meta["action_scale_mps2"] == [8.0, 14.0]  # the defaults: two scales recorded
    (old / "meta.json").write_text(json.dumps(meta | {"action_scale_mps2": [6.0, 14.0]}))
    env = env_for(f"sb3:{old}", road="redebus")
    assert (env.config.ax_scale_mps2, env.config.forward_scale_mps2) == (6.0, 6.0)
    load_agent(old).check_env(env)  # accepted
    env.reset(seed=0)
    assert env.step(np.array([0.5, 0.0], dtype=np.float32))[4]["requested_ax_mps2"] == pytest.approx(3.0)


def _crafted(run, folder, marker) -> None:
    """A copy of ``run`` whose zip serialises a payload in place of its observation space."""
    shutil.copytree(run, folder)
    src, dst = run / "model.zip", folder / "model.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "data":
                doc = json.loads(data)
                payload = base64.b64encode(pickle.dumps(_Touch(str(marker)))).decode()
                doc["observation_space"] = {":type:": "<class 'object'>", ":serialized:": payload}
                data = json.dumps(doc).encode()
            zout.writestr(item, data)


def test_a_crafted_agent_zip_runs_nothing(run, tmp_path) -> None:
    from stable_baselines3 import PPO

    marker, crafted = tmp_path / "pwned", tmp_path / "crafted"
    _crafted(run, crafted, marker)
    # the file is truly malicious: SB3's own load runs its payload
    try:
        PPO.load(crafted / "model.zip", device="cpu")
    except Exception:  # noqa: BLE001 - what it does after running the payload does not matter
        pass
    assert marker.exists()
    marker.unlink()
    # ours reads the weights only, and the agent acts as the original does
    agent = load_agent(crafted)
    assert not marker.exists()
    obs = np.zeros(agent.meta["observation_dim"], dtype=np.float32)
    np.testing.assert_array_equal(agent.act(obs), load_agent(run).act(obs))


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m | {"algo": "dqn"}, "algo 'dqn' is none of"),
        (lambda m: m | {"observation_dim": "88"}, "observation_dim must be a positive integer"),
        (lambda m: m | {"sb3_kwargs": [1, 2]}, "sb3_kwargs must be an object"),
        (lambda m: [m], "not a run's meta.json"),
        (lambda m: m | {"hyperparams_version": 0}, "hyperparameter version 0"),
        (lambda m: m | {"observation_dim": 12}, "not plain tensors that fit the network"),
        (
            lambda m: m | {"sb3_kwargs": {**m["sb3_kwargs"], "device": "cuda"}},
            r"sb3_kwargs\.device: may not be set",
        ),
        (
            lambda m: m | {"sb3_kwargs": {**m["sb3_kwargs"], "n_steps": "many"}},
            r"n_steps: must be an integer",
        ),
        (
            lambda m: m | {"sb3_kwargs": {**m["sb3_kwargs"], "policy_kwargs": {"net_arch": [0]}}},
            r"meta\.json: sb3_kwargs\.policy_kwargs\.net_arch: must lie in \[1, 4096\], got 0",
        ),
        (
            lambda m: {k: v for k, v in m.items() if k != "action_scale_mps2"},
            r"meta\.json: action_scale_mps2 must be two or three positive numbers "
            r"\(a_x, a_y\[, a_x forward\]\), got None",
        ),
        (
            lambda m: m | {"action_scale_mps2": [8.0, 0.0]},
            r"action_scale_mps2 must be two or three positive numbers",
        ),
        (
            lambda m: m | {"action_scale_mps2": [8.0]},
            r"action_scale_mps2 must be two or three positive numbers",
        ),
        (
            lambda m: m | {"action_scale_mps2": [8.0, "14"]},
            r"action_scale_mps2 must be two or three positive numbers",
        ),
        (
            lambda m: m | {"action_scale_mps2": [8.0, 14.0, 1.0, 2.0]},
            r"action_scale_mps2 must be two or three positive numbers",
        ),
    ],
)
def test_a_bad_meta_is_a_clear_error(run, tmp_path, edit, match) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(run, folder)
    meta = json.loads((folder / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps(edit(meta)))
    with pytest.raises(ValueError, match=match):
        load_agent(folder)


def test_a_zip_without_weights_is_a_clear_error(run, tmp_path) -> None:
    folder = tmp_path / "empty"
    shutil.copytree(run, folder)
    with zipfile.ZipFile(folder / "model.zip", "w") as z:
        z.writestr("data", "{}")
    with pytest.raises(ValueError, match="no policy.pth inside"):
        load_agent(folder)
    (folder / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a model file"):
        load_agent(folder)
