"""Residual-RL practice for SB3 policies.

- :func:`zero_init_residual` zeroes the last layer of the policy mean (PPO/A2C:
  ``policy.action_net``; SAC/TD3: the actor's ``mu``), so the deterministic residual starts
  at exactly 0 and the agent starts as the analytic law.
- A small initial exploration noise is set with ``policy_kwargs={"log_std_init": -0.5}``
  (see ``agents/hyperparams/*.yml``); :func:`build_policy_kwargs` turns YAML values
  (``activation_fn: tanh``, ``net_arch: {pi: [64, 64], vf: [64, 64]}``) into SB3's.
- :class:`CriticWarmupCallback` freezes the actor for the first ``n_steps`` environment
  steps (``requires_grad=False`` on its parameters), so the critic learns the analytic
  law's values before the residual moves; then it unfreezes them.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback

__all__ = [
    "zero_init_residual",
    "actor_parameters",
    "CriticWarmupCallback",
    "build_policy_kwargs",
]

_ACTIVATIONS = {
    "tanh": th.nn.Tanh,
    "relu": th.nn.ReLU,
    "elu": th.nn.ELU,
    "leaky_relu": th.nn.LeakyReLU,
    "gelu": th.nn.GELU,
    "silu": th.nn.SiLU,
}


def build_policy_kwargs(kw: dict | str | None) -> dict:
    """SB3 ``policy_kwargs`` from a YAML mapping (or an rl-zoo style ``"dict(...)"`` string)."""
    if kw is None:
        return {}
    if isinstance(kw, str):
        ns = {"dict": dict, "nn": th.nn, "th": th, **{k: v for k, v in _ACTIVATIONS.items()}}
        kw = eval(kw, {"__builtins__": {}}, ns)  # noqa: S307 - rl-zoo convention, local files
    out = dict(kw)
    act = out.get("activation_fn")
    if isinstance(act, str):
        name = act.split(".")[-1].lower()
        name = {"leakyrelu": "leaky_relu"}.get(name, name)
        if name not in _ACTIVATIONS:
            raise ValueError(f"activation_fn: unknown {act!r}; allowed: {sorted(_ACTIVATIONS)}")
        out["activation_fn"] = _ACTIVATIONS[name]
    return out


def zero_init_residual(model) -> None:
    """Zero the last layer of the policy mean so the first deterministic action is 0."""
    policy = model.policy
    layers = []
    if hasattr(policy, "action_net"):  # PPO / A2C
        layers.append(policy.action_net)
    actor = getattr(policy, "actor", None)
    if actor is not None:
        if hasattr(actor, "mu"):  # SAC (Linear) / TD3 (Sequential ending in Tanh)
            mu = actor.mu
            if isinstance(mu, th.nn.Sequential):
                mu = [m for m in mu if isinstance(m, th.nn.Linear)][-1]
            layers.append(mu)
    target = getattr(policy, "actor_target", None)
    if target is not None and hasattr(target, "mu"):
        mu = target.mu
        if isinstance(mu, th.nn.Sequential):
            mu = [m for m in mu if isinstance(m, th.nn.Linear)][-1]
        layers.append(mu)
    if not layers:
        raise ValueError(f"zero_init_residual: no action head found on {type(policy).__name__}")
    with th.no_grad():
        for layer in layers:
            layer.weight.zero_()
            if layer.bias is not None:
                layer.bias.zero_()


def actor_parameters(model) -> list[th.nn.Parameter]:
    """The parameters that shape the policy's actions (not the critic's)."""
    policy = model.policy
    if hasattr(policy, "actor"):  # SAC / TD3
        return list(policy.actor.parameters())
    params: list[th.nn.Parameter] = []
    if getattr(policy, "share_features_extractor", False) is False and hasattr(
        policy, "pi_features_extractor"
    ):
        params += list(policy.pi_features_extractor.parameters())
    params += list(policy.mlp_extractor.policy_net.parameters())
    params += list(policy.action_net.parameters())
    if isinstance(getattr(policy, "log_std", None), th.nn.Parameter):
        params.append(policy.log_std)
    return params


class CriticWarmupCallback(BaseCallback):
    """Freeze the actor for the first ``n_steps`` environment steps, then unfreeze it."""

    def __init__(self, n_steps: int, verbose: int = 0):
        super().__init__(verbose)
        self.n_steps = int(n_steps)
        self.frozen = False
        self._params: list[th.nn.Parameter] = []

    def _set(self, frozen: bool) -> None:
        for p in self._params:
            p.requires_grad_(not frozen)
            if frozen:
                p.grad = None
        self.frozen = frozen
        self.logger.record("train/actor_frozen", float(frozen))

    def _on_training_start(self) -> None:
        self._params = actor_parameters(self.model)
        if self.n_steps > 0 and self.num_timesteps < self.n_steps:
            self._set(True)
            if self.verbose:
                print(f"critic warm-up: actor frozen for {self.n_steps} steps")

    def _on_step(self) -> bool:
        if self.frozen and self.num_timesteps >= self.n_steps:
            self._set(False)
            if self.verbose:
                print(f"critic warm-up done at {self.num_timesteps} steps: actor unfrozen")
        return True

    def state(self) -> dict[str, Any]:
        return {"frozen": self.frozen, "n_steps": self.n_steps}
