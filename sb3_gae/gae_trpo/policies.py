"""
Policies of GAETRPO: SB3's actor-critic policies, with ``share_features_extractor`` among their saved constructor
parameters.

SB3's ``ActorCriticPolicy._get_constructor_parameters`` leaves ``share_features_extractor`` out, so a policy saved
with ``policy.save`` is rebuilt by ``type(policy).load`` with SB3's default (a shared extractor). GAETRPO's default
is the paper's separate networks (``share_features_extractor=False``): with a CNN or a Dict extractor, which have
parameters, the loaded policy then has other modules. These subclasses save the flag, and change nothing else.
"""

from typing import Any

from stable_baselines3.common.policies import ActorCriticCnnPolicy, ActorCriticPolicy, MultiInputActorCriticPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy"]


class MlpPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` (same parameters), saving ``share_features_extractor``."""

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "share_features_extractor": self.share_features_extractor}


class CnnPolicy(ActorCriticCnnPolicy):
    """SB3's ``ActorCriticCnnPolicy`` (same parameters), saving ``share_features_extractor``."""

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "share_features_extractor": self.share_features_extractor}


class MultiInputPolicy(MultiInputActorCriticPolicy):
    """SB3's ``MultiInputActorCriticPolicy`` (same parameters), saving ``share_features_extractor``."""

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "share_features_extractor": self.share_features_extractor}
