"""TD3's averaged actor evaluated in the actor's place: the EvalCallback rides and saves the
target actor's weights, and training is the same run with or without it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from stable_baselines3 import TD3

from baselines.target_actor import riding_target_actor
from baselines.train import load_agent, named_road_kwargs, train
from descent_env.env import DescentEnv

TINY = {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32, "tau": 0.2,  # τ: a target apart
        "policy_kwargs": {"net_arch": [32, 32]}}  # fmt: skip


def _run(tmp_path, name: str, on: bool):
    return train("redebus", "td3", 400, 1, tmp_path / name, eval_road="redebus", eval_freq_steps=200,
                 checkpoint_freq_steps=200, eval_episodes=1, n_envs=2, progress_bar=False,
                 overrides=TINY | ({"eval_target_actor": True} if on else {}), optimum=False)  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("target")
    return _run(tmp, "off", False), _run(tmp, "on", True)


def _weights(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def _equal(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def _return(model: TD3, env_kwargs: dict) -> float:
    """A deterministic ride of ``model`` on the eval road from its start: its total reward."""
    env = DescentEnv(**named_road_kwargs(env_kwargs, "redebus") | {"qss_shaping": False})
    obs, _ = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        total, done = total + reward, terminated or truncated
    return total


def test_evaluating_the_target_actor_leaves_the_training_as_it_was(runs) -> None:
    off, on = (TD3.load(run / "model.zip", device="cpu").policy for run in runs)
    assert _equal(_weights(off), _weights(on))  # the final models, bit for bit
    assert not _equal(_weights(on.actor), _weights(on.actor_target))  # an actor apart from its target
    for steps in (200, 400):
        saved = [
            TD3.load(run / "checkpoints" / f"model_{steps}_steps.zip", device="cpu").policy for run in runs
        ]
        assert _equal(_weights(saved[0]), _weights(saved[1]))


def test_the_evaluations_ride_the_target_actor_and_the_best_model_holds_it(runs) -> None:
    off, on = runs
    env_kwargs = json.loads((on / "meta.json").read_text())["env_kwargs"]
    assert json.loads((on / "meta.json").read_text())["sb3_kwargs"]["eval_target_actor"] is True
    rides = {}
    for run, ride_target in ((off, False), (on, True)):
        evals = np.load(run / "eval" / "evaluations.npz")
        assert list(evals["timesteps"]) == [200, 400]
        for steps, result in zip(evals["timesteps"], evals["results"][:, 0], strict=True):
            model = TD3.load(run / "checkpoints" / f"model_{steps}_steps.zip", device="cpu")
            if ride_target:  # the reference: the checkpoint's target weights loaded into its actor
                model.policy.actor.load_state_dict(model.policy.actor_target.state_dict())
            assert _return(model, env_kwargs) == pytest.approx(result, abs=1e-9)
            rides[ride_target, int(steps)] = result
    assert any(rides[False, s] != rides[True, s] for s in (200, 400))  # the two actors ride apart
    evals = np.load(on / "eval" / "evaluations.npz")
    at = int(evals["timesteps"][int(np.argmax(evals["results"][:, 0]))])  # the first best (SB3's `>`)
    checkpoint = TD3.load(on / "checkpoints" / f"model_{at}_steps.zip", device="cpu").policy
    assert not _equal(_weights(checkpoint.actor), _weights(checkpoint.actor_target))
    best = load_agent(on / "best" / "best_model.zip").model.policy
    assert _equal(_weights(best.actor), _weights(checkpoint.actor_target))
    assert _equal(_weights(best.actor_target), _weights(checkpoint.actor))


def test_select_rides_the_averaged_actor_of_a_run_that_evaluated_it(runs, capsys) -> None:
    from baselines.executor import LocalExecutor
    from baselines.select import road_task, select_checkpoint
    from descent_env.cli import main

    env_kwargs = json.loads((runs[1] / "meta.json").read_text())["env_kwargs"]
    returns = []
    for run, averaged in zip(runs, (False, True), strict=True):
        selection = select_checkpoint(run, [road_task(run, "redebus")], LocalExecutor(1))  # in this process
        returns.append([r["total_return"] for r in selection["models"]])
        assert selection["actor"] == ("averaged" if averaged else "saved")
        assert [p.name for p in run.iterdir() if p.name.startswith(".")] == []  # no copies left
        for row in selection["models"]:  # the reference: SB3's load, the target copied in by hand
            model = TD3.load(row["model"], device="cpu")
            if averaged:
                model.policy.actor.load_state_dict(model.policy.actor_target.state_dict())
            assert _return(model, env_kwargs) == pytest.approx(row["total_return"], abs=1e-9)
        chosen = TD3.load(selection["selected"]["model"], device="cpu").policy
        kept = load_agent(run / "selected" / "model.zip").model.policy
        assert _equal(_weights(kept.actor), _weights(chosen.actor_target if averaged else chosen.actor))
    assert returns[0] != returns[1]  # the same training, the two actors ride apart
    assert main(["select", str(runs[1]), "--road", "redebus"]) == 0
    assert "(its averaged actor) ->" in capsys.readouterr().out


def test_riding_the_target_actor_swaps_back_on_an_error(runs) -> None:
    model = TD3.load(runs[1] / "model.zip", device="cpu")
    actor, target = _weights(model.actor), _weights(model.actor_target)
    with pytest.raises(RuntimeError, match="inside"), riding_target_actor(model):
        assert _equal(_weights(model.actor), target) and _equal(_weights(model.actor_target), actor)
        raise RuntimeError("inside")
    assert _equal(_weights(model.actor), actor) and _equal(_weights(model.actor_target), target)


def test_the_option_is_td3s_and_needs_an_eval_road(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['eval_target_actor'\]"):
        train("redebus", "sac", 300, 0, tmp_path / "sac", eval_road="redebus", progress_bar=False,
              overrides={"eval_target_actor": True})  # fmt: skip
    with pytest.raises(ValueError, match=r"sb3\.eval_target_actor: must be true or false, got 1"):
        train(
            "redebus", "td3", 300, 0, tmp_path / "td3", progress_bar=False, overrides={"eval_target_actor": 1}
        )
    with pytest.raises(
        ValueError, match=r"sb3\.eval_target_actor: evaluates on the eval road, and there is none"
    ):
        train("redebus", "td3", 300, 0, tmp_path / "td3", eval_road=None, progress_bar=False,
              overrides={"eval_target_actor": True})  # fmt: skip
    assert not list(tmp_path.iterdir())  # nothing written
    with pytest.raises(ValueError, match="SAC: has no target actor"):
        from stable_baselines3 import SAC

        with riding_target_actor(SAC("MlpPolicy", "Pendulum-v1", device="cpu")):
            pass


def test_bad_values_from_the_command_line_and_a_sweep_row_are_refused(tmp_path, capsys) -> None:
    from baselines.sweep import load_sweep
    from descent_env.cli import main

    base = ["train", "redebus", "--algo", "td3", "--timesteps", "10", "--out", str(tmp_path / "run")]
    assert main([*base, "--sb3", "eval_target_actor=yes"]) == 2
    assert "eval_target_actor: must be true or false, got 'yes'" in capsys.readouterr().err
    assert main([*base, "--sb3", "eval_target_actor=true", "--eval-road", "none"]) == 2
    assert "eval_target_actor: evaluates on the eval road, and there is none" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    row = 'split = "train"\nseeds = [0]\n[rows.t]\nalgo = "{}"\nroad = "l218-like"\ntimesteps = 1000\n{}'
    sweep = tmp_path / "s.toml"
    sweep.write_text(row.format("td3", "sb3 = { eval_target_actor = true }\n"))
    assert dict(load_sweep(sweep).rows[0].sb3) == {"eval_target_actor": True}
    for algo, extra, message in (
        ("sac", "sb3 = { eval_target_actor = true }\n", r"rows\.t\.sb3: unknown field\(s\)"),
        ("td3", 'sb3 = { eval_target_actor = true }\nmodel = "final"\n',
         r"rows\.t\.sb3\.eval_target_actor: chooses the best model, and model = 'final'"),
    ):  # fmt: skip
        sweep.write_text(row.format(algo, extra))
        with pytest.raises(ValueError, match=message):
            load_sweep(sweep)
