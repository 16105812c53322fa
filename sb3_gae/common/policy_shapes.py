"""
The policy shapes that GAETRPO's fast rollout collector reproduces exactly, in one place.

The collector (:mod:`sb3_gae.common.fast_rollout`) replaces SB3's generic module calls by plain layer calls. It
is only right for a policy whose forward pass is SB3's own, made of known layers. Anything else (a subclass that
overrides ``forward``, ``extract_features``, ``_get_action_dist_from_latent``, ``predict_values``, an
``MlpExtractor`` subclass with its own ``forward_actor`` / ``forward_critic``, an unknown layer) goes through SB3's
generic code instead.
"""

from __future__ import annotations

from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from torch import nn

__all__ = ["MLP_LAYERS", "is_standard_actor_critic", "mlp_layers"]

#: The layers of an MLP that the fast collector knows, by exact type (``nn.Identity`` is skipped).
MLP_LAYERS: tuple[type[nn.Module], ...] = (nn.Linear, nn.ReLU, nn.Tanh)


def mlp_layers(*modules: nn.Module) -> list[nn.Module] | None:
    """
    The chain of layers made of ``modules`` (each a layer or an ``nn.Sequential`` of layers), ``nn.Identity``
    skipped, or None if any layer is not exactly one of :data:`MLP_LAYERS` (or is an in-place activation).

    :param modules: the modules, in the order the forward pass applies them
    :return: the flat list of layers, or None
    """
    layers: list[nn.Module] = []
    for module in modules:
        for layer in module if type(module) is nn.Sequential else [module]:
            if type(layer) is nn.Identity:
                continue
            if type(layer) not in MLP_LAYERS or getattr(layer, "inplace", False):
                return None
            layers.append(layer)
    return layers


def is_standard_actor_critic(policy: nn.Module) -> bool:
    """
    Whether ``policy``'s forward pass is exactly SB3's: the policy is an ``ActorCriticPolicy`` whose type does
    not override any of SB3's forward methods (``forward``, ``extract_features``, ``_get_action_dist_from_latent``,
    ``predict_values``, ``evaluate_actions``, ``get_distribution``), and its ``mlp_extractor`` is exactly SB3's
    ``MlpExtractor`` (so ``forward_actor`` / ``forward_critic`` are SB3's too).

    :param policy: a policy
    :return: True for the shapes the fast collector reproduces
    """
    if not isinstance(policy, ActorCriticPolicy) or type(policy.mlp_extractor) is not MlpExtractor:
        return False
    # SB3's CNN and Dict actor-critics inherit all of these from ActorCriticPolicy
    return all(getattr(type(policy), name) is getattr(ActorCriticPolicy, name) for name in _FORWARD_METHODS)


_FORWARD_METHODS = (
    "forward",
    "extract_features",
    "_get_action_dist_from_latent",
    "predict_values",
    "evaluate_actions",
    "get_distribution",
    "_predict",
)
