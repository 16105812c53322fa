"""
Bias and variance of the policy-gradient estimator as a function of λ and γ (paper §2–4).

The paper's thesis is a trade-off: λ < 1 lowers the variance of the gradient estimate and adds bias only
where the value function is wrong; γ < 1 adds bias whatever the value function. This module measures it
for a given policy and value function on the user's own environment:

1. collect one large *reference* rollout and then ``K`` independent batches with the current (stochastic)
   policy, storing the raw rewards, the observations that ended an episode by a time limit, and the
   episode timestep of every sample;
2. for every γ of a grid and every λ of a grid, recompute the advantages of Eq. 16 from the *same* stored
   batches (a paired design: only the estimator changes between λs, never the data), plus the paper's
   "no value function" estimator (discounted reward-to-go minus the leave-one-out mean return at the same
   episode timestep, from the episodes that end inside the batch; the cut episode gets advantage 0);
3. estimate the policy gradient of Eq. 17 with each of them, w.r.t. the actor parameters only::

       ĝ = (1/N) Σ_n Â_n ∇_θ log π_θ(a_n | s_n),   N = n_steps · n_envs samples of one batch

   (a per-sample mean, *without* advantage standardisation: the gradient of GAETRPO's surrogate at θ_old
   with ``normalize_advantage=False``; for batches of whole episodes it is Eq. 17's per-trajectory sum
   divided by the mean episode length);
4. compare the ``K`` estimates with the reference gradient, the λ = 1 estimate on the reference rollout
   (inside an episode its V terms telescope away; time-limit truncations and the rollout's end are
   bootstrapped with V, so it is unbiased for g^γ of Eq. 9 only as far as those bootstraps are right), and
   report their variance, squared bias, mean squared error and cosine similarity.

The same machinery runs cheaply during training as :class:`GAEDiagnosticsCallback`, and from the command
line as ``sb3-gae gradient-diagnostics`` (or ``python -m sb3_gae.diagnostics``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from torch import nn

from sb3_gae.common.buffers import lambda_return_advantages, no_value_function_advantages
from sb3_gae.common.policies import actor_critic_parameters

__all__ = [
    "DEFAULT_LAMBDAS",
    "GAEDiagnosticsCallback",
    "GradientDiagnostics",
    "Rollout",
    "RolloutCollector",
    "advantage_statistics",
    "estimator_advantages",
    "gradient_diagnostics",
    "main",
    "plot_diagnostics",
    "plot_table",
    "policy_gradients",
    "read_table",
    "write_diagnostics",
]

#: λ grid of the CLI and of :func:`gradient_diagnostics`: both limiting cases, dense near 1 (paper §6)
DEFAULT_LAMBDAS: tuple[float, ...] = (0.0, 0.5, 0.8, 0.9, 0.95, 0.97, 0.99, 1.0)

#: a user-supplied value function: ``value_fn(observations, gamma)`` → V^γ of each observation, shape (batch,)
ValueFunction = Callable[[np.ndarray, float], np.ndarray]

GAE = "gae"
NO_VALUE_FUNCTION = "no_value_function"

#: the columns of the summary table (``diagnostics.csv``), in order; ``docs/diagnostics.md`` explains each
COLUMNS: tuple[str, ...] = (
    "gamma",
    "estimator",
    "lam",
    "n_batches",
    "batch_size",
    "variance",
    "bias2",
    "mse",
    "bias2_raw",
    "bias2_floor",
    "mse_raw",
    "bias_z2",
    "cosine",
    "cosine_batch",
    "ref_norm2",
    "mean_norm2",
    "rel_variance",
    "rel_bias2",
    "rel_mse",
    "gamma_ref",
    "cosine_gamma_ref",
    "vf_explained_variance",
)


# ---------------------------------------------------------------------------------------------- collection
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


# ---------------------------------------------------------------------------------------------- estimators
@dataclass
class _Values:
    values: np.ndarray  # V(s_t), (n_steps, n_envs)
    last_values: np.ndarray  # V of the observation after the last step, (n_envs,)
    timeout_values: np.ndarray  # V(s_T) of every truncation, (M,)


def _critic_values(policy: ActorCriticPolicy, observations: np.ndarray, chunk: int = 65536) -> np.ndarray:
    out = np.empty(len(observations), dtype=np.float64)
    with th.no_grad():
        for start in range(0, len(observations), chunk):
            obs = obs_as_tensor(observations[start : start + chunk], policy.device)
            out[start : start + chunk] = policy.predict_values(obs).flatten().cpu().numpy()  # type: ignore[arg-type]
    return out


def _rollout_values(rollout: Rollout, value_of: Callable[[np.ndarray], np.ndarray]) -> _Values:
    values = np.asarray(value_of(rollout.flat_observations()), dtype=np.float64).reshape(rollout.n_steps, rollout.n_envs)
    last_values = np.asarray(value_of(rollout.last_observations), dtype=np.float64).reshape(rollout.n_envs)
    if len(rollout.timeout_observations):
        timeout_values = np.asarray(value_of(rollout.timeout_observations), dtype=np.float64).reshape(-1)
    else:
        timeout_values = np.zeros(0)
    return _Values(values, last_values, timeout_values)


def estimator_advantages(
    rollout: Rollout,
    values: np.ndarray | None,
    last_values: np.ndarray | None,
    timeout_values: np.ndarray | None,
    gamma: float,
    lam: float | None,
) -> np.ndarray:
    """
    Advantages of one estimator on a stored batch.

    - ``lam`` a number: GAE(γ, λ) (Eq. 16) with the given V; each time-limit truncation adds γ V(s_T) to the
      episode's last reward, exactly once, as SB3's ``collect_rollouts`` does, and the batch's end bootstraps
      with V of the next observation. The recursion is :func:`~sb3_gae.common.buffers.lambda_return_advantages`.
    - ``lam=None``: the "no value function" estimator, discounted reward-to-go (no bootstrap anywhere, V ≡ 0)
      minus the leave-one-out mean return at the same episode timestep, from the episodes that end inside the
      batch only; the segment cut at the batch's end gets advantage 0
      (:func:`~sb3_gae.common.buffers.no_value_function_advantages`).

    :param rollout: the stored batch
    :param values: V(s_t), (n_steps, n_envs); unused for ``lam=None``
    :param last_values: V of the observation after the last step, (n_envs,)
    :param timeout_values: V(s_T) of every truncation in ``rollout``, (M,)
    :param gamma: discount γ
    :param lam: λ, or ``None`` for the "no value function" estimator
    :return: advantages, (n_steps, n_envs), float64
    """
    if lam is None:
        advantages, _ = no_value_function_advantages(
            rollout.rewards, rollout.episode_starts, rollout.dones, rollout.timesteps, gamma
        )
        return advantages
    assert values is not None and last_values is not None and timeout_values is not None
    rewards = rollout.rewards.copy()
    np.add.at(rewards, (rollout.timeout_steps, rollout.timeout_envs), gamma * timeout_values)
    return lambda_return_advantages(
        rewards, values, rollout.episode_starts, last_values, rollout.dones.astype(np.float64), gamma, lam
    )


def _action_tensor(policy: ActorCriticPolicy, actions: np.ndarray) -> th.Tensor:
    tensor = th.as_tensor(actions, device=policy.device)
    if isinstance(policy.action_space, spaces.Discrete):
        return tensor.long().flatten()
    if isinstance(policy.action_space, spaces.MultiDiscrete):
        return tensor.long()
    return tensor.float()


def policy_gradients(
    policy: ActorCriticPolicy,
    params: Sequence[nn.Parameter],
    observations: np.ndarray,
    actions: np.ndarray,
    weights: Mapping[Any, np.ndarray],
) -> dict[Any, np.ndarray]:
    """
    ĝ = (1/N) Σ_n w_n ∇_θ log π_θ(a_n | s_n) for several weight vectors on one batch (Eq. 17 with w = Â):
    one forward pass, one backward pass per weight vector.

    :param policy: the policy
    :param params: the parameters to differentiate (the actor's)
    :param observations: (N, *obs_shape)
    :param actions: (N, *action_shape)
    :param weights: named weight vectors, each (N,) (or any shape with N elements, flattened in C order)
    :return: the flat gradient of each, float64, in the order of ``params``
    """
    obs_tensor = obs_as_tensor(observations, policy.device)
    log_prob = policy.get_distribution(obs_tensor).log_prob(_action_tensor(policy, actions))  # type: ignore[arg-type]
    n = log_prob.shape[0]
    out: dict[Any, np.ndarray] = {}
    keys = list(weights)
    for i, key in enumerate(keys):
        w = th.as_tensor(np.asarray(weights[key]).reshape(-1), dtype=log_prob.dtype, device=log_prob.device)
        if w.shape[0] != n:
            raise ValueError(f"weights[{key!r}] has {w.shape[0]} elements for {n} samples")
        grads = th.autograd.grad((w * log_prob).sum() / n, list(params), retain_graph=i < len(keys) - 1, allow_unused=True)
        flat = [
            (g if g is not None else th.zeros_like(p)).detach().reshape(-1).double()
            for g, p in zip(grads, params, strict=True)
        ]
        out[key] = th.cat(flat).cpu().numpy()
    return out


# ---------------------------------------------------------------------------------------------- the diagnostic
@dataclass
class GradientDiagnostics:
    """
    What :func:`gradient_diagnostics` measured.

    :param rows: the summary table, one dict per (γ, estimator, λ), keys :data:`COLUMNS`
    :param parameter_rows: the variance and squared bias split by actor parameter tensor
    :param metadata: the settings and the batch statistics (JSON-serialisable)
    :param batch_gradients: the K gradient estimates of every (estimator, γ, λ) key, (K, P)
    :param reference: the reference gradient of every γ, (P,)
    :param reference_variance: the squared standard error of each reference component, (P,) per γ
    :param reference_rollout: the reference batch
    :param rollouts: the K batches, shared by every estimator
    """

    rows: list[dict[str, Any]]
    parameter_rows: list[dict[str, Any]]
    metadata: dict[str, Any]
    batch_gradients: dict[tuple[str, float, float | None], np.ndarray]
    reference: dict[float, np.ndarray]
    reference_variance: dict[float, np.ndarray]
    reference_rollout: Rollout
    rollouts: list[Rollout]

    def row(self, gamma: float, lam: float | None) -> dict[str, Any]:
        """The table row of one estimator (``lam=None``: "no value function")."""
        estimator = NO_VALUE_FUNCTION if lam is None else GAE
        for row in self.rows:
            if row["gamma"] == gamma and row["estimator"] == estimator and (lam is None or row["lam"] == lam):
                return row
        raise KeyError((gamma, lam))


def _check_grid(name: str, values: Iterable[float], low: float, high: float, low_open: bool = False) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not out:
        raise ValueError(f"{name} must not be empty")
    for v in out:
        if not (math.isfinite(v) and (v > low if low_open else v >= low) and v <= high):
            raise ValueError(f"every value of {name} must lie in {'(' if low_open else '['}{low}, {high}], got {v!r}")
    return tuple(sorted(set(out)))


def _as_vec_env(env: VecEnv | gym.Env | str, n_envs: int, seed: int | None) -> VecEnv:
    if isinstance(env, VecEnv):
        return env
    if isinstance(env, str):
        return make_vec_env(env, n_envs=n_envs, seed=seed)
    return make_vec_env(lambda: env, n_envs=1, seed=seed)


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    denom = float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(a @ b) / denom if denom > 0 else float("nan")


def gradient_diagnostics(
    model: OnPolicyAlgorithm,
    env: VecEnv | gym.Env | str | None = None,
    lambdas: Iterable[float] = DEFAULT_LAMBDAS,
    gammas: Iterable[float] | None = None,
    n_batches: int = 16,
    n_steps: int | None = None,
    reference_steps: int | None = None,
    reference_chunks: int = 16,
    n_envs: int = 1,
    value_fn: ValueFunction | None = None,
    no_value_function: bool = True,
    seed: int | None = 0,
    verbose: int = 0,
) -> GradientDiagnostics:
    """
    Measure the bias and variance of the policy-gradient estimator of Eq. 17 for every λ (and γ) of a grid.

    The reference rollout is collected first (it absorbs the start-up transient of the episode stream), then
    the ``n_batches`` batches, from one continuing stream. Every estimator is computed from the same stored
    batches. The reference gradient of each γ is the λ = 1 estimate on the reference rollout, with its
    standard error from ``reference_chunks`` consecutive pieces of it.

    :param model: an on-policy SB3 model with an ``ActorCriticPolicy`` (``GAETRPO``, ``PPO``, ``A2C``, ``TRPO``);
        its policy's actor parameters (:func:`~sb3_gae.gae_trpo.gae_trpo.actor_critic_parameters`) are the
        ones differentiated, its critic is the value function unless ``value_fn`` is given
    :param env: the environment (a ``VecEnv``, an env, or an id for ``make_vec_env``); ``None`` uses the
        model's own, which is then reset (call ``learn(..., reset_num_timesteps=True)`` afterwards)
    :param lambdas: the λ grid, each in [0, 1]
    :param gammas: the γ grid, each in (0, 1]; default the model's γ
    :param n_batches: K, the number of batches (at least 2)
    :param n_steps: steps per environment of one batch; default the model's ``n_steps``
    :param reference_steps: steps per environment of the reference rollout; default ``4 * n_batches * n_steps``
    :param reference_chunks: number of pieces the reference rollout is cut into for its standard error
    :param n_envs: environments when ``env`` is an id
    :param value_fn: ``value_fn(observations, gamma) → V^γ(s)``, replacing the model's critic (e.g. the true
        value function of a test problem)
    :param no_value_function: whether to include the "no value function" estimator
    :param seed: seed of the environments and of the action sampling (the global torch RNG is restored
        afterwards); ``None`` leaves both as they are
    :param verbose: 1 prints progress
    :return: the tables, the raw gradient estimates and the batches
    """
    policy = model.policy
    if not isinstance(policy, ActorCriticPolicy):
        raise TypeError(f"gradient diagnostics need an ActorCriticPolicy, got {type(policy).__name__}")
    if getattr(model, "use_sde", False):
        raise NotImplementedError("gradient diagnostics do not support gSDE exploration (use_sde=True)")
    lambdas = _check_grid("lambdas", lambdas, 0.0, 1.0)
    gammas = _check_grid("gammas", [model.gamma] if gammas is None else gammas, 0.0, 1.0, low_open=True)
    n_steps = int(n_steps if n_steps is not None else getattr(model, "n_steps", 2048))
    if n_batches < 2:
        raise ValueError(f"n_batches must be at least 2 to measure a variance, got {n_batches}")
    if n_steps < 1:
        raise ValueError(f"n_steps must be at least 1, got {n_steps}")
    reference_steps = int(reference_steps if reference_steps is not None else 4 * n_batches * n_steps)
    if reference_chunks < 2 or reference_steps < reference_chunks:
        raise ValueError(
            f"need reference_chunks >= 2 and reference_steps >= reference_chunks, got {reference_chunks}, {reference_steps}"
        )
    if env is None:
        env = model.get_env()
        if env is None:
            raise ValueError("the model has no environment: pass env")
    vec_env = _as_vec_env(env, n_envs, seed)
    normalizer = vec_env if isinstance(vec_env, VecNormalize) else None
    was_training = normalizer.training if normalizer is not None else False
    if normalizer is not None:
        normalizer.training = False  # measure, don't move the running statistics

    actor_params, _ = actor_critic_parameters(policy)
    names = {id(p): name for name, p in policy.named_parameters()}
    sizes = [p.numel() for p in actor_params]
    start_time = time.perf_counter()

    # --- collection: one stream, reference first; sampling seeded without disturbing the caller's RNG
    with th.random.fork_rng(devices=[]):
        if seed is not None:
            th.manual_seed(seed)
        collector = RolloutCollector(policy, vec_env, seed)
        reference_rollout = collector.collect(reference_steps)
        rollouts = [collector.collect(n_steps) for _ in range(n_batches)]
    if normalizer is not None:
        normalizer.training = was_training
    collect_time = time.perf_counter() - start_time
    if verbose:
        print(f"collected {collector.total_steps} steps in {collect_time:.1f} s")

    def value_of(gamma: float) -> Callable[[np.ndarray], np.ndarray]:
        if value_fn is None:
            return lambda obs: _critic_values(policy, obs)
        return lambda obs: np.asarray(value_fn(obs, gamma), dtype=np.float64)

    policy.set_training_mode(False)
    # --- the reference gradient of each γ: λ = 1 on the reference rollout, cut into consecutive pieces
    reference: dict[float, np.ndarray] = {}
    reference_variance: dict[float, np.ndarray] = {}
    vf_ev: dict[float, float] = {}
    ref_values = {gamma: _rollout_values(reference_rollout, value_of(gamma)) for gamma in gammas}
    ref_advantages = {}
    for gamma in gammas:
        v = ref_values[gamma]
        ref_advantages[gamma] = estimator_advantages(reference_rollout, v.values, v.last_values, v.timeout_values, gamma, 1.0)
        vf_ev[gamma] = float(explained_variance(v.values.ravel(), (ref_advantages[gamma] + v.values).ravel()))
    pieces = np.array_split(np.arange(reference_steps), reference_chunks)
    chunk_grads: dict[float, list[np.ndarray]] = {gamma: [] for gamma in gammas}
    weights_n = np.array([len(p) for p in pieces], dtype=np.float64)
    for piece in pieces:
        steps = slice(int(piece[0]), int(piece[-1]) + 1)
        grads = policy_gradients(
            policy,
            actor_params,
            reference_rollout.flat_observations(steps),
            reference_rollout.flat_actions(steps),
            {gamma: ref_advantages[gamma][steps] for gamma in gammas},
        )
        for gamma in gammas:
            chunk_grads[gamma].append(grads[gamma])
    for gamma in gammas:
        stack = np.stack(chunk_grads[gamma])
        reference[gamma] = (weights_n[:, None] * stack).sum(0) / weights_n.sum()
        reference_variance[gamma] = stack.var(axis=0, ddof=1) / reference_chunks

    # --- the K batches: every estimator from the same stored data (the paired design)
    keys: list[tuple[str, float, float | None]] = []
    for gamma in gammas:
        keys += [(GAE, gamma, lam) for lam in lambdas]
        if no_value_function:
            keys.append((NO_VALUE_FUNCTION, gamma, None))
    estimates: dict[tuple[str, float, float | None], list[np.ndarray]] = {key: [] for key in keys}
    for rollout in rollouts:
        weights: dict[tuple[str, float, float | None], np.ndarray] = {}
        for gamma in gammas:
            v = _rollout_values(rollout, value_of(gamma))
            for key in keys:
                if key[1] == gamma:
                    weights[key] = estimator_advantages(rollout, v.values, v.last_values, v.timeout_values, gamma, key[2])
        grads = policy_gradients(policy, actor_params, rollout.flat_observations(), rollout.flat_actions(), weights)
        for key in keys:
            estimates[key].append(grads[key])
    batch_gradients = {key: np.stack(value) for key, value in estimates.items()}

    # --- statistics
    gamma_ref = max(gammas)
    rows: list[dict[str, Any]] = []
    parameter_rows: list[dict[str, Any]] = []
    bounds = np.cumsum([0, *sizes])
    for key in keys:
        estimator, gamma, lam = key
        g = batch_gradients[key]
        ref, ref_var = reference[gamma], reference_variance[gamma]
        k = g.shape[0]
        mean = g.mean(axis=0)
        dev2 = ((g - mean) ** 2).sum(axis=0) / (k - 1)  # per-component variance of one estimate
        diff = mean - ref
        variance = float(dev2.sum())
        bias2_raw = float(diff @ diff)
        floor = variance / k + float(ref_var.sum())
        bias2 = bias2_raw - floor
        se2 = dev2 / k + ref_var
        resolved = se2 > 0
        ref_norm2 = float(ref @ ref)
        rows.append(
            {
                "gamma": gamma,
                "estimator": estimator,
                "lam": lam,
                "n_batches": k,
                "batch_size": n_steps * vec_env.num_envs,
                "variance": variance,
                "bias2": bias2,
                "mse": bias2 + variance,
                "bias2_raw": bias2_raw,
                "bias2_floor": floor,
                "mse_raw": float(((g - ref) ** 2).sum(axis=1).mean()),
                "bias_z2": float(np.mean(diff[resolved] ** 2 / se2[resolved])) if resolved.any() else float("nan"),
                "cosine": _cosine(mean, ref),
                "cosine_batch": float(np.mean([_cosine(row, ref) for row in g])),
                "ref_norm2": ref_norm2,
                "mean_norm2": float(mean @ mean),
                "rel_variance": variance / ref_norm2 if ref_norm2 > 0 else float("nan"),
                "rel_bias2": bias2 / ref_norm2 if ref_norm2 > 0 else float("nan"),
                "rel_mse": (bias2 + variance) / ref_norm2 if ref_norm2 > 0 else float("nan"),
                "gamma_ref": gamma_ref,
                "cosine_gamma_ref": _cosine(mean, reference[gamma_ref]),
                "vf_explained_variance": vf_ev[gamma] if estimator == GAE else float("nan"),
            }
        )
        for param, lo, hi in zip(actor_params, bounds[:-1], bounds[1:], strict=True):
            parameter_rows.append(
                {
                    "gamma": gamma,
                    "estimator": estimator,
                    "lam": lam,
                    "parameter": names.get(id(param), "?"),
                    "numel": int(hi - lo),
                    "variance": float(dev2[lo:hi].sum()),
                    "bias2_raw": float(diff[lo:hi] @ diff[lo:hi]),
                    "bias2_floor": float(dev2[lo:hi].sum() / k + ref_var[lo:hi].sum()),
                    "ref_norm2": float(ref[lo:hi] @ ref[lo:hi]),
                }
            )

    lengths = reference_rollout.episode_lengths + [n for r in rollouts for n in r.episode_lengths]
    returns = reference_rollout.episode_returns + [x for r in rollouts for x in r.episode_returns]
    metadata = {
        "model_gamma": float(model.gamma),
        "model_gae_lambda": float(getattr(model, "gae_lambda", float("nan"))),
        "model_num_timesteps": int(model.num_timesteps),
        "value_function": "value_fn" if value_fn is not None else "critic",
        "lambdas": list(lambdas),
        "gammas": list(gammas),
        "n_batches": n_batches,
        "n_steps": n_steps,
        "n_envs": vec_env.num_envs,
        "batch_size": n_steps * vec_env.num_envs,
        "reference_steps": reference_steps,
        "reference_batch_size": reference_steps * vec_env.num_envs,
        "reference_chunks": reference_chunks,
        "n_actor_parameters": int(sum(sizes)),
        "seed": seed,
        "episodes": len(lengths),
        "mean_episode_length": float(np.mean(lengths)) if lengths else float("nan"),
        "mean_episode_return": float(np.mean(returns)) if returns else float("nan"),
        "env_steps": int(collector.total_steps),
        "timeouts": int(reference_rollout.timeout_steps.size + sum(r.timeout_steps.size for r in rollouts)),
        "vf_explained_variance": {str(g): vf_ev[g] for g in gammas},
        "normalisation": "g = (1/N) sum_n A_n grad log pi(a_n|s_n), N samples per batch, no advantage standardisation",
        "collect_seconds": collect_time,
        "total_seconds": time.perf_counter() - start_time,
    }
    return GradientDiagnostics(
        rows, parameter_rows, metadata, batch_gradients, reference, reference_variance, reference_rollout, rollouts
    )


# ---------------------------------------------------------------------------------------------- output
def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return value


def _write_csv(path: str, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_value(row[c]) for c in columns])


def plot_diagnostics(result: GradientDiagnostics, path: str, title: str | None = None) -> None:
    """
    Bias², variance and MSE (relative to the reference's squared norm) against λ, and the cosine similarity
    to the reference, one column per γ; the "no value function" estimator as dashed horizontal lines.
    Written with matplotlib's Agg canvas (no display, no change of the global backend).

    :param result: what :func:`gradient_diagnostics` returned
    :param path: the PNG to write
    :param title: the figure title
    """
    plot_table(result.rows, result.metadata, path, title)


def read_table(path: str) -> list[dict[str, Any]]:
    """
    Read a ``diagnostics.csv`` back into the rows :func:`gradient_diagnostics` returned (to re-plot offline).

    :param path: the CSV
    :return: one dict per row, keys :data:`COLUMNS`
    """
    rows = []
    with open(path, newline="") as handle:
        for raw in csv.DictReader(handle):
            row: dict[str, Any] = {}
            for key, value in raw.items():
                if key == "estimator":
                    row[key] = value
                elif key in ("n_batches", "batch_size"):
                    row[key] = int(value)
                else:
                    row[key] = None if value == "" else float(value)
            rows.append(row)
    return rows


def plot_table(rows: list[dict[str, Any]], metadata: dict[str, Any], path: str, title: str | None = None) -> None:
    """
    :func:`plot_diagnostics` from the table and the metadata (e.g. read back with :func:`read_table` and
    ``diagnostics.json``).

    :param rows: the summary table
    :param metadata: needs ``gammas``, and for the default title ``n_batches``, ``batch_size`` and
        ``reference_batch_size``
    :param path: the PNG to write
    :param title: the figure title; default ``metadata["title"]`` if present
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    gammas = metadata["gammas"]
    fig = Figure(figsize=(5.0 * len(gammas) + 1.0, 7.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(gammas), squeeze=False, sharex="col", height_ratios=[2, 1])
    styles = {
        "variance": ("C0", "variance"),
        "bias2_raw": ("C3", "bias² (‖mean − g_ref‖²)"),
        "mse": ("k", "MSE (bias² + variance)"),
    }
    for col, gamma in enumerate(gammas):
        gae = [r for r in rows if r["gamma"] == gamma and r["estimator"] == GAE]
        nvf = [r for r in rows if r["gamma"] == gamma and r["estimator"] == NO_VALUE_FUNCTION]
        x = np.arange(len(gae))
        ax, ax_cos = axes[0, col], axes[1, col]
        norm = gae[0]["ref_norm2"] or 1.0
        shown = [r[key] / norm for r in gae + nvf for key in (*styles, "bias2_floor")]
        positive = [v for v in shown if v > 0 and math.isfinite(v)]
        tiny = min(positive) / 3 if positive else 1e-12
        for key, (color, label) in styles.items():
            y = np.array([r[key] for r in gae]) / norm
            ax.plot(x, np.maximum(y, tiny), "o-", color=color, label=label)
            if nvf:
                ax.axhline(max(nvf[0][key] / norm, tiny), color=color, ls="--", lw=1)
        floor = np.array([r["bias2_floor"] for r in gae]) / norm
        ax.plot(x, floor, ":", color="grey", label="bias² noise floor (its value if unbiased)")
        ax.set_yscale("log")
        ax.set_title(f"γ = {gamma:g}  (EV of V: {gae[0]['vf_explained_variance']:.2f})")
        ax.set_ylabel("relative to ‖g_ref‖²")
        ax_cos.plot(x, [r["cosine"] for r in gae], "o-", color="C2", label="mean estimate")
        ax_cos.plot(x, [r["cosine_batch"] for r in gae], "s-", color="C1", label="single batch (mean)")
        if nvf:
            ax_cos.axhline(nvf[0]["cosine"], color="C2", ls="--", lw=1)
            ax_cos.axhline(nvf[0]["cosine_batch"], color="C1", ls="--", lw=1)
        lowest = min(-0.05, *(r[key] for r in gae + nvf for key in ("cosine", "cosine_batch") if math.isfinite(r[key])))
        ax_cos.set_ylim(lowest - 0.05, 1.05)
        ax_cos.set_ylabel("cosine to g_ref")
        ax_cos.set_xticks(x, [f"{r['lam']:g}" for r in gae])
        ax_cos.set_xlabel("λ   (dashed: no value function)")
        if col == 0:
            ax.legend(fontsize=8, loc="best")
            ax_cos.legend(fontsize=8, loc="lower left")
    meta = metadata
    fig.suptitle(
        title
        or meta.get("title")
        or f"policy-gradient estimator: K = {meta['n_batches']} batches of {meta['batch_size']}, "
        f"reference {meta['reference_batch_size']} samples"
    )
    fig.savefig(path, dpi=110)


def write_diagnostics(result: GradientDiagnostics, out_dir: str, title: str | None = None) -> dict[str, str]:
    """
    Write ``diagnostics.csv`` (the summary table), ``diagnostics_by_parameter.csv``, ``diagnostics.json``
    (the metadata) and ``diagnostics.png`` into ``out_dir``.

    :param result: what :func:`gradient_diagnostics` returned
    :param out_dir: the folder (created if needed)
    :param title: the plot's title
    :return: the paths written, by kind
    """
    os.makedirs(out_dir, exist_ok=True)
    paths = {
        "csv": os.path.join(out_dir, "diagnostics.csv"),
        "parameters_csv": os.path.join(out_dir, "diagnostics_by_parameter.csv"),
        "json": os.path.join(out_dir, "diagnostics.json"),
        "png": os.path.join(out_dir, "diagnostics.png"),
    }
    _write_csv(paths["csv"], result.rows, COLUMNS)
    _write_csv(
        paths["parameters_csv"],
        result.parameter_rows,
        ("gamma", "estimator", "lam", "parameter", "numel", "variance", "bias2_raw", "bias2_floor", "ref_norm2"),
    )
    if title is not None:
        result.metadata["title"] = title
    with open(paths["json"], "w") as handle:
        json.dump(result.metadata, handle, indent=2, sort_keys=True)
    plot_diagnostics(result, paths["png"], title)
    return paths


def format_table(result: GradientDiagnostics) -> str:
    """The summary table as fixed-width text (what the CLI prints)."""
    head = f"{'gamma':>6} {'estimator':>9} {'lam':>5} {'rel_var':>10} {'rel_bias2':>10} {'rel_mse':>10} {'cosine':>7}"
    lines = [head]
    for r in result.rows:
        lam = "-" if r["lam"] is None else f"{r['lam']:g}"
        name = "gae" if r["estimator"] == GAE else "no_vf"
        lines.append(
            f"{r['gamma']:>6g} {name:>9} {lam:>5} {r['rel_variance']:>10.4g} {r['rel_bias2']:>10.4g} "
            f"{r['rel_mse']:>10.4g} {r['cosine']:>7.3f}"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- during training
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


# ---------------------------------------------------------------------------------------------- command line
ALGOS = ("gae_trpo", "ppo", "a2c", "trpo")


def _float_list(values: list[str]) -> list[float]:
    out: list[float] = []
    for value in values:
        out += [float(v) for v in value.split(",") if v.strip()]
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sb3-gae gradient-diagnostics",
        description="Bias and variance of the policy-gradient estimator as a function of λ and γ "
        "(K batches of the current policy, every estimator on the same batches, against a large-batch reference).",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--model", metavar="PATH", help="a saved model (.zip)")
    source.add_argument("--algo-free", action="store_true", help="an untrained policy and value function (fresh GAETRPO)")
    parser.add_argument("--algo", choices=ALGOS, default="gae_trpo", help="the saved model's class (default gae_trpo)")
    parser.add_argument("--env", required=True, help="environment id (gae_envs ids are registered)")
    parser.add_argument("--max-episode-steps", type=int, default=0, help="episode cap (0: the env's own)")
    parser.add_argument("--vecnormalize", metavar="PKL", help="VecNormalize statistics saved with the model")
    parser.add_argument("--n-envs", type=int, default=1, help="parallel environments (batch = n_steps * n_envs)")
    parser.add_argument(
        "--lambdas", nargs="+", default=[",".join(f"{v:g}" for v in DEFAULT_LAMBDAS)], help="λ grid, e.g. 0,0.9,0.99,1"
    )
    parser.add_argument("--gammas", nargs="+", default=None, help="γ grid (default: the model's γ)")
    parser.add_argument("--batches", type=int, default=16, help="K, the number of batches")
    parser.add_argument("--n-steps", type=int, default=None, help="steps per env of a batch (default: the model's n_steps)")
    parser.add_argument(
        "--reference-steps", type=int, default=None, help="steps per env of the reference batch (default 4 * K * n_steps)"
    )
    parser.add_argument("--reference-chunks", type=int, default=16, help="pieces of the reference for its standard error")
    parser.add_argument("--no-baseline-estimator", action="store_true", help='skip the "no value function" estimator')
    parser.add_argument("--out", default="gradient_diagnostics", help="output folder (CSV, JSON, PNG)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: the networks are small, more threads only contend)",
    )
    parser.add_argument("--quiet", action="store_true")
    return parser


def _algo_class(name: str) -> type[OnPolicyAlgorithm]:
    if name == "gae_trpo":
        from sb3_gae import GAETRPO

        return GAETRPO
    if name == "trpo":
        from sb3_contrib import TRPO

        return TRPO
    from stable_baselines3 import A2C, PPO

    classes: dict[str, type[OnPolicyAlgorithm]] = {"ppo": PPO, "a2c": A2C}
    return classes[name]


def main(argv: list[str] | None = None) -> int:
    """``sb3-gae gradient-diagnostics`` / ``python -m sb3_gae.diagnostics``; returns the exit status."""
    args = build_parser().parse_args(argv)
    import gae_envs  # noqa: F401  (registers the paper's environments)

    if args.threads > 0:
        th.set_num_threads(args.threads)

    env_kwargs = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps > 0 else {}
    vec_env: VecEnv = make_vec_env(lambda: gym.make(args.env, **env_kwargs), n_envs=args.n_envs, seed=args.seed)
    if args.vecnormalize:
        vec_env = VecNormalize.load(args.vecnormalize, vec_env)
        vec_env.training = False
    gammas = _float_list(args.gammas) if args.gammas else None
    model: OnPolicyAlgorithm
    if args.algo_free:
        from sb3_gae import GAETRPO

        model = GAETRPO("MlpPolicy", vec_env, gamma=max(gammas) if gammas else 0.99, seed=args.seed, device=args.device)
    else:
        model = _algo_class(args.algo).load(args.model, device=args.device)
    result = gradient_diagnostics(
        model,
        vec_env,
        lambdas=_float_list(args.lambdas),
        gammas=gammas,
        n_batches=args.batches,
        n_steps=args.n_steps,
        reference_steps=args.reference_steps,
        reference_chunks=args.reference_chunks,
        no_value_function=not args.no_baseline_estimator,
        seed=args.seed,
        verbose=0 if args.quiet else 1,
    )
    source = os.path.basename(args.model) if args.model else "untrained policy"
    result.metadata.update({"env": args.env, "model": args.model, "algo": args.algo if args.model else "gae_trpo (untrained)"})
    paths = write_diagnostics(result, args.out, title=f"{args.env}, {source}: K = {args.batches} batches")
    if not args.quiet:
        print(format_table(result))
        print(f"wrote {', '.join(paths.values())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
