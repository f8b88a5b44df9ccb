"""TD3's Polyak-averaged target actor (Fujimoto et al. 2018: θ' ← τθ + (1 − τ)θ' after each
delayed actor update) put in the actor's place for a while: to ride it, evaluate it and
save it, while exploration and training stay the online actor's.

- :func:`riding_target_actor`: within it the model's actor holds the target actor's weights
  (and the target the actor's); on leaving, each is back bit for bit, so training goes on
  as if nothing had happened.
- :class:`TargetActorEvalCallback`: SB3's EvalCallback evaluating (and saving as the best
  model) the target actor: the best model's actor slot then holds the averaged weights, so
  whatever rides that file rides the averaged actor.
- :func:`write_averaged`: a copy of a saved TD3 model with its target actor in the actor
  slot (what ``descent select`` rides on a run trained with ``eval_target_actor``).

Imports: Stable-Baselines3, torch, and ``baselines.train`` (to load a saved model).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch
from stable_baselines3.common.callbacks import EvalCallback


def _swap(model) -> None:
    with torch.no_grad():
        for online, target in zip(model.actor.parameters(), model.actor_target.parameters(), strict=True):
            kept = online.clone()
            online.copy_(target)
            target.copy_(kept)


@contextmanager
def riding_target_actor(model) -> Iterator[None]:
    """Within it, ``model`` (an SB3 TD3) acts, and saves, with its target actor's weights
    in the actor; on leaving, actor and target are swapped back (the same tensors, so the
    optimiser's state stays the actor's)."""
    if not hasattr(model, "actor_target"):
        raise ValueError(f"{type(model).__name__}: has no target actor (TD3's alone)")
    _swap(model)
    try:
        yield
    finally:
        _swap(model)


class TargetActorEvalCallback(EvalCallback):
    """EvalCallback whose evaluations ride TD3's target actor; a new best is saved with the
    target actor in the actor slot (and the online actor in the target's). Between
    evaluations the model is untouched."""

    def _on_step(self) -> bool:  # SB3's condition for an evaluation (EvalCallback._on_step, SB3 2.x)
        if not (self.eval_freq > 0 and self.n_calls % self.eval_freq == 0):
            return super()._on_step()
        with riding_target_actor(self.model):
            return super()._on_step()


def write_averaged(model_path: str | Path, out_path: str | Path) -> None:
    """A copy of the TD3 model at ``model_path`` (a file of a run of ``descent train``,
    loaded without unpickling) at ``out_path``, its target actor in the actor slot: as
    :class:`TargetActorEvalCallback` saves a best model."""
    from baselines.train import load_agent

    model = load_agent(model_path).model
    with riding_target_actor(model):
        model.save(out_path)
