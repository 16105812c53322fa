"""
The diagnostics during training, from the batch at hand: :func:`advantage_statistics` (GAE for several λ on the
same rewards and values) and :class:`GAEDiagnosticsCallback`, which logs them under ``diagnostics/…``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_gae.common.buffers import lambda_return_advantages
from sb3_gae.common.policies import actor_critic_parameters
from sb3_gae.diagnostics.estimate import _check_grid, _cosine, policy_gradients

__all__ = ["GAEDiagnosticsCallback", "advantage_statistics"]


def advantage_statistics(
    rewards: np.ndarray,
    values: np.ndarray,
    episode_starts: np.ndarray,
    last_values: np.ndarray,
    dones: np.ndarray,
    gamma: float,
    lambdas: Iterable[float],
    current_advantages: np.ndarray,
) -> dict[str, float]:
    """
    The cheap part of the diagnostic, from one batch: GAE(γ, λ) advantages for several λ (Eq. 16, recomputed
    from the same rewards and values) and how they differ from the advantages in use.

    :param rewards: the batch's rewards as the buffer holds them (timeouts already bootstrapped), (n_steps, n_envs)
    :param values: V(s_t), (n_steps, n_envs)
    :param episode_starts: (n_steps, n_envs)
    :param last_values: V of the observation after the last step, (n_envs,)
    :param dones: whether the last step ended its episode, (n_envs,)
    :param gamma: discount γ
    :param lambdas: the λ grid
    :param current_advantages: the advantages the algorithm uses, (n_steps, n_envs)
    :return: ``adv_std_lam{λ}``, ``adv_mean_lam{λ}``, ``adv_corr_lam{λ}`` (Pearson correlation with the current
        advantages), ``adv_spread`` (mean over samples of the standard deviation across the λ grid) and
        ``adv_spread_rel`` (the same divided by the standard deviation of the current advantages)
    """
    current = np.asarray(current_advantages, dtype=np.float64).ravel()
    stack = []
    stats: dict[str, float] = {}
    for lam in lambdas:
        adv = lambda_return_advantages(rewards, values, episode_starts, last_values, dones, gamma, float(lam))
        flat = adv.ravel()
        stack.append(flat)
        stats[f"adv_std_lam{lam:g}"] = float(flat.std())
        stats[f"adv_mean_lam{lam:g}"] = float(flat.mean())
        if flat.std() > 0 and current.std() > 0:
            stats[f"adv_corr_lam{lam:g}"] = float(np.corrcoef(flat, current)[0, 1])
        else:
            stats[f"adv_corr_lam{lam:g}"] = float("nan")
    spread = float(np.stack(stack).std(axis=0).mean()) if len(stack) > 1 else 0.0
    stats["adv_spread"] = spread
    stats["adv_spread_rel"] = spread / float(current.std()) if current.std() > 0 else float("nan")
    return stats


class GAEDiagnosticsCallback(BaseCallback):
    """
    Every ``every_n_iterations`` rollouts (the first included), recompute the batch's advantages for several λ
    (:func:`advantage_statistics`) and, with ``gradients=True``, the policy gradient of Eq. 17 of each,
    and log under ``diagnostics/…``:

    - ``adv_std_lam{λ}``, ``adv_mean_lam{λ}``, ``adv_corr_lam{λ}`` (correlation with the advantages in use),
      ``adv_spread``, ``adv_spread_rel``;
    - ``grad_cos_lam{λ}``: cosine between the λ gradient and the gradient of the advantages in use, and
      ``grad_norm_ratio_lam{λ}``: ‖g_λ‖ / ‖g_in use‖ (per-sample mean, no standardisation).

    Works with any model whose rollout buffer is an SB3 ``RolloutBuffer`` (``GAETRPO``, ``PPO``, ``A2C``, ``TRPO``);
    needs no extra environment step.

    :param every_n_iterations: how often (in rollouts)
    :param lambdas: the λ grid
    :param gradients: also compute the gradients (one backward pass per λ on the batch)
    :param verbose: verbosity
    """

    def __init__(
        self,
        every_n_iterations: int = 1,
        lambdas: Iterable[float] = (0.0, 0.5, 0.9, 0.95, 0.99, 1.0),
        gradients: bool = True,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if every_n_iterations < 1:
            raise ValueError(f"every_n_iterations must be at least 1, got {every_n_iterations}")
        self.every_n_iterations = every_n_iterations
        self.lambdas = _check_grid("lambdas", lambdas, 0.0, 1.0)
        self.gradients = gradients
        self._iteration = 0
        #: the statistics logged last (for inspection)
        self.last_stats: dict[str, float] = {}

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self._iteration += 1
        if (self._iteration - 1) % self.every_n_iterations:
            return
        model = self.model
        if not isinstance(model, OnPolicyAlgorithm) or "values" not in self.locals or "dones" not in self.locals:
            return
        buffer = model.rollout_buffer
        last_values = self.locals["values"]
        last_values = last_values.detach().cpu().numpy() if isinstance(last_values, th.Tensor) else np.asarray(last_values)
        last_values = last_values.reshape(-1).astype(np.float64)
        dones = np.asarray(self.locals["dones"], dtype=np.float64).reshape(-1)
        gamma = float(model.gamma)
        stats = advantage_statistics(
            buffer.rewards, buffer.values, buffer.episode_starts, last_values, dones, gamma, self.lambdas, buffer.advantages
        )
        policy = model.policy
        if self.gradients and isinstance(policy, ActorCriticPolicy) and not isinstance(buffer.observations, dict):
            weights: dict[Any, np.ndarray] = {"current": buffer.advantages}
            for lam in self.lambdas:
                weights[lam] = lambda_return_advantages(
                    buffer.rewards, buffer.values, buffer.episode_starts, last_values, dones, gamma, lam
                )
            obs = buffer.observations.reshape(-1, *buffer.observations.shape[2:])
            actions = buffer.actions.reshape(-1, *buffer.actions.shape[2:])
            actor_params, _ = actor_critic_parameters(policy)
            grads = policy_gradients(policy, actor_params, obs, actions, weights)
            current_norm = float(np.linalg.norm(grads["current"]))
            for lam in self.lambdas:
                stats[f"grad_cos_lam{lam:g}"] = _cosine(grads[lam], grads["current"])
                norm = float(np.linalg.norm(grads[lam]))
                stats[f"grad_norm_ratio_lam{lam:g}"] = norm / current_norm if current_norm > 0 else float("nan")
        for key, value in stats.items():
            self.logger.record(f"diagnostics/{key}", value)
        self.last_stats = stats
