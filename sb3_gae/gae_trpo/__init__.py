from sb3_gae.gae_trpo.gae_trpo import GAETRPO, value_potential
from sb3_gae.gae_trpo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["GAETRPO", "CnnPolicy", "MlpPolicy", "MultiInputPolicy", "value_potential"]
