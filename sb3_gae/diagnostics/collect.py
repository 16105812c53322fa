"""
The rollouts of the gradient diagnostics: one stream of batches from the current stochastic policy, with the
raw rewards, the observations that ended an episode by a time limit and the episode timestep of every sample
(:class:`Rollout`), collected by :class:`RolloutCollector`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

__all__ = ["Rollout", "RolloutCollector", "as_vec_env", "collect_batches"]


@dataclass
class Rollout:
    """
    One batch collected with the current policy, in SB3's (n_steps, n_envs, ...) layout.

    ``rewards`` are the environment's rewards with *no* timeout bootstrap (unlike SB3's ``collect_rollouts``,
    which folds γ V(s_T) into them): the bootstrap depends on γ and on the value function, so it is added per
    γ by :func:`estimator_advantages` from ``timeout_observations``.

    :param observations: the observation each action was taken in, (n_steps, n_envs, *obs_shape)
    :param actions: the sampled (unclipped) actions, (n_steps, n_envs, *action_shape)
    :param rewards: raw rewards, (n_steps, n_envs)
    :param episode_starts: 1 where the observation is the first of an episode, (n_steps, n_envs)
    :param timesteps: index of each sample within its episode, (n_steps, n_envs)
    :param last_observations: the observation after the last step, (n_envs, *obs_shape)
    :param dones: whether the last step ended its episode, (n_envs,)
    :param timeout_steps: step index of every time-limit truncation, (M,)
    :param timeout_envs: env index of every time-limit truncation, (M,)
    :param timeout_observations: the observation the episode was truncated in, (M, *obs_shape)
    :param episode_returns: undiscounted returns of the episodes that ended in this batch
    :param episode_lengths: lengths of the episodes that ended in this batch
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    episode_starts: np.ndarray
    timesteps: np.ndarray
    last_observations: np.ndarray
    dones: np.ndarray
    timeout_steps: np.ndarray
    timeout_envs: np.ndarray
    timeout_observations: np.ndarray
    episode_returns: list[float] = field(default_factory=list)
    episode_lengths: list[int] = field(default_factory=list)

    @property
    def n_steps(self) -> int:
        return int(self.rewards.shape[0])

    @property
    def n_envs(self) -> int:
        return int(self.rewards.shape[1])

    def flat_observations(self, steps: slice = slice(None)) -> np.ndarray:
        obs = self.observations[steps]
        return obs.reshape(-1, *obs.shape[2:])

    def flat_actions(self, steps: slice = slice(None)) -> np.ndarray:
        actions = self.actions[steps]
        return actions.reshape(-1, *actions.shape[2:])


class RolloutCollector:
    """
    Drives a ``VecEnv`` with a policy's stochastic actions and cuts the stream into :class:`Rollout` batches.
    The stream continues across calls (an episode may run from one batch into the next, as in training).

    :param policy: an SB3 ``ActorCriticPolicy``
    :param env: the environment, already vectorised
    :param seed: seed of the environments (``None``: leave them as they are)
    """

    def __init__(self, policy: ActorCriticPolicy, env: VecEnv, seed: int | None = None):
        if isinstance(env.observation_space, spaces.Dict):
            raise NotImplementedError("gradient diagnostics support array observations only, not Dict spaces")
        self.policy = policy
        self.env = env
        if seed is not None:
            env.seed(seed)
        self._obs = np.asarray(env.reset())
        self._episode_starts = np.ones(env.num_envs, dtype=bool)
        self._episode_step = np.zeros(env.num_envs, dtype=np.int64)
        self._episode_return = np.zeros(env.num_envs, dtype=np.float64)
        #: environment steps taken so far, summed over the environments
        self.total_steps = 0

    def _env_actions(self, actions: np.ndarray) -> np.ndarray:
        space = self.env.action_space
        if isinstance(space, spaces.Box):
            if self.policy.squash_output:
                return self.policy.unscale_action(actions)
            return np.clip(actions, space.low, space.high)
        return actions

    def collect(self, n_steps: int) -> Rollout:
        """
        :param n_steps: steps per environment
        :return: the batch
        """
        env, policy = self.env, self.policy
        n_envs = env.num_envs
        obs_shape = self._obs.shape[1:]
        action_shape = env.action_space.shape or ()
        observations = np.empty((n_steps, n_envs, *obs_shape), dtype=self._obs.dtype)
        actions: np.ndarray | None = None
        rewards = np.empty((n_steps, n_envs), dtype=np.float64)
        episode_starts = np.empty((n_steps, n_envs), dtype=np.float32)
        timesteps = np.empty((n_steps, n_envs), dtype=np.int64)
        timeout_steps: list[int] = []
        timeout_envs: list[int] = []
        timeout_obs: list[np.ndarray] = []
        episode_returns: list[float] = []
        episode_lengths: list[int] = []
        policy.set_training_mode(False)
        for step in range(n_steps):
            with th.no_grad():
                distribution = policy.get_distribution(obs_as_tensor(self._obs, policy.device))
                sampled = distribution.get_actions(deterministic=False).cpu().numpy()
            sampled = sampled.reshape((n_envs, *action_shape))
            if actions is None:
                actions = np.empty((n_steps, n_envs, *action_shape), dtype=sampled.dtype)
            new_obs, step_rewards, dones, infos = env.step(self._env_actions(sampled))
            self.total_steps += n_envs
            observations[step] = self._obs
            actions[step] = sampled
            rewards[step] = step_rewards
            episode_starts[step] = self._episode_starts
            timesteps[step] = self._episode_step
            self._episode_return += step_rewards
            self._episode_step += 1
            for idx in np.flatnonzero(dones):
                info = infos[idx]
                if info.get("TimeLimit.truncated", False) and info.get("terminal_observation") is not None:
                    timeout_steps.append(step)
                    timeout_envs.append(int(idx))
                    timeout_obs.append(np.asarray(info["terminal_observation"]))
                episode_returns.append(float(self._episode_return[idx]))
                episode_lengths.append(int(self._episode_step[idx]))
                self._episode_return[idx] = 0.0
                self._episode_step[idx] = 0
            self._obs = np.asarray(new_obs)
            self._episode_starts = np.asarray(dones, dtype=bool)
        assert actions is not None, "n_steps must be at least 1"
        return Rollout(
            observations=observations,
            actions=actions,
            rewards=rewards,
            episode_starts=episode_starts,
            timesteps=timesteps,
            last_observations=self._obs.copy(),
            dones=self._episode_starts.copy(),
            timeout_steps=np.asarray(timeout_steps, dtype=np.int64),
            timeout_envs=np.asarray(timeout_envs, dtype=np.int64),
            timeout_observations=(np.stack(timeout_obs) if timeout_obs else np.empty((0, *obs_shape), dtype=self._obs.dtype)),
            episode_returns=episode_returns,
            episode_lengths=episode_lengths,
        )


def as_vec_env(model: OnPolicyAlgorithm, env: VecEnv | gym.Env | str | None, n_envs: int, seed: int | None) -> VecEnv:
    """
    The environment to measure on, vectorised.

    :param model: the model, whose own environment is used when ``env`` is None
    :param env: a ``VecEnv``, an env, an id for ``make_vec_env``, or None
    :param n_envs: environments when ``env`` is an id
    :param seed: seed of ``make_vec_env``
    :return: the ``VecEnv``
    """
    if env is None:
        env = model.get_env()
        if env is None:
            raise ValueError("the model has no environment: pass env")
    if isinstance(env, VecEnv):
        return env
    if isinstance(env, str):
        return make_vec_env(env, n_envs=n_envs, seed=seed)
    return make_vec_env(lambda: env, n_envs=1, seed=seed)


def collect_batches(
    policy: ActorCriticPolicy,
    env: VecEnv,
    seed: int | None,
    reference_steps: int,
    n_steps: int,
    n_batches: int,
    verbose: int = 0,
) -> tuple[RolloutCollector, Rollout, list[Rollout]]:
    """
    One stream, the reference rollout first, then ``n_batches`` batches. The sampling is seeded without
    disturbing the caller's torch RNG, and a ``VecNormalize`` does not move its running statistics meanwhile.

    :param policy: the policy
    :param env: the environment
    :param seed: seed of the environments and of the action sampling (``None``: leave both as they are)
    :param reference_steps: steps per environment of the reference rollout
    :param n_steps: steps per environment of each batch
    :param n_batches: the number of batches
    :param verbose: 1 prints how many steps took how long
    :return: the collector (its ``total_steps``), the reference rollout and the batches
    """
    start_time = time.perf_counter()
    normalizer = env if isinstance(env, VecNormalize) else None
    was_training = normalizer.training if normalizer is not None else False
    if normalizer is not None:
        normalizer.training = False  # measure, don't move the running statistics
    with th.random.fork_rng(devices=[]):
        if seed is not None:
            th.manual_seed(seed)
        collector = RolloutCollector(policy, env, seed)
        reference_rollout = collector.collect(reference_steps)
        rollouts = [collector.collect(n_steps) for _ in range(n_batches)]
    if normalizer is not None:
        normalizer.training = was_training
    if verbose:
        print(f"collected {collector.total_steps} steps in {time.perf_counter() - start_time:.1f} s")
    return collector, reference_rollout, rollouts
