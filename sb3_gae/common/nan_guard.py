"""Stop training at the first non-finite observation or reward, naming it, where it enters: before the policy sees it."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_gae.common.buffers import NonFiniteError

__all__ = ["NonFiniteGuard"]


def _check(name: str, array: np.ndarray, step: int) -> None:
    if type(array) is not np.ndarray:
        array = np.asarray(array)
    if array.dtype.kind in "fc" and not np.isfinite(array).all():  # integer observations are always finite
        env, *dims = (int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise NonFiniteError(
            f"Non-finite {name} from the environment: {array[(env, *dims)]!r} at env={env}"
            + (f", dim={dims}" if dims else "")
            + f", timestep {step}. Training stopped before the policy or any parameter used it; "
            "check the environment (VecCheckNan finds the action that produced it)."
        )


class NonFiniteGuard(BaseCallback):
    """
    Checks, on every step of ``collect_rollouts``, that the env's new observations and rewards are finite, before
    the policy sees them and before the timeout bootstrap adds to the rewards. This is the one check of the env's
    data; the advantages and value targets are checked where they are computed (the λ-return buffer, or
    ``GAETRPO.train`` for any other buffer class), naming the first non-finite input (the values...) if one is.
    Added by ``GAETRPO.learn``.
    """

    def _check_obs(self, obs: np.ndarray | dict[str, np.ndarray], step: int) -> None:
        if isinstance(obs, dict):
            for key, value in obs.items():
                _check(f"observations[{key!r}]", value, step)
        else:
            _check("observations", obs, step)

    def _on_rollout_start(self) -> None:
        if self.model._last_obs is not None:
            self._check_obs(self.model._last_obs, self.num_timesteps)  # type: ignore[arg-type]

    def _on_step(self) -> bool:
        self._check_obs(self.locals["new_obs"], self.num_timesteps)
        _check("rewards", self.locals["rewards"], self.num_timesteps)
        return True
