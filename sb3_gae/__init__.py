"""sb3-gae: Generalized Advantage Estimation (Schulman et al.) for Stable-Baselines3."""

import gae_envs  # noqa: F401  (registers GaeHumanoid-v0 and GaeTARS-v0)
from sb3_gae.common.buffers import LambdaReturnDictRolloutBuffer, LambdaReturnRolloutBuffer, NonFiniteError
from sb3_gae.gae_trpo import GAETRPO, value_potential
from sb3_gae.version import __version__

__all__ = [
    "GAETRPO",
    "LambdaReturnDictRolloutBuffer",
    "LambdaReturnRolloutBuffer",
    "NonFiniteError",
    "__version__",
    "value_potential",
]
