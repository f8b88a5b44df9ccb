"""SAC's and TD3's policies with descent's two critic options.

- ``critic_layer_norm``: each hidden layer of every critic is Linear → LayerNorm →
  activation (Ball, Smith, Kostrikov & Levine 2023, RLPD, sec. 4.2: layer normalisation in
  the critic bounds its extrapolation to unseen actions; Yue et al. 2023, "Understanding,
  predicting and better resolving Q-value divergence", LayerNorm against the divergence of
  off-policy critics).
- ``clip_q_target`` (TD3): the target critics' values clipped at 0, so no target exceeds 0,
  the bound of every return when every reward is ≤ 0 (−Δt, a crash's lump: the env without
  ``qss_shaping``) — the clipping of targets to the returns' range of Andrychowicz et al.
  2017 (HER, sec. 4.1). The critics themselves, and the actor's objective, are unclipped.
  (Not for SAC: its soft targets hold the entropy bonus, which may be positive.)

The actor is SB3's own. Without either option SB3's ``MlpPolicy`` is used as it is.

Imports: torch and Stable-Baselines3 only.
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy
from torch import nn


class Critic(ContinuousCritic):
    """SB3's ``ContinuousCritic``, with ``layer_norm`` a LayerNorm after each hidden Linear
    (learned gain and bias, PyTorch's ε) before the activation; the output layer is plain
    Linear. ``q_max`` (set on a target critic): each value ``forward`` returns is at most
    that (``q1_forward``, the actor's objective, which SB3 calls on the critic alone, is not
    clipped)."""

    def __init__(self, *args, layer_norm: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.q_max: float | None = None
        if not layer_norm:
            return
        for idx, old in enumerate(self.q_networks):
            layers: list[nn.Module] = []
            for layer in old:
                layers.append(layer)
                if isinstance(layer, nn.Linear) and layer is not old[-1]:
                    layers.append(nn.LayerNorm(layer.out_features))
            q_net = nn.Sequential(*layers)
            self.add_module(f"qf{idx}", q_net)  # replaces SB3's module of that name
            self.q_networks[idx] = q_net

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, ...]:
        values = super().forward(obs, actions)
        if self.q_max is None:
            return values
        return tuple(q.clamp(max=self.q_max) for q in values)


class _Options:
    """The critic options of a policy, given as its keyword arguments."""

    def __init__(
        self, *args: Any, critic_layer_norm: bool = False, q_target_max: float | None = None, **kwargs: Any
    ) -> None:
        self.critic_layer_norm = critic_layer_norm  # read by make_critic, which SB3's __init__ calls
        super().__init__(*args, **kwargs)
        self.critic_target.q_max = q_target_max

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        # (SB3's own make_critic, its protected helper inherited: the way SB3 policies are extended)
        kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return Critic(**kwargs, layer_norm=self.critic_layer_norm).to(self.device)


class DescentTD3Policy(_Options, TD3Policy):
    """TD3's MlpPolicy with the critic options (``critic_layer_norm``, ``q_target_max``)."""


class DescentSACPolicy(_Options, SACPolicy):
    """SAC's MlpPolicy with layer-normalised critics (``critic_layer_norm``)."""


def policy_for(algo: str, critic_layer_norm: bool, clip_q_target: bool) -> tuple[Any, dict[str, Any]]:
    """The policy SB3 builds for ``algo`` and the policy arguments the options add:
    ``("MlpPolicy", {})`` without any. ``clip_q_target`` is TD3's alone (a ``ValueError``
    otherwise: SAC's soft targets hold the entropy bonus, which may be positive)."""
    if clip_q_target and algo != "td3":
        raise ValueError(f"clip_q_target: for TD3 alone, not {algo}")
    if not (critic_layer_norm or clip_q_target):
        return "MlpPolicy", {}
    extra = {"critic_layer_norm": critic_layer_norm} | ({"q_target_max": 0.0} if clip_q_target else {})
    return {"td3": DescentTD3Policy, "sac": DescentSACPolicy}[algo], extra
