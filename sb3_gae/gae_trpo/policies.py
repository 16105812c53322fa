"""
Policies of GAETRPO: SB3's actor-critic policies, with two additions.

- ``activation_fn`` may be a name as well as an ``nn.Module`` class (``activation_fn="tanh"``; the names are
  :data:`sb3_gae.common.policies.ACTIVATIONS`), so that a zoo YAML or a sweep grid gives the network as plain
  data. The name is resolved to its class when the policy is built: ``policy_kwargs`` keep the name, and a saved
  model reloads from it.
- ``share_features_extractor`` is among the saved constructor parameters. SB3's
  ``ActorCriticPolicy._get_constructor_parameters`` leaves it out, so a policy saved with ``policy.save`` is
  rebuilt by ``type(policy).load`` with SB3's default (a shared extractor). GAETRPO's default is the paper's
  separate networks (``share_features_extractor=False``): with a CNN or a Dict extractor, which have parameters,
  the loaded policy then has other modules.
"""

from typing import Any

from stable_baselines3.common.policies import ActorCriticCnnPolicy, ActorCriticPolicy, MultiInputActorCriticPolicy

from sb3_gae.common.policies import activation_class

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]

#: position of ``activation_fn`` among the positional parameters of SB3's actor-critic policies
_ACTIVATION_POSITION = 4


class _GAEPolicy(ActorCriticPolicy):
    """The two additions, on top of whichever SB3 actor-critic comes next in the method resolution order."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        i = _ACTIVATION_POSITION
        if len(args) > i:
            args = (*args[:i], activation_class(args[i]), *args[i + 1 :])
        elif "activation_fn" in kwargs:
            kwargs["activation_fn"] = activation_class(kwargs["activation_fn"])
        super().__init__(*args, **kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "share_features_extractor": self.share_features_extractor}


class MlpPolicy(_GAEPolicy):
    """SB3's ``ActorCriticPolicy`` (same parameters; ``activation_fn`` may be a name)."""


class CnnPolicy(_GAEPolicy, ActorCriticCnnPolicy):
    """SB3's ``ActorCriticCnnPolicy`` (same parameters; ``activation_fn`` may be a name)."""


class MultiInputPolicy(_GAEPolicy, MultiInputActorCriticPolicy):
    """SB3's ``MultiInputActorCriticPolicy`` (same parameters; ``activation_fn`` may be a name)."""
