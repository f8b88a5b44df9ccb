"""TorchRL as its users write it: ``GymEnv(id, num_envs=4)`` (gymnasium's vector env
underneath, the env's info keys read into the tensordict) and a ``Collector`` (torchrl
0.14; ``SyncDataCollector`` before) with a small Gaussian actor.

    python examples/torchrl_collector.py --frames 20000
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import GymEnv
from torchrl.envs.libs.gym import set_gym_backend
from torchrl.modules import ProbabilisticActor, TanhNormal

import descent_env  # noqa: F401  (registers the ids)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="descent_env/Descent-v0")
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--frames", type=int, default=20_000)
    p.add_argument("--frames-per-batch", type=int, default=1_000)
    args = p.parse_args(argv)

    with set_gym_backend("gymnasium"):
        env = GymEnv(args.env_id, num_envs=args.num_envs)
    n_obs = env.observation_spec["observation"].shape[-1]
    net = nn.Sequential(nn.Linear(n_obs, 64), nn.Tanh(), nn.Linear(64, 4), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        spec=env.action_spec,
    )
    collector = Collector(env, actor, frames_per_batch=args.frames_per_batch, total_frames=args.frames,
                          auto_register_policy_transforms=False)  # fmt: skip
    frames, ended, keys = 0, 0, set()
    for batch in collector:
        frames += batch.numel()
        ended += int(batch["next", "done"].sum())
        keys |= {k for k in batch["next"].keys() if isinstance(k, str)}
    collector.shutdown()
    out = {"frames": frames, "episodes_ended": ended, "next_keys": sorted(keys)}
    print(out)
    return out


if __name__ == "__main__":
    with torch.no_grad():
        main()
