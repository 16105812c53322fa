"""
λ-return rollout buffers: GAE(γ, λ) advantages (paper §3, Eq. 16) and value targets with their own λ_v
(Eq. 25 for λ_v = 1, the TD(λ) target of the §5 footnote for λ_v < 1).

Boundaries follow SB3's ``collect_rollouts`` conventions:

- ``episode_starts[t + 1] = 1`` means step t ended its episode: the sums stop there;
- a time-limit truncation is bootstrapped *by the collector*, which adds γ V(s_T) to the last reward
  of the episode, so the buffer does not bootstrap it a second time;
- the rollout's last step bootstraps with V of the next observation (``last_values``), unless the
  episode ended there (``dones``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer

__all__ = [
    "ADVANTAGE_ESTIMATORS",
    "LambdaReturnDictRolloutBuffer",
    "LambdaReturnRolloutBuffer",
    "NonFiniteError",
    "check_rollout_outputs",
    "complete_episode_mask",
    "discounted_reward_to_go",
    "lambda_return_advantages",
    "no_value_function_advantages",
]

ADVANTAGE_ESTIMATORS = ("gae", "no_value_function")


class NonFiniteError(ValueError):
    """A NaN or an infinity reached the rollout data; the message says which array and where."""


def _check_finite(name: str, array: np.ndarray, origin: str) -> None:
    if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        where = ", ".join(f"{axis}={int(i)}" for axis, i in zip(("step", "env", "dim"), bad, strict=False))
        raise NonFiniteError(
            f"Non-finite {name} in the rollout buffer at ({where}): {array[tuple(bad)]!r}. "
            f"They come from {origin}. Training stopped before any parameter was updated; "
            "wrap the environment in `VecCheckNan` to find the step that produced it."
        )


_OVERFLOW = "an overflow of float32 (|value| > 3.4e38): rescale the rewards, e.g. with VecNormalize"
_REWARD_ORIGIN = "the environment (or a reward wrapper / the timeout bootstrap)"


def check_rollout_outputs(
    buffer: RolloutBuffer | DictRolloutBuffer, inputs: dict[str, tuple[np.ndarray, str]] | None = None
) -> None:
    """
    Raise :class:`NonFiniteError` if the advantages or value targets of a filled buffer of *any* rollout-buffer
    class hold a NaN or an infinity, after their cast to float32, where a finite float64 sum may overflow. Only then
    are the inputs they were computed from looked at, so that the error names the first non-finite one (the
    rewards, the values...) rather than its consequence: on a finite batch each array is read once.

    :param buffer: a buffer after ``compute_returns_and_advantage`` (before ``get``)
    :param inputs: name -> (array, where it comes from), in the order to report them; default: the rewards
    """
    for name, array in (("advantages", buffer.advantages), ("returns", buffer.returns)):
        if np.isfinite(array).all():
            continue
        for input_name, (input_array, origin) in (inputs or {"rewards": (buffer.rewards, _REWARD_ORIGIN)}).items():
            _check_finite(input_name, input_array, origin)
        _check_finite(name, array, _OVERFLOW)


def lambda_return_advantages(
    rewards: np.ndarray,
    values: np.ndarray,
    episode_starts: np.ndarray,
    last_values: np.ndarray,
    dones: np.ndarray,
    gamma: float,
    lam: float,
) -> np.ndarray:
    """
    Â_t = Σ_l (γλ)^l δ_t+l with δ_t = r_t + γ V(s_t+1) − V(s_t) (Eq. 16), by the backward recursion
    Â_t = δ_t + γλ (1 − done_t) Â_t+1, vectorised over environments.

    λ = 0 gives δ_t (Eq. 21); λ = 1 gives the bootstrapped discounted return minus V(s_t) (Eq. 19).

    :param rewards: (n_steps, n_envs)
    :param values: V(s_t), (n_steps, n_envs)
    :param episode_starts: 1 where s_t is the first state of an episode, (n_steps, n_envs)
    :param last_values: V of the observation after the last step, (n_envs,)
    :param dones: whether the last step ended its episode, (n_envs,)
    :param gamma: discount γ
    :param lam: λ
    :return: advantages, (n_steps, n_envs), float64
    """
    n_steps = rewards.shape[0]
    rewards64 = rewards.astype(np.float64)
    values64 = values.astype(np.float64)
    # next_non_terminal[t] = 0 if step t ended an episode
    next_non_terminal = np.empty_like(values64)
    next_non_terminal[:-1] = 1.0 - episode_starts[1:]
    next_non_terminal[-1] = 1.0 - dones.astype(np.float64)
    next_values = np.empty_like(values64)
    next_values[:-1] = values64[1:]
    next_values[-1] = last_values
    deltas = rewards64 + gamma * next_values * next_non_terminal - values64
    decay = gamma * lam * next_non_terminal
    advantages = np.empty_like(values64)
    last = np.zeros(rewards.shape[1:], dtype=np.float64)
    for step in reversed(range(n_steps)):
        last = deltas[step] + decay[step] * last
        advantages[step] = last
    return advantages


def discounted_reward_to_go(rewards: np.ndarray, episode_starts: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """
    Σ_l γ^l r_t+l up to the end of the episode or of the rollout, without any value function
    (the λ = 1 recursion with V ≡ 0).

    :param rewards: (n_steps, n_envs)
    :param episode_starts: (n_steps, n_envs)
    :param dones: (n_envs,)
    :param gamma: discount γ
    :return: (n_steps, n_envs), float64
    """
    zeros = np.zeros_like(rewards, dtype=np.float64)
    return lambda_return_advantages(rewards, zeros, episode_starts, zeros[0], dones, gamma, 1.0)


def complete_episode_mask(episode_starts: np.ndarray, dones: np.ndarray) -> np.ndarray:
    """
    Which samples belong to an episode that ends inside the rollout (by termination or truncation), so that
    their reward-to-go is the episode's whole remaining return; the rest is the segment cut at the rollout's
    end, whose return is unknown.

    :param episode_starts: (n_steps, n_envs)
    :param dones: whether the last step ended its episode, (n_envs,)
    :return: boolean mask, (n_steps, n_envs)
    """
    n_steps = episode_starts.shape[0]
    complete = np.empty(episode_starts.shape, dtype=bool)
    ended = np.asarray(dones, dtype=bool).reshape(episode_starts.shape[1:])
    for step in reversed(range(n_steps)):
        complete[step] = ended
        ended = ended | (episode_starts[step] > 0)  # step - 1 ended its episode, or an end lies after it
    return complete


def no_value_function_advantages(
    rewards: np.ndarray, episode_starts: np.ndarray, dones: np.ndarray, timesteps: np.ndarray, gamma: float
) -> tuple[np.ndarray, np.ndarray]:
    """
    The paper's "no value function" estimator: discounted reward-to-go R_n minus a time-dependent baseline, built
    from the samples whose episode ends inside the rollout only.

    The baseline of a sample is the *leave-one-out* mean of the reward-to-go of the other such samples at the same
    episode timestep, b_n = (S_t − R_n) / (c_t − 1), so that a sample never baselines itself (and the advantages at
    each timestep sum to zero). A sample of the segment cut at the rollout's end, or one with no other sample at
    its timestep, gets advantage 0: it contributes nothing to the gradient (masked, not carried over).

    :param rewards: (n_steps, n_envs)
    :param episode_starts: (n_steps, n_envs)
    :param dones: (n_envs,)
    :param timesteps: index of each sample within its episode, (n_steps, n_envs)
    :param gamma: discount γ
    :return: (advantages, reward-to-go), both (n_steps, n_envs), float64; the mask is where advantages may be
        nonzero: :func:`complete_episode_mask` and at least two samples at the timestep
    """
    reward_to_go = discounted_reward_to_go(rewards, episode_starts, dones, gamma)
    complete = complete_episode_mask(episode_starts, dones)
    flat_t = timesteps.reshape(-1).astype(np.int64)
    weights = complete.reshape(-1).astype(np.float64)
    sums = np.bincount(flat_t, weights=reward_to_go.reshape(-1) * weights)[flat_t].reshape(rewards.shape)
    counts = np.bincount(flat_t, weights=weights)[flat_t].reshape(rewards.shape)
    usable = complete & (counts >= 2)
    baseline = np.where(usable, (sums - reward_to_go) / np.maximum(counts - 1, 1), 0.0)
    return np.where(usable, reward_to_go - baseline, 0.0), reward_to_go


class _LambdaReturnMixin:
    """Shared by the Box and Dict buffers: λ-returns, episode timesteps, finite checks."""

    buffer_size: int
    n_envs: int
    gamma: float
    gae_lambda: float
    rewards: np.ndarray
    values: np.ndarray
    episode_starts: np.ndarray
    advantages: np.ndarray
    returns: np.ndarray
    timesteps: np.ndarray
    pos: int

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1.0,
        gamma: float = 0.99,
        n_envs: int = 1,
        vf_lambda: float | None = 1.0,
        advantage_estimator: str = "gae",
    ):
        if advantage_estimator not in ADVANTAGE_ESTIMATORS:
            raise ValueError(f"advantage_estimator must be one of {ADVANTAGE_ESTIMATORS}, got {advantage_estimator!r}")
        self.vf_lambda = vf_lambda
        self.advantage_estimator = advantage_estimator
        # the next class in the MRO is SB3's RolloutBuffer or DictRolloutBuffer
        super().__init__(  # type: ignore[call-arg]
            buffer_size, observation_space, action_space, device, gae_lambda=gae_lambda, gamma=gamma, n_envs=n_envs
        )

    def reset(self) -> None:
        super().reset()  # type: ignore[misc]
        self.timesteps = np.zeros((self.buffer_size, self.n_envs), dtype=np.int64)
        if not hasattr(self, "_episode_step"):
            # Carried across rollouts: an episode may continue from one batch into the next.
            self._episode_step = np.zeros(self.n_envs, dtype=np.int64)

    def add(self, obs: Any, action: np.ndarray, reward: np.ndarray, episode_start: np.ndarray, *args: Any) -> None:
        """SB3's ``add`` (value and log-probability follow), plus the index of each sample within its episode."""
        self.record_episode_steps(episode_start)
        super().add(obs, action, reward, episode_start, *args)  # type: ignore[misc]

    def record_episode_steps(self, episode_start: np.ndarray) -> None:
        """Store, for the row ``pos`` about to be written, the index of each env's sample within its episode."""
        starts = np.asarray(episode_start, dtype=bool).reshape(self.n_envs)
        self._episode_step[starts] = 0
        self.timesteps[self.pos] = self._episode_step
        self._episode_step += 1

    def record_episode_steps_batch(self, n_steps: int) -> None:
        """:meth:`record_episode_steps` for rows ``0 .. n_steps - 1`` at once, from the stored ``episode_starts``."""
        steps = np.arange(n_steps)[:, None]
        last_start = np.maximum.accumulate(np.where(self.episode_starts[:n_steps] > 0, steps, -1), axis=0)
        self.timesteps[:n_steps] = np.where(last_start >= 0, steps - last_start, self._episode_step + steps)
        if n_steps:
            self._episode_step = self.timesteps[n_steps - 1] + 1

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """
        Fill ``advantages`` (GAE(γ, λ), Eq. 16, or the "no value function" estimator) and ``returns``
        (the value targets: TD(λ_v) λ-returns; λ_v = 1 is the Monte-Carlo target of Eq. 25).

        :param last_values: V of the observation after the last step, one per env
        :param dones: whether the last step ended its episode, one per env
        """
        last = last_values.clone().cpu().numpy().reshape(-1).astype(np.float64)
        # the inputs are looked at only if an output is not finite (check_rollout_outputs); the observations and
        # rewards are checked where they enter, at each step of the collection (sb3_gae.common.nan_guard)
        self._inputs = {
            "rewards": (self.rewards, _REWARD_ORIGIN),
            "values": (self.values, "the value network evaluated during collection"),
            "last_values": (last[None], "the value network evaluated on the last observation"),
        }

        vf_lambda = self.gae_lambda if self.vf_lambda is None else self.vf_lambda
        if self.advantage_estimator == "no_value_function":
            # Reward-to-go minus the leave-one-out mean at the same timestep, complete episodes only.
            advantages, reward_to_go = no_value_function_advantages(
                self.rewards, self.episode_starts, dones, self.timesteps, self.gamma
            )
            self.advantages = advantages.astype(np.float32)
            self.returns = reward_to_go.astype(np.float32)
            self._check_outputs()
            return
        advantages = lambda_return_advantages(
            self.rewards, self.values, self.episode_starts, last, dones, self.gamma, self.gae_lambda
        )
        self.advantages = advantages.astype(np.float32)
        if vf_lambda == self.gae_lambda:
            target_advantages = advantages
        else:
            target_advantages = lambda_return_advantages(
                self.rewards, self.values, self.episode_starts, last, dones, self.gamma, vf_lambda
            )
        # TD(λ_v) target: V_old(s_t) + Σ (γλ_v)^l δ_t+l (§5 footnote); λ_v = 1 telescopes to Eq. 25's return.
        self.returns = (target_advantages + self.values).astype(np.float32)
        self._check_outputs()

    def _check_outputs(self) -> None:
        check_rollout_outputs(self, self._inputs)  # type: ignore[arg-type]


class LambdaReturnRolloutBuffer(_LambdaReturnMixin, RolloutBuffer):
    """
    Rollout buffer with GAE(γ, λ) advantages and TD(λ_v) value targets (paper §3 and §5).

    :param buffer_size: number of steps per environment
    :param observation_space: observation space
    :param action_space: action space
    :param device: PyTorch device
    :param gae_lambda: λ of the advantages (Eq. 16)
    :param gamma: discount factor γ
    :param n_envs: number of parallel environments
    :param vf_lambda: λ_v of the value targets; 1.0 is the Monte-Carlo target of Eq. 25, ``None`` uses ``gae_lambda``
    :param advantage_estimator: ``"gae"``, or ``"no_value_function"`` (discounted reward-to-go minus the
        batch-mean return at the same episode timestep)
    """


class LambdaReturnDictRolloutBuffer(_LambdaReturnMixin, DictRolloutBuffer):
    """
    Dict-observation twin of :class:`LambdaReturnRolloutBuffer` (same parameters).
    """
