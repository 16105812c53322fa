"""sb3-gae: Generalized Advantage Estimation (Schulman et al.) for Stable-Baselines3."""

import gae_envs  # noqa: F401  (registers GaeHumanoid-v0, GaeTARS-v0)
from sb3_gae.version import __version__

__all__ = ["__version__"]
