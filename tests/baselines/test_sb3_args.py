"""The SB3 arguments a run may set: every name is SB3's (or descent's own seven), every bad
value is refused by field and value where it enters — train, descent train, a sweep file,
a run's meta.json — before anything is built."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest

from baselines.hyperparams import ALGOS, algo_defaults
from baselines.sb3_args import ARGUMENTS, POLICY_ARGUMENTS, POLICY_CLASSES, REFUSED, check_sb3_kwargs
from baselines.train import algo_class

#: baselines.train's, not SB3's
OURS = {
    "normalize_reward",
    "clip_reward",
    "reward_scale_s",
    "action_noise_std",
    "action_noise_beta",
    "critic_layer_norm",
    "clip_q_target",
    "eval_target_actor",
}


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_every_checked_name_is_an_argument_of_sb3_or_of_descent(algo) -> None:
    model = algo_class(algo)
    assert set(ARGUMENTS[algo]) - OURS <= set(inspect.signature(model.__init__).parameters)
    policy = model.policy_aliases["MlpPolicy"]
    assert set(POLICY_ARGUMENTS[algo]) <= set(inspect.signature(policy.__init__).parameters)
    assert set(POLICY_CLASSES) <= set(inspect.signature(policy.__init__).parameters)


def test_every_refused_name_is_an_argument_of_sb3() -> None:
    names = set().union(*(inspect.signature(algo_class(a).__init__).parameters for a in ALGOS))
    assert set(REFUSED) <= names


def test_the_defaults_and_the_sweep_files_rows_pass() -> None:
    from baselines.sweep import load_sweep

    for algo in ALGOS:
        check_sb3_kwargs(algo, algo_defaults(algo)["kwargs"], "defaults")

    for path in sorted(Path(__file__).parents[2].glob("sweeps/*.toml")):
        load_sweep(path)  # each row's sb3 table checked on reading


@pytest.mark.parametrize(
    ("algo", "kwargs", "message"),
    [
        ("sac", {"gamma": 2.0}, r"s\.gamma: must lie in \(0, 1\], got 2.0"),
        ("sac", {"gamma": float("nan")}, r"s\.gamma: must be a finite number, got nan"),
        ("ppo", {"gae_lambda": -0.1}, r"s\.gae_lambda: must lie in \[0, 1\], got -0.1"),
        ("sac", {"tau": 0.0}, r"s\.tau: must lie in \(0, 1\], got 0.0"),
        ("sac", {"batch_size": 0}, r"s\.batch_size: must lie in \[1, 1e\+06\], got 0"),
        ("sac", {"batch_size": 64.0}, r"s\.batch_size: must be an integer, got 64.0"),
        ("sac", {"batch_size": True}, r"s\.batch_size: must be an integer, got True"),
        ("td3", {"buffer_size": 10**9}, r"s\.buffer_size: must lie in \[1, 5e\+06\], got 1000000000"),
        ("td3", {"learning_starts": -1}, r"s\.learning_starts: must lie in"),
        ("td3", {"train_freq": 0}, r"s\.train_freq: must lie in \[1, 1e\+06\], got 0"),
        (
            "td3",
            {"train_freq": [4, "episode"]},
            r"s\.train_freq: give the number of steps between updates \(an integer\), got \[4, 'episode'\]",
        ),
        ("td3", {"gradient_steps": 0}, r"s\.gradient_steps: must lie in \[1, 10000\], got 0"),
        ("td3", {"policy_delay": 0}, r"s\.policy_delay: must lie in"),
        ("td3", {"critic_layer_norm": 1}, r"s\.critic_layer_norm: must be true or false, got 1"),
        ("ppo", {"critic_layer_norm": True}, r"s: unknown field\(s\) \['critic_layer_norm'\]"),
        ("td3", {"clip_q_target": "yes"}, r"s\.clip_q_target: must be true or false, got 'yes'"),
        ("sac", {"clip_q_target": True}, r"s: unknown field\(s\) \['clip_q_target'\]"),  # soft Q
        ("td3", {"target_policy_noise": -0.2}, r"s\.target_policy_noise: must lie in"),
        ("sac", {"learning_rate": -1e-3}, r"s\.learning_rate: must lie in \(0, 1\], got -0.001"),
        ("sac", {"learning_rate": "lin_0"}, r"s\.learning_rate: must lie in \(0, 1\], got 0.0"),
        (
            "ppo",
            {"learning_rate": "cos_3e-4"},
            r"s\.learning_rate 'cos_3e-4': give a number or 'lin_<start>'",
        ),
        ("ppo", {"clip_range": 0.0}, r"s\.clip_range: must lie in \(0, 10\], got 0.0"),
        ("ppo", {"n_steps": 0}, r"s\.n_steps: must lie in"),
        ("ppo", {"n_epochs": 2.5}, r"s\.n_epochs: must be an integer, got 2.5"),
        ("ppo", {"ent_coef": "auto"}, r"s\.ent_coef: must be a finite number, got 'auto'"),
        ("ppo", {"max_grad_norm": 0.0}, r"s\.max_grad_norm: must lie in \(0, 1e\+06\]"),
        ("sac", {"ent_coef": -0.1}, r"s\.ent_coef: must lie in \[0, 1000\], got -0.1"),
        (
            "sac",
            {"ent_coef": "auto_-1"},
            r"s\.ent_coef: must be a number in \[0, 1000\], 'auto' or 'auto_<start>'",
        ),
        (
            "sac",
            {"ent_coef": "autox"},
            r"s\.ent_coef: must be a number in \[0, 1000\], 'auto' or 'auto_<start>'",
        ),
        ("sac", {"target_entropy": "x"}, r"s\.target_entropy: must be a finite number, got 'x'"),
        ("sac", {"use_sde": 1}, r"s\.use_sde: must be true or false, got 1"),
        ("sac", {"normalize_reward": "yes"}, r"s\.normalize_reward: must be true or false, got 'yes'"),
        ("td3", {"clip_reward": 0.5}, r"s\.clip_reward: must lie in \[1, 1e\+06\], got 0.5"),
        ("td3", {"clip_reward": -10}, r"s\.clip_reward: must lie in \[1, 1e\+06\], got -10"),
        ("td3", {"clip_reward": 1e7}, r"s\.clip_reward: must lie in \[1, 1e\+06\], got 10000000.0"),
        ("sac", {"clip_reward": float("inf")}, r"s\.clip_reward: must be a finite number, got inf"),
        ("sac", {"clip_reward": float("nan")}, r"s\.clip_reward: must be a finite number, got nan"),
        ("ppo", {"clip_reward": "10"}, r"s\.clip_reward: must be a finite number, got '10'"),
        (
            "sac",
            {"clip_reward": 100.0, "normalize_reward": False},
            r"s\.clip_reward: acts on the normalised rewards; normalize_reward is false",
        ),
        (
            "td3",
            {"reward_scale_s": 15.0, "normalize_reward": False},
            r"s\.reward_scale_s: acts on the normalised rewards; normalize_reward is false",
        ),
        (
            "sac",
            {"reward_scale_s": 0.05},
            r"s\.reward_scale_s: 0\.05 s times clip_reward 10\.0 is below 1 s: a riding step's reward",
        ),
        (
            "td3",
            {"reward_scale_s": 0.5, "clip_reward": 1.5},
            r"s\.reward_scale_s: 0\.5 s times clip_reward 1\.5",
        ),
        ("td3", {"reward_scale_s": 0.0}, r"s\.reward_scale_s: must lie in \[0.001, 1e\+06\], got 0.0"),
        ("sac", {"reward_scale_s": -15}, r"s\.reward_scale_s: must lie in \[0.001, 1e\+06\], got -15"),
        ("ppo", {"reward_scale_s": float("nan")}, r"s\.reward_scale_s: must be a finite number, got nan"),
        ("ppo", {"reward_scale_s": float("inf")}, r"s\.reward_scale_s: must be a finite number, got inf"),
        ("td3", {"reward_scale_s": [15.0]}, r"s\.reward_scale_s: must be a finite number, got \[15.0\]"),
        ("sac", {"action_noise_std": 0.0}, r"s\.action_noise_std: must lie in \(0, 2\], got 0.0"),
        ("ppo", {"action_noise_std": 0.1}, r"s\.action_noise_std: is for SAC and TD3"),
        ("ppo", {"action_noise_beta": 1.0}, r"s\.action_noise_beta: is for TD3"),
        ("sac", {"action_noise_std": 0.2, "action_noise_beta": 1.0}, r"s\.action_noise_beta: is for TD3"),
        ("td3", {"action_noise_beta": 1.0}, r"s\.action_noise_beta: colours a constant noise; .*got None"),
        (
            "td3",
            {"action_noise_std": "lin_0.2", "action_noise_beta": 1.0},
            r"s\.action_noise_beta: .*'lin_0.2'",
        ),
        (
            "td3",
            {"action_noise_std": 0.2, "action_noise_beta": 2.5},
            r"s\.action_noise_beta: must lie in \[0, 2\]",
        ),
        (
            "td3",
            {"action_noise_std": 0.2, "action_noise_beta": -1},
            r"s\.action_noise_beta: must lie in \[0, 2\]",
        ),
        (
            "td3",
            {"action_noise_std": 0.2, "action_noise_beta": float("nan")},
            r"s\.action_noise_beta: must be a finite",
        ),
        (
            "td3",
            {"action_noise_std": 0.2, "action_noise_beta": "pink"},
            r"s\.action_noise_beta: must be a finite",
        ),
        (
            "td3",
            {"action_noise_std": 0.2, "action_noise_beta": float("inf")},
            r"s\.action_noise_beta: must be a finite",
        ),
        (
            "td3",
            {"action_noise_std": 0.2, "action_noise_beta": True},
            r"s\.action_noise_beta: must be a finite",
        ),
        ("td3", {"ent_coef": 0.1}, r"s: unknown field\(s\) \['ent_coef'\]"),
        ("sac", {"seed": 3}, r"s\.seed: may not be set \(the run's seed"),
        ("sac", {"device": "cuda"}, r"s\.device: may not be set"),
        ("sac", {"action_noise": 0.1}, r"s\.action_noise: may not be set \(give action_noise_std"),
        ("sac", {"policy_kwargs": [64]}, r"s\.policy_kwargs: must be a table, got \[64\]"),
        (
            "sac",
            {"policy_kwargs": {"n_critics": 0}},
            r"s\.policy_kwargs\.n_critics: must lie in \[1, 32\], got 0",
        ),
        ("td3", {"policy_kwargs": {"n_critics": 2.0}}, r"s\.policy_kwargs\.n_critics: must be an integer"),
        ("ppo", {"policy_kwargs": {"n_critics": 2}}, r"s\.policy_kwargs: unknown field\(s\) \['n_critics'\]"),
        (
            "sac",
            {"policy_kwargs": {"net_arch": [64, 0]}},
            r"s\.policy_kwargs\.net_arch: must lie in \[1, 4096\]",
        ),
        (
            "sac",
            {"policy_kwargs": {"net_arch": 64}},
            r"s\.policy_kwargs\.net_arch: must be a list of at most 16",
        ),
        ("sac", {"policy_kwargs": {"net_arch": [8] * 17}}, r"s\.policy_kwargs\.net_arch: must be a list"),
        (
            "sac",
            {"policy_kwargs": {"net_arch": {"pi": [64], "vf": [64]}}},
            r"net_arch: unknown field\(s\) \['vf'\]",
        ),
        (
            "ppo",
            {"policy_kwargs": {"net_arch": {"pi": [64], "vf": [-1]}}},
            r"s\.policy_kwargs\.net_arch\.vf: must lie",
        ),
        (
            "ppo",
            {"policy_kwargs": {"log_std_init": float("inf")}},
            r"log_std_init: must be a finite number, got inf",
        ),
        (
            "ppo",
            {"policy_kwargs": {"features_extractor_class": "x"}},
            r"features_extractor_class: may not be set \(a class",
        ),
        ("ppo", {"batch_size": 1}, r"s\.batch_size: must lie in \[2, 1e\+06\], got 1"),
        ("sac", {"ent_coef": "auto_0_5"}, r"s\.ent_coef: must be a number in"),
        ("sac", {"ent_coef": "auto_1e300"}, r"s\.ent_coef: must be a number in"),
        ("sac", {"gradient_steps": -1.0}, r"s\.gradient_steps: must be an integer, got -1.0"),
        ("td3", {"policy_delay": 10**6}, r"s\.policy_delay: must lie in \[1, 1000\]"),
        (
            "sac",
            {"buffer_size": 100, "batch_size": 256},
            r"s\.buffer_size: must hold a batch \(batch_size 256\)",
        ),
        ("sac", {"sde_sample_freq": 4}, r"s\.sde_sample_freq: acts only with use_sde = true"),
        (
            "sac",
            {"policy_kwargs": {"log_std_init": -3}},
            r"s\.policy_kwargs\.log_std_init: acts only with use_sde",
        ),
        (
            "sac",
            {"policy_kwargs": {"net_arch": {"pi": [64]}}},
            r"net_arch: a table of layers needs pi and qf",
        ),
        (
            "sac",
            {"policy_kwargs": {"net_arch": [4096] * 16, "n_critics": 32}},
            r"s\.policy_kwargs: net_arch \[4096, .*\] and 32 critic\(s\) hold 8,304,721,920 hidden weights",
        ),
        (
            "ppo",
            {"policy_kwargs": {"optimizer_kwargs": {"eps": 0}}},
            r"optimizer_kwargs\.eps: must lie in \(0, 1\]",
        ),
        (
            "ppo",
            {"policy_kwargs": {"optimizer_kwargs": {"betas": [0.9, 1]}}},
            r"optimizer_kwargs\.betas: must lie in",
        ),
        (
            "ppo",
            {"policy_kwargs": {"optimizer_kwargs": {"lr": 1}}},
            r"optimizer_kwargs: unknown field\(s\) \['lr'\]",
        ),
        ("sac", "lr=1", r"s: must be a table of sac arguments, got 'lr=1'"),
    ],
)
def test_a_bad_sb3_argument_is_refused_by_field_and_value(algo, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        check_sb3_kwargs(algo, kwargs, "rows.s")


def test_a_normalised_rewards_option_is_checked_against_the_algorithms_own_default(monkeypatch) -> None:
    check_sb3_kwargs("td3", {"clip_reward": 100.0}, "ok")  # TD3 normalises by default
    monkeypatch.setitem(ALGOS["td3"], "normalize_reward", False)
    with pytest.raises(ValueError, match=r"s\.clip_reward: acts on the normalised rewards"):
        check_sb3_kwargs("td3", {"clip_reward": 100.0}, "rows.s")
    check_sb3_kwargs("td3", {"clip_reward": 100.0, "normalize_reward": True}, "ok")


def test_good_values_of_each_kind_pass() -> None:
    sac_net = {"net_arch": {"pi": [64], "qf": [64, 64]}, "n_critics": 10}
    check_sb3_kwargs("sac", {"ent_coef": "auto_0.1", "target_entropy": -3.0, "gradient_steps": -1,
                             "learning_rate": "lin_7e-4", "policy_kwargs": sac_net}, "ok")  # fmt: skip
    ppo_net = {"net_arch": {"pi": [32]}, "ortho_init": False, "optimizer_kwargs": {"eps": 1e-5}}
    check_sb3_kwargs("ppo", {"clip_range_vf": None, "target_kl": None, "ent_coef": 0.0,
                             "policy_kwargs": ppo_net}, "ok")  # fmt: skip
    sde = {"log_std_init": -3, "net_arch": [400, 300]}
    check_sb3_kwargs("sac", {"use_sde": True, "sde_sample_freq": 4, "n_steps": 3, "batch_size": np.int64(64),
                             "policy_kwargs": sde}, "ok")  # fmt: skip
    check_sb3_kwargs(
        "td3",
        {
            "action_noise_std": "lin_0.3",
            "train_freq": 8,
            "critic_layer_norm": True,
            "policy_kwargs": {"n_critics": 1},
        },
        "ok",
    )


def test_train_refuses_a_bad_value_before_it_builds_anything(tmp_path) -> None:
    from baselines.train import train

    with pytest.raises(
        ValueError, match=r"train: sb3\.policy_kwargs\.n_critics: must lie in \[1, 32\], got 0"
    ):
        train("redebus", "sac", 64, 0, tmp_path / "run", eval_road=None, progress_bar=False,
              overrides={"policy_kwargs": {"net_arch": [8], "n_critics": 0}})  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_descent_train_exits_2_naming_the_argument(tmp_path, capsys) -> None:
    from descent_env.cli import main

    args = ["train", "redebus", "--algo", "sac", "--timesteps", "64", "--out", str(tmp_path / "run"),
            "--eval-road", "none", "--sb3", "gamma=2"]  # fmt: skip
    assert main(args) == 2
    assert "train: sb3.gamma: must lie in (0, 1], got 2" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_a_searchs_draws_pass(algo) -> None:
    import optuna

    from baselines.tune import SAMPLERS

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(50):
        check_sb3_kwargs(algo, SAMPLERS[algo](study.ask()), f"trial of {algo}")


def test_a_fixed_argument_is_no_dimension_of_the_search_and_is_trained_with() -> None:
    import optuna

    from baselines.tune import SAMPLERS

    fixed = {"learning_rate": 3e-4, "train_freq": 2, "eval_target_actor": True,
             "policy_kwargs": {"net_arch": [32, 32], "n_critics": 3}}  # fmt: skip
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(5):
        trial = study.ask()
        params = SAMPLERS["td3"](trial, fixed)
        check_sb3_kwargs("td3", params, "trial of td3")
        # Optuna's own record of what it searched: none of the fixed arguments
        assert set(trial.params) == {"batch_size", "buffer_size", "learning_starts", "gamma", "tau",
                                     "action_noise_std"}  # fmt: skip
        assert params["learning_rate"] == 3e-4 and params["eval_target_actor"] is True
        assert params["train_freq"] == params["gradient_steps"] == 2
        assert params["policy_kwargs"] == {"net_arch": [32, 32], "n_critics": 3}
        assert params["batch_size"] == trial.params["batch_size"]
    trial = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)).ask()  # (PPO's own choices)
    params = SAMPLERS["ppo"](trial, {"policy_kwargs": {"log_std_init": -1.0}, "gamma": 0.99})
    assert "log_std_init" not in trial.params and "gamma" not in trial.params and "net_arch" in trial.params
    assert params["policy_kwargs"]["log_std_init"] == -1.0 and params["gamma"] == 0.99
    assert len(params["policy_kwargs"]["net_arch"]) == 2


def test_clipped_targets_are_refused_with_shaped_rewards_by_train_and_a_sweep_row(tmp_path) -> None:
    from baselines.sweep import load_sweep
    from baselines.train import train

    message = r"sb3\.clip_q_target: clips the targets at 0, .* env\.qss_shaping = true adds rewards above 0"
    with pytest.raises(ValueError, match="train: " + message):
        train("redebus", "td3", 100, 0, tmp_path / "run", env_kwargs={"qss_shaping": True},
              overrides={"clip_q_target": True})  # fmt: skip
    assert not (tmp_path / "run").exists()
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        'split = "train"\nseeds = [0]\n[rows.t]\nalgo = "td3"\nroad = "l218-like"\ntimesteps = 1000\n'
        "sb3 = { clip_q_target = true }\nenv = { qss_shaping = true }\n"
    )
    with pytest.raises(ValueError, match=r"rows\.t\." + message):
        load_sweep(sweep)
