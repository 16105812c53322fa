"""
Policy utilities of GAETRPO's steps, below the algorithm: the per-state KL of the policy step, the split of an
actor-critic's parameters into actor and critic, the value function as a shaping potential, and activation
functions named as data (``activation_fn="tanh"``).
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.distributions import Distribution, kl_divergence
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

__all__ = ["ACTIVATIONS", "activation_class", "actor_critic_parameters", "every_kth", "per_state_kl", "value_potential"]

#: The activations a policy's ``activation_fn`` may name as a string: element-wise ``torch.nn`` modules built
#: without arguments, by their class name in lower case (``"tanh"``, ``"relu"``, ``"leakyrelu"``...).
ACTIVATIONS: dict[str, type[nn.Module]] = {
    cls.__name__.lower(): cls
    for cls in (
        nn.CELU,
        nn.ELU,
        nn.GELU,
        nn.Hardswish,
        nn.Hardtanh,
        nn.LeakyReLU,
        nn.Mish,
        nn.ReLU,
        nn.ReLU6,
        nn.SELU,
        nn.SiLU,
        nn.Sigmoid,
        nn.Softplus,
        nn.Softsign,
        nn.Tanh,
    )
}


def activation_class(value: Any, name: str = "activation_fn") -> type[nn.Module]:
    """
    The activation module class that ``value`` names: an ``nn.Module`` subclass is returned as it is; a string is
    one of :data:`ACTIVATIONS`, matched without regard to case, underscores or an ``nn.`` prefix (``"tanh"``,
    ``"ReLU"``, ``"leaky_relu"``, ``"nn.ELU"``). Never evaluated as code.

    :param value: a class or a name
    :param name: the parameter's name, for the error message
    :return: the class
    :raises ValueError: naming ``name`` and the allowed names, for anything else
    """
    if isinstance(value, type) and issubclass(value, nn.Module):
        return value
    if isinstance(value, str):
        cls = ACTIVATIONS.get(value.strip().removeprefix("nn.").replace("_", "").lower())
        if cls is not None:
            return cls
    raise ValueError(
        f"{name} must be an nn.Module class or one of the names {sorted(ACTIVATIONS)} "
        f"(case, '_' and an 'nn.' prefix are ignored), got {value!r}"
    )


def per_state_kl(old: Distribution, new: Distribution) -> th.Tensor:
    """
    KL(π_old(·|s) ‖ π(·|s)) of the full action distribution for every state: per-dimension terms
    (diagonal Gaussian, Bernoulli) are summed, as in the TRPO paper, never averaged.

    :param old: the distribution before the update
    :param new: the distribution being optimised
    :return: one KL per state, shape (batch,)
    """
    kl = kl_divergence(old, new)
    return kl.sum(dim=-1) if kl.dim() > 1 else kl


def every_kth(observations: th.Tensor | dict[str, th.Tensor], k: int) -> th.Tensor | dict[str, th.Tensor]:
    """Every k-th sample of a batch of observations (Box or Dict)."""
    if isinstance(observations, dict):
        return {key: value[::k] for key, value in observations.items()}
    return observations[::k]


def _unique_parameters(modules: list[nn.Module]) -> list[nn.Parameter]:
    seen: set[int] = set()
    params: list[nn.Parameter] = []
    for module in modules:
        for param in module.parameters():
            if id(param) not in seen:
                seen.add(id(param))
                params.append(param)
    return params


def actor_critic_parameters(policy: ActorCriticPolicy) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
    """
    Split an actor-critic policy's parameters by module: the actor is the policy's features extractor,
    ``mlp_extractor.policy_net``, ``action_net`` and ``log_std``; the critic is the value features
    extractor (when not shared), ``mlp_extractor.value_net`` and ``value_net``. A shared features
    extractor belongs to the actor only, so the critic step never moves what the policy uses.

    :param policy: an SB3 ``ActorCriticPolicy``
    :return: (actor parameters, critic parameters), disjoint
    """
    actor_modules: list[nn.Module] = [policy.pi_features_extractor, policy.action_net]
    critic_modules: list[nn.Module] = [policy.value_net]
    for attr, target in (("policy_net", actor_modules), ("value_net", critic_modules)):
        sub = getattr(policy.mlp_extractor, attr, None)
        if not isinstance(sub, nn.Module):
            raise TypeError(
                f"GAETRPO needs policy.mlp_extractor.{attr} (an nn.Module) to tell actor from critic parameters; "
                f"{type(policy.mlp_extractor).__name__} has none"
            )
        target.append(sub)
    if not policy.share_features_extractor:
        critic_modules.append(policy.vf_features_extractor)
    actor = _unique_parameters(actor_modules)
    log_std = getattr(policy, "log_std", None)
    if isinstance(log_std, nn.Parameter):
        actor.append(log_std)
    actor_ids = {id(p) for p in actor}
    critic = [p for p in _unique_parameters(critic_modules) if id(p) not in actor_ids]
    known = actor_ids | {id(p) for p in critic}
    unknown = [name for name, p in policy.named_parameters() if id(p) not in known]
    if unknown:
        raise TypeError(f"GAETRPO cannot tell whether these policy parameters belong to the actor or the critic: {unknown}")
    return actor, critic


def value_potential(model: OnPolicyAlgorithm) -> Any:
    """
    A trained model's value function as a shaping potential Φ(obs) = V(obs) for
    :class:`gae_envs.wrappers.PotentialShaping` (paper §4: Φ = V makes the response immediate).

    :param model: an SB3 actor-critic model (GAETRPO, TRPO, PPO, A2C)
    :return: a callable from one (unbatched) observation to a float
    """

    def potential(obs: Any) -> float:
        tensor, _ = model.policy.obs_to_tensor(obs)
        with th.no_grad():
            return float(model.policy.predict_values(tensor).flatten()[0])  # type: ignore[operator]

    return potential
