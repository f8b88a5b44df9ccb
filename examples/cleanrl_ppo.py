"""PPO with continuous actions in one file, in the style of cleanrl's
``ppo_continuous_action.py``, written for gymnasium 1.x (its vector API, autoreset and
wrapper signatures), on a descent env; evaluated on the benchmark at the end.

    python examples/cleanrl_ppo.py --total-timesteps 200000 --env-id descent_env/Descent-v0

The usual wrappers: episode statistics, action clipping, observation and reward
normalisation with clipping. The env's crash penalty (the time still to go at 2 m/s) is
one large reward; ``--crash-penalty-scale`` scales it (see docs/BENCHMARK.md) so that it
survives ``NormalizeReward`` + clip instead of being cut to the clip.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions.normal import Normal

import descent_env  # noqa: F401  (registers the ids)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="descent_env/Descent-v0")
    p.add_argument("--total-timesteps", type=int, default=200_000)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--num-steps", type=int, default=512, help="steps per env per rollout")
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.995)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--update-epochs", type=int, default=10)
    p.add_argument("--num-minibatches", type=int, default=32)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.0)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--crash-penalty-scale", type=float, default=1.0, help="the env's crash_penalty_scale")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--evaluate", action="store_true", help="score the final policy on the benchmark's test split"
    )
    return p.parse_args(argv)


def make_env(env_id: str, gamma: float, crash_penalty_scale: float):
    def thunk():
        env = gym.make(env_id, crash_penalty_scale=crash_penalty_scale)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(env, lambda o: np.clip(o, -10, 10), env.observation_space)
        env = gym.wrappers.NormalizeReward(env, gamma=gamma)
        return gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -10, 10)))

    return thunk


def layer(i: int, o: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_act: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0))
        self.actor_mean = nn.Sequential(
            layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, n_act, 0.01)
        )
        self.actor_logstd = nn.Parameter(torch.zeros(1, n_act))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        action = dist.sample() if action is None else action
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(x)


def train(args: argparse.Namespace) -> tuple[Agent, gym.vector.VectorEnv, list[float]]:
    rng = np.random.default_rng(args.seed)
    torch.manual_seed(args.seed)
    envs = gym.vector.SyncVectorEnv(
        [make_env(args.env_id, args.gamma, args.crash_penalty_scale) for _ in range(args.num_envs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,  # (gymnasium 1.x: the final obs in info)
    )
    n_obs, n_act = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    agent = Agent(n_obs, n_act)
    opt = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    T, N = args.num_steps, args.num_envs
    obs_b, act_b = torch.zeros((T, N, n_obs)), torch.zeros((T, N, n_act))
    logp_b, rew_b, done_b, val_b = (torch.zeros((T, N)) for _ in range(4))
    next_obs, _ = envs.reset(seed=int(rng.integers(2**31)))
    next_obs, next_done = torch.tensor(next_obs, dtype=torch.float32), torch.zeros(N)
    batch = T * N
    minibatch = batch // args.num_minibatches
    returns_seen: list[float] = []
    for update in range(max(1, args.total_timesteps // batch)):
        opt.param_groups[0]["lr"] = args.learning_rate * (1 - update / max(1, args.total_timesteps // batch))
        for t in range(T):
            obs_b[t], done_b[t] = next_obs, next_done
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            val_b[t], act_b[t], logp_b[t] = value.flatten(), action, logp
            obs, reward, term, trunc, info = envs.step(action.numpy())
            rew_b[t] = torch.tensor(reward, dtype=torch.float32)
            next_obs, next_done = (
                torch.tensor(obs, dtype=torch.float32),
                torch.tensor(term | trunc, dtype=torch.float32),
            )
            if "episode" in info.get("final_info", {}):
                ended = info["final_info"]["_episode"]
                returns_seen += info["final_info"]["episode"]["r"][ended].tolist()
        with torch.no_grad():  # generalised advantage estimation
            next_value = agent.value(next_obs).flatten()
            adv = torch.zeros_like(rew_b)
            last = 0.0
            for t in reversed(range(T)):
                nonterminal = 1.0 - (next_done if t == T - 1 else done_b[t + 1])
                nv = next_value if t == T - 1 else val_b[t + 1]
                delta = rew_b[t] + args.gamma * nv * nonterminal - val_b[t]
                adv[t] = last = delta + args.gamma * args.gae_lambda * nonterminal * last
            ret = adv + val_b
        b_obs, b_act = obs_b.reshape(-1, n_obs), act_b.reshape(-1, n_act)
        b_logp, b_adv, b_ret = logp_b.reshape(-1), adv.reshape(-1), ret.reshape(-1)
        for _ in range(args.update_epochs):
            order = rng.permutation(batch)
            for start in range(0, batch, minibatch):
                mb = torch.as_tensor(order[start : start + minibatch])
                _, logp, entropy, value = agent.act(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                a = (b_adv[mb] - b_adv[mb].mean()) / (b_adv[mb].std() + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((value.flatten() - b_ret[mb]) ** 2).mean()
                loss = pg - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                opt.step()
    return agent, envs, returns_seen


def deterministic_policy(agent: Agent, envs: gym.vector.VectorEnv):
    """obs → action of the trained mean, with the training's observation normalisation frozen."""
    norm = envs.envs[0]
    while not isinstance(norm, gym.wrappers.NormalizeObservation):
        norm = norm.env
    mean, var = norm.obs_rms.mean.copy(), norm.obs_rms.var.copy()

    def policy(obs: np.ndarray) -> np.ndarray:
        x = np.clip((obs - mean) / np.sqrt(var + 1e-8), -10, 10)
        with torch.no_grad():
            return agent.actor_mean(torch.tensor(x, dtype=torch.float32)[None])[0].numpy().clip(-1, 1)

    return policy


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    t0 = time.perf_counter()
    agent, envs, returns = train(args)
    out = {
        "episodes": len(returns),
        "last_returns": returns[-5:],
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.evaluate:
        from descent_env.bench import evaluate

        out["benchmark"] = evaluate(deterministic_policy(agent, envs), split="test")
    print(out)
    return out


if __name__ == "__main__":
    main()
