"""Stop training at the first non-finite observation or reward, naming it, before the policy sees it."""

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
    Checks, on every step of ``collect_rollouts``, that the new observations are finite before the policy sees
    them (rewards, values and timeout bootstraps are checked by the λ-return buffer, and rewards, advantages
    and targets of any buffer class by ``GAETRPO.train``, before any update). Added by ``GAETRPO.learn``.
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
        # rewards are checked once, at the rollout's end (nothing uses them before); observations here, before
        # the policy sees them
        self._check_obs(self.locals["new_obs"], self.num_timesteps)
        return True
