"""Training smoke tests with tiny budgets: the files, a reload that acts the same, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from baselines.controllers import make_controller
from baselines.train import load_agent, train
from descent_env.env import DescentEnv


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    return train(
        "redebus",
        "ppo",
        512,
        3,
        out,
        eval_road="redebus",
        eval_freq_steps=256,
        checkpoint_freq_steps=256,
        eval_episodes=1,
        n_envs=2,
        progress_bar=False,
        overrides={"n_steps": 128, "batch_size": 64, "n_epochs": 2},
    )


def test_a_run_writes_its_files_and_reloads_to_the_same_actions(ppo_run) -> None:
    from stable_baselines3 import PPO

    meta = json.loads((ppo_run / "meta.json").read_text())
    assert meta["algo"] == "ppo" and meta["timesteps"] == 512 and meta["observation_dim"] == 88
    assert (ppo_run / "progress.csv").stat().st_size > 0
    evals = np.load(ppo_run / "eval" / "evaluations.npz")
    assert len(evals["timesteps"]) >= 1 and (evals["results"] < 0).all()  # returns are minus times
    assert list((ppo_run / "checkpoints").glob("model_*_steps.zip"))
    agent = load_agent(ppo_run)
    raw = PPO.load(ppo_run / "model.zip", device="cpu")
    env = DescentEnv(road="redebus")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        a = agent.act(obs)
        np.testing.assert_array_equal(a, raw.predict(obs, deterministic=True)[0])
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train(tmp_path, algo) -> None:
    path = train(
        "redebus",
        algo,
        300,
        0,
        tmp_path,
        eval_road=None,
        n_envs=2,
        progress_bar=False,
        overrides={"learning_starts": 100, "buffer_size": 1000, "batch_size": 32},
    )
    agent = load_agent(path)
    assert agent.meta["algo"] == algo
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in agent.model.policy.modules())  # SB3's own


@pytest.fixture
def built(monkeypatch) -> list:
    """Every model ``train`` and ``load_agent`` build, in order (a spy on ``algo_class``)."""
    import baselines.train as train_module

    models, real = [], train_module.algo_class

    def spy(name):
        def build(*args, **kwargs):
            models.append(real(name)(*args, **kwargs))
            return models[-1]

        return build

    monkeypatch.setattr(train_module, "algo_class", spy)
    return models


def test_clipped_targets_bound_the_target_critics_alone_and_reload(tmp_path, built) -> None:
    overrides = {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32, "clip_q_target": True}
    path = train("redebus", "td3", 300, 0, tmp_path, eval_road=None, n_envs=2, progress_bar=False,
                 overrides=overrides)  # fmt: skip
    assert built[0].critic_target.q_max == 0.0 and built[0].critic.q_max is None  # as it trained
    policy = load_agent(path).model.policy
    obs = torch.randn(64, policy.observation_space.shape[0])
    actions = torch.rand(64, 2) * 2 - 1
    with torch.no_grad():
        for critic in (policy.critic, policy.critic_target):
            for q_net in critic.q_networks:
                q_net[-1].bias += 50.0  # every raw value above 0
        raw = [q_net(torch.cat([obs, actions], dim=1)) for q_net in policy.critic_target.q_networks]
        assert all((q > 0).all() for q in raw)
        for q in policy.critic_target(obs, actions):  # the targets' critics: at most 0
            assert torch.equal(q, torch.zeros_like(q))
        for q, q_raw in zip(policy.critic(obs, actions), policy.critic.q_networks, strict=True):
            assert torch.equal(q, q_raw(torch.cat([obs, actions], dim=1)))  # the critics: unclipped
    assert load_agent(path).meta["sb3_kwargs"]["clip_q_target"] is True
    meta = json.loads((path / "meta.json").read_text())
    meta["env_kwargs"]["qss_shaping"] = True  # a meta.json that says it trained on shaped rewards
    (path / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"meta\.json: sb3_kwargs\.clip_q_target: clips the targets at 0"):
        load_agent(path)


def test_a_fixed_reward_scale_divides_every_reward_by_it_through_the_run(tmp_path, built) -> None:
    overrides = {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32, "reward_scale_s": 0.4,
                 "clip_reward": 3.0}  # fmt: skip
    path = train("redebus", "td3", 300, 0, tmp_path, eval_road=None, n_envs=2, progress_bar=False,
                 overrides=overrides)  # fmt: skip
    model = built[0]
    buffer, vec = model.replay_buffer, model.get_vec_normalize_env()
    raw = buffer.rewards[: buffer.pos].ravel()  # the env's rewards, seconds (SB3 stores them unscaled)
    assert len(raw) == 300 and (raw < 0).all() and (raw < -1.2).any()  # a crash's, beyond the clip's 1.2 s
    inside = raw > -1.2
    assert inside.sum() > 100  # riding steps, scaled and not clipped
    expected = np.clip(raw.astype(np.float64) / 0.4, -3.0, 3.0)  # float32 rewards: float32's precision
    np.testing.assert_allclose(vec.normalize_reward(raw), expected, rtol=1e-6)
    assert json.loads((path / "meta.json").read_text())["sb3_kwargs"]["reward_scale_s"] == 0.4
    load_agent(path)  # the option is the training env's alone


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_layer_normalised_critics_train_and_reload_with_their_trained_norms(tmp_path, algo) -> None:
    overrides = {"learning_starts": 100, "buffer_size": 1000, "batch_size": 32, "critic_layer_norm": True}
    overrides["policy_kwargs"] = {"net_arch": [32, 16], "n_critics": 3}
    path = train("redebus", algo, 300, 0, tmp_path, eval_road=None, n_envs=2, progress_bar=False,
                 overrides=overrides)  # fmt: skip
    agent = load_agent(path)  # (exact_match: every saved tensor has its place, and every place a tensor)
    assert agent.meta["sb3_kwargs"]["critic_layer_norm"] is True
    policy = agent.model.policy
    for critic in (policy.critic, policy.critic_target):
        assert len(critic.q_networks) == 3
        for q_net in critic.q_networks:  # Linear → LayerNorm → ReLU per hidden layer, a Linear out
            kinds = [type(m).__name__ for m in q_net]
            assert kinds == ["Linear", "LayerNorm", "ReLU"] * 2 + ["Linear"]
            assert [m.normalized_shape for m in q_net if isinstance(m, torch.nn.LayerNorm)] == [(32,), (16,)]
    trained = [m.weight for m in policy.critic.modules() if isinstance(m, torch.nn.LayerNorm)]
    assert all(not torch.equal(w, torch.ones_like(w)) for w in trained)  # the norms' gains learned, loaded
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in policy.actor.modules())  # the actor is SB3's
    # the critic normalises: Q is unchanged by any affine map of a hidden layer's input that
    # LayerNorm removes (a scaling and shift of the first layer's outputs)
    q_net = policy.critic.q_networks[0]
    x = torch.randn(5, q_net[0].in_features)
    with torch.no_grad():
        h = q_net[0](x)
        np.testing.assert_allclose(
            q_net[1:](3.0 * h + 2.0).numpy(), q_net[1:](h).numpy(), rtol=1e-4, atol=1e-5
        )


def test_bad_models_and_algorithms(ppo_run, tmp_path) -> None:
    other_layout = DescentEnv(road="redebus", preview_m=(0.0, 50.0))
    with pytest.raises(ValueError, match="trained on observations of 88 values"):
        make_controller(f"sb3:{ppo_run}", other_layout)
    # the same size, other values: a finer heading scale, the preview points moved, or the
    # actions read as corrections to the line planner
    moved = tuple(range(5, 156, 10))
    layouts = ({"heading_scale_rad": 0.1}, {"preview_m": moved}, {"residual_line_scale": 0.25})
    for layout in layouts:
        with pytest.raises(ValueError, match=f"trained with {next(iter(layout))} = "):
            make_controller(f"sb3:{ppo_run}", DescentEnv(road="redebus", **layout))
    with pytest.raises(FileNotFoundError, match="no such model file"):
        load_agent(tmp_path / "missing.zip")
    (tmp_path / "model.zip").write_bytes((ppo_run / "model.zip").read_bytes())
    with pytest.raises(FileNotFoundError, match="meta.json"):
        load_agent(tmp_path)
    with pytest.raises(ValueError, match="unknown algorithm 'a2c'"):
        train("redebus", "a2c", 10, 0, tmp_path / "x")
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("bogus", other_layout)


def test_a_run_refused_while_it_sets_up_leaves_no_temporary_folder(tmp_path) -> None:
    with pytest.raises(ValueError, match="after_eval needs a held-out evaluation"):
        train("redebus", "ppo", 64, 0, tmp_path / "run", eval_road=None, after_eval=lambda *_: True,
              n_envs=1, progress_bar=False)  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_a_run_removes_the_training_folder_a_killed_run_of_its_name_left(tmp_path, dead_pid) -> None:
    killed = tmp_path / f".run.training-{dead_pid}.abc"  # SIGKILL: no cleanup ran
    killed.mkdir()
    with pytest.raises(ValueError, match="after_eval needs a held-out evaluation"):
        train("redebus", "ppo", 64, 0, tmp_path / "run", eval_road=None, after_eval=lambda *_: True,
              n_envs=1, progress_bar=False)  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_train_cli_rejects_an_unknown_algorithm(tmp_path, capsys) -> None:
    from descent_env.cli import main

    assert main(["train", "redebus", "--algo", "dqn", "--timesteps", "10", "--out", str(tmp_path)]) == 2
    assert "invalid choice: 'dqn'" in capsys.readouterr().err
    bad = [
        "train",
        "redebus",
        "--algo",
        "ppo",
        "--timesteps",
        "10",
        "--out",
        str(tmp_path),
        "--env",
        "preview=3",
    ]
    assert main(bad) == 2
    assert "--env 'preview': not an EnvConfig field" in capsys.readouterr().err


def test_train_cli_passes_env_fields_and_sb3_arguments(tmp_path) -> None:
    from descent_env.cli import main

    args = ["train", "redebus", "--algo", "ppo", "--timesteps", "128", "--out", str(tmp_path),
            "--n-envs", "2", "--eval-road", "none", "--env", "speed_preview=true",
            "--env", "preview_m=[0, 20]", "--sb3", "learning_rate=lin_1e-4", "--sb3", "n_steps=64",
            "--sb3", "batch_size=64"]  # fmt: skip
    assert main(args) == 0
    agent = load_agent(tmp_path)
    assert agent.meta["env_kwargs"]["speed_preview"] is True and agent.meta["env_kwargs"]["preview_m"] == [
        0,
        20,
    ]
    assert agent.meta["observation_dim"] == 8 + 6 * 2 and agent.meta["sb3_kwargs"]["n_steps"] == 64
    assert agent.model.lr_schedule(1.0) == pytest.approx(1e-4)


def test_an_agent_with_its_own_preview_rides_through_the_studies(tmp_path) -> None:
    from baselines.controllers import env_for
    from baselines.studies import rollout_task

    preview = (0.0, 5.0, 20.0, 60.0)
    tiny = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "learning_rate": "lin_3e-4"}
    layout = {"preview_m": preview, "speed_preview": True, "heading_scale_rad": 0.1, "ay_scale_mps2": 10.0,
              "ax_forward_scale_mps2": 1.5, "envelope_action": True}  # fmt: skip
    path = train("redebus", "ppo", 256, 0, tmp_path, env_kwargs=layout, eval_road=None,
                 n_envs=2, progress_bar=False, overrides=tiny)  # fmt: skip
    env = env_for(f"sb3:{path}", road="redebus")
    assert (
        env.config.preview_m == preview and env.config.speed_preview and env.config.heading_scale_rad == 0.1
    )
    assert (env.config.ax_scale_mps2, env.config.ay_scale_mps2) == (8.0, 10.0)  # its actions' meaning
    assert env.config.ax_forward_scale_mps2 == 1.5
    agent = load_agent(path)
    assert agent.meta["action_scale_mps2"] == [8.0, 10.0, 1.5]
    with pytest.raises(ValueError, match=r"actions mean \[8\.0, 10\.0, 1\.5\] m/s²"):
        symmetric = {k: v for k, v in layout.items() if k != "ax_forward_scale_mps2"}
        agent.check_env(env_for("heuristic", road="redebus", **symmetric))
    assert env.config.envelope_action
    assert env.observation_space.shape == (8 + 6 * len(preview),)
    agent = load_agent(path)  # the schedule as given, in the meta and in the model
    assert agent.meta["sb3_kwargs"]["learning_rate"] == "lin_3e-4"
    assert agent.model.lr_schedule(0.5) == pytest.approx(1.5e-4)
    # the same task, as the agent observes it: the study's rollout equals a direct one
    row = rollout_task({"env_kwargs": {"road": "redebus"}, "controller": f"sb3:{path}"})
    obs = env.reset(seed=0)[0]
    total = 0.0
    for _ in range(1000):
        obs, reward, term, trunc, _ = env.step(agent.act(obs))
        total += reward
        if term or trunc:
            break
    assert row["mean_return"] == pytest.approx(total, rel=1e-12)


def test_linear_schedules_in_the_rl_zoo_notation() -> None:
    from baselines.train import schedule

    lr = schedule("lin_3e-4", "learning_rate")
    # SB3's progress_remaining runs from 1 (start) to 0 (end)
    assert lr(1.0) == pytest.approx(3e-4) and lr(0.25) == pytest.approx(7.5e-5) and lr(0.0) == 0.0
    assert schedule(1e-3) == 1e-3
    with pytest.raises(ValueError, match="learning_rate 'cos_3e-4'"):
        schedule("cos_3e-4", "learning_rate")


def test_training_on_a_pool_with_named_roads_evaluates_on_a_held_out_road(tmp_path) -> None:
    tiny = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    pool = {"procedural": True, "procedural_pool": 2, "procedural_length_m": 400.0, "road_pool": ("redebus",)}
    path = train("l218-like", "ppo", 256, 0, tmp_path, env_kwargs=pool, eval_road="l218-like",
                 eval_freq_steps=128, eval_episodes=1, n_envs=2, progress_bar=False,
                 overrides=tiny)  # fmt: skip
    evaluations = np.load(path / "eval" / "evaluations.npz")
    # the held-out env is built without the pool (its named roads stay in training) and ran
    assert evaluations["results"].size >= 1 and np.all(evaluations["results"] < 0)
    assert load_agent(path).meta["env_kwargs"]["road_pool"] == ["redebus"]


def test_held_out_procedural_evaluations_ride_the_same_fresh_roads_none_of_the_pool(tmp_path) -> None:
    """eval_road "procedural": every evaluation rides the same fresh roads, none of the
    training pool's (a pool's roads are seeds 0…K−1 of the distribution: before, the
    held-out env kept the pool and each evaluation drew other training roads), and runs
    of other seeds ride the same ones (a search's trials are compared on them)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Roads(BaseCallback):  # the eval env's road after each evaluation, the next to ride
        def __init__(self) -> None:
            super().__init__()
            self.seen: list[str] = []

        def _on_step(self) -> bool:
            self.seen.append(self.parent.eval_env.get_attr("road")[0].name)
            return True

    tiny = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    pool = {"procedural": True, "procedural_pool": 3, "procedural_length_m": 300.0}
    seen = []
    for seed in (0, 1):
        roads = Roads()
        path = train("l218-like", "ppo", 384, seed, tmp_path / f"s{seed}", env_kwargs=pool,
                     eval_road="procedural", eval_freq_steps=128, eval_episodes=2, n_envs=2,
                     progress_bar=False, overrides=tiny, after_eval=roads)  # fmt: skip
        assert np.load(path / "eval" / "evaluations.npz")["results"].shape == (3, 2)
        assert len(roads.seen) == 3 and len(set(roads.seen)) == 1  # the same sequence each time
        seen.append(roads.seen[0])
    pool_roads = {f"procedural-{k}" for k in range(3)}
    assert seen[0] == seen[1] and seen[0].startswith("procedural-") and seen[0] not in pool_roads


def test_a_run_trained_on_shaped_rewards_is_evaluated_on_the_plain_ones(tmp_path) -> None:
    """``qss_shaping`` is the training's: the held-out evaluation's return is minus the
    time (and penalty) of the ride, as the checkpoint saved with it rides an unshaped env."""
    from baselines.controllers import env_for

    path = train("redebus", "ppo", 256, 0, tmp_path, env_kwargs={"qss_shaping": True}, eval_road="redebus",
                 eval_freq_steps=256, checkpoint_freq_steps=256, eval_episodes=1, n_envs=2,
                 progress_bar=False, overrides={"n_steps": 128, "batch_size": 64, "n_epochs": 1})  # fmt: skip
    evaluated = float(np.load(path / "eval" / "evaluations.npz")["results"][0, 0])
    checkpoint = path / "checkpoints" / "model_256_steps.zip"
    env = env_for(f"sb3:{checkpoint}", road="redebus")
    assert not env.config.qss_shaping
    policy, (obs, _), total = make_controller(f"sb3:{checkpoint}", env), env.reset(seed=0), 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        if terminated or truncated:
            break
    assert info["reward_shaping"] == 0.0 and evaluated == pytest.approx(total, rel=1e-6)


def test_a_run_trained_through_surveys_on_a_share_of_its_pool_is_evaluated_on_a_named_road(tmp_path) -> None:
    """``survey_share`` is a procedural pool's: the held-out road and a checkpoint choice's
    road task are ridden through their own survey (a run of the board's
    residual-ppo-m05-surveys row could not be trained again: its held-out env was refused)."""
    from baselines.select import road_task
    from baselines.train import env_kwargs_from_json

    tiny = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}
    pool = {"procedural": True, "procedural_pool": 2, "procedural_length_m": 400.0, "survey_noise_m": 2.0,
            "survey_share": 0.5}  # fmt: skip
    path = train("l218-like", "ppo", 128, 0, tmp_path, env_kwargs=pool, eval_road="redebus",
                 eval_freq_steps=128, eval_episodes=1, n_envs=2, progress_bar=False,
                 overrides=tiny)  # fmt: skip
    assert np.load(path / "eval" / "evaluations.npz")["results"].size >= 1
    env = DescentEnv(**env_kwargs_from_json(road_task(path, "redebus")["env_kwargs"]))
    assert env.config.survey_noise_m == 2.0 and env.map_road is not env.road  # the road's own survey


def test_numpy_numbers_in_a_runs_options_are_written_as_json_numbers(tmp_path) -> None:
    env = {"stall_mps": np.float32(0.5), "mu_range": np.array([0.6, 0.8]), "survey_noise_m": np.array(0.0)}
    sb3 = {"n_steps": np.int64(128), "batch_size": 64, "gamma": np.float32(0.99), "n_epochs": 1}
    path = train("redebus", "ppo", 256, 0, tmp_path, env_kwargs=env, eval_road=None, n_envs=2,
                 progress_bar=False, overrides=sb3, optimum=False)  # fmt: skip
    meta = json.loads((path / "meta.json").read_text())
    assert meta["env_kwargs"]["stall_mps"] == 0.5 and meta["env_kwargs"]["mu_range"] == [0.6, 0.8]
    assert meta["env_kwargs"]["survey_noise_m"] == 0.0
    assert meta["sb3_kwargs"]["n_steps"] == 128 and abs(meta["sb3_kwargs"]["gamma"] - 0.99) < 1e-7
    assert load_agent(path).meta == meta
