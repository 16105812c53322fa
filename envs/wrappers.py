"""
Cost shaping (paper §4, Eq. 22) as a Gymnasium wrapper.

The paper writes the shaping transformation for costs, c̃(s, a, s') = c(s, a, s') + γ Φ(s') − Φ(s); for
rewards (negated costs) with a potential Φ on the reward scale it reads r̃ = r + γ Φ(s') − Φ(s). It leaves
the advantage function of every policy unchanged (Ng et al.): GAE with V on the original rewards equals GAE
with V − Φ on the shaped ones. Φ = V^π turns the response function into an immediate one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

__all__ = ["PotentialShaping"]


class PotentialShaping(gym.Wrapper):
    """
    Shape the reward with a potential Φ: r̃_t = r_t + γ Φ(s_t+1) − Φ(s_t) (paper Eq. 22, with rewards).

    ``info`` keeps the unshaped reward (``"unshaped_reward"``) and the shaping term (``"shaping"``), so a run
    trained on shaped rewards can report the true ones.

    Over an episode s_0 … s_T the discounted shaped return telescopes to
    Σ γ^t r̃_t = Σ γ^t r_t − Φ(s_0) + γ^T Φ(s_T); with ``zero_terminal_potential`` (the default) the
    potential of a *terminal* state is 0, as for the absorbing state of an episodic task, so a terminated
    episode's shaped return is the original one minus Φ(s_0). Truncated episodes keep Φ(s_T).

    :param env: the environment
    :param potential: Φ, a callable from an observation to a float (for example the value function of a
        trained model: ``sb3_gae.value_potential(model)``)
    :param gamma: the discount γ of the shaping (use the algorithm's)
    :param zero_terminal_potential: use Φ = 0 for terminal states (not for truncated ones)
    """

    def __init__(
        self,
        env: gym.Env,
        potential: Callable[[Any], SupportsFloat],
        gamma: float = 0.99,
        zero_terminal_potential: bool = True,
    ):
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        if not callable(potential):
            raise TypeError(f"potential must be a callable from an observation to a float, got {type(potential).__name__}")
        super().__init__(env)
        self.potential = potential
        self.gamma = gamma
        self.zero_terminal_potential = zero_terminal_potential
        self._last_potential = 0.0

    def _phi(self, obs: Any) -> float:
        value = float(self.potential(obs))
        if not np.isfinite(value):
            raise ValueError(f"the potential returned a non-finite value {value!r}")
        return value

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_potential = self._phi(obs)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        next_potential = 0.0 if (terminated and self.zero_terminal_potential) else self._phi(obs)
        shaping = self.gamma * next_potential - self._last_potential
        self._last_potential = next_potential
        info = {**info, "unshaped_reward": float(reward), "shaping": shaping}
        return obs, float(reward) + shaping, terminated, truncated, info
