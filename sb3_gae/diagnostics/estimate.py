"""
The estimators and the gradient statistics of the diagnostics (paper §2–4): the advantages of every
estimator on a stored batch, the policy gradient of Eq. 17 for several advantage vectors at once, and
:func:`gradient_diagnostics`, which compares K batch estimates with a large-batch reference.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_gae.common.buffers import lambda_return_advantages, no_value_function_advantages
from sb3_gae.common.policies import actor_critic_parameters
from sb3_gae.diagnostics.collect import Rollout, RolloutCollector, as_vec_env, collect_batches

__all__ = [
    "DEFAULT_LAMBDAS",
    "GradientDiagnostics",
    "estimator_advantages",
    "gradient_diagnostics",
    "policy_gradients",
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


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    denom = float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(a @ b) / denom if denom > 0 else float("nan")


_Key = tuple[str, float, float | None]  # (estimator, γ, λ); λ is None for the "no value function" estimator


def _checked_arguments(
    model: OnPolicyAlgorithm,
    lambdas: Iterable[float],
    gammas: Iterable[float] | None,
    n_batches: int,
    n_steps: int | None,
    reference_steps: int | None,
    reference_chunks: int,
) -> tuple[ActorCriticPolicy, tuple[float, ...], tuple[float, ...], int, int]:
    """The policy, the sorted grids and the batch sizes of :func:`gradient_diagnostics`, or a clear error."""
    policy = model.policy
    if not isinstance(policy, ActorCriticPolicy):
        raise TypeError(f"gradient diagnostics need an ActorCriticPolicy, got {type(policy).__name__}")
    if getattr(model, "use_sde", False):
        raise NotImplementedError("gradient diagnostics do not support gSDE exploration (use_sde=True)")
    lambda_grid = _check_grid("lambdas", lambdas, 0.0, 1.0)
    gamma_grid = _check_grid("gammas", [model.gamma] if gammas is None else gammas, 0.0, 1.0, low_open=True)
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
    return policy, lambda_grid, gamma_grid, n_steps, reference_steps


def _value_of(policy: ActorCriticPolicy, value_fn: ValueFunction | None, gamma: float) -> Callable[[np.ndarray], np.ndarray]:
    """V^γ of a batch of observations: the policy's critic, or ``value_fn`` at this γ."""
    if value_fn is None:
        return lambda obs: _critic_values(policy, obs)
    return lambda obs: np.asarray(value_fn(obs, gamma), dtype=np.float64)


def _reference_gradients(
    policy: ActorCriticPolicy,
    actor_params: Sequence[nn.Parameter],
    rollout: Rollout,
    gammas: Sequence[float],
    value_fn: ValueFunction | None,
    chunks: int,
) -> tuple[dict[float, np.ndarray], dict[float, np.ndarray], dict[float, float]]:
    """
    The reference gradient of each γ: the λ = 1 estimate on the reference rollout, cut into ``chunks``
    consecutive pieces for its standard error.

    :return: the reference gradient, the squared standard error of each component, and the explained variance
        of V on the reference rollout, by γ
    """
    reference: dict[float, np.ndarray] = {}
    reference_variance: dict[float, np.ndarray] = {}
    vf_ev: dict[float, float] = {}
    ref_values = {gamma: _rollout_values(rollout, _value_of(policy, value_fn, gamma)) for gamma in gammas}
    ref_advantages = {}
    for gamma in gammas:
        v = ref_values[gamma]
        ref_advantages[gamma] = estimator_advantages(rollout, v.values, v.last_values, v.timeout_values, gamma, 1.0)
        vf_ev[gamma] = float(explained_variance(v.values.ravel(), (ref_advantages[gamma] + v.values).ravel()))
    pieces = np.array_split(np.arange(rollout.n_steps), chunks)
    chunk_grads: dict[float, list[np.ndarray]] = {gamma: [] for gamma in gammas}
    weights_n = np.array([len(p) for p in pieces], dtype=np.float64)
    for piece in pieces:
        steps = slice(int(piece[0]), int(piece[-1]) + 1)
        grads = policy_gradients(
            policy,
            actor_params,
            rollout.flat_observations(steps),
            rollout.flat_actions(steps),
            {gamma: ref_advantages[gamma][steps] for gamma in gammas},
        )
        for gamma in gammas:
            chunk_grads[gamma].append(grads[gamma])
    for gamma in gammas:
        stack = np.stack(chunk_grads[gamma])
        reference[gamma] = (weights_n[:, None] * stack).sum(0) / weights_n.sum()
        reference_variance[gamma] = stack.var(axis=0, ddof=1) / chunks
    return reference, reference_variance, vf_ev


def _estimator_keys(gammas: Sequence[float], lambdas: Sequence[float], no_value_function: bool) -> list[_Key]:
    keys: list[_Key] = []
    for gamma in gammas:
        keys += [(GAE, gamma, lam) for lam in lambdas]
        if no_value_function:
            keys.append((NO_VALUE_FUNCTION, gamma, None))
    return keys


def _batch_gradients(
    policy: ActorCriticPolicy,
    actor_params: Sequence[nn.Parameter],
    rollouts: Sequence[Rollout],
    keys: Sequence[_Key],
    gammas: Sequence[float],
    value_fn: ValueFunction | None,
) -> dict[_Key, np.ndarray]:
    """The K gradient estimates of every estimator, all from the same stored batches (the paired design)."""
    estimates: dict[_Key, list[np.ndarray]] = {key: [] for key in keys}
    for rollout in rollouts:
        weights: dict[_Key, np.ndarray] = {}
        for gamma in gammas:
            v = _rollout_values(rollout, _value_of(policy, value_fn, gamma))
            for key in keys:
                if key[1] == gamma:
                    weights[key] = estimator_advantages(rollout, v.values, v.last_values, v.timeout_values, gamma, key[2])
        grads = policy_gradients(policy, actor_params, rollout.flat_observations(), rollout.flat_actions(), weights)
        for key in keys:
            estimates[key].append(grads[key])
    return {key: np.stack(value) for key, value in estimates.items()}


def _spread(g: np.ndarray, ref: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """K, the mean of the K estimates, the per-component variance of one estimate, and mean − reference."""
    k = g.shape[0]
    mean = g.mean(axis=0)
    dev2 = ((g - mean) ** 2).sum(axis=0) / (k - 1)  # per-component variance of one estimate
    return k, mean, dev2, mean - ref


def _summary_row(
    key: _Key,
    g: np.ndarray,
    reference: Mapping[float, np.ndarray],
    reference_variance: Mapping[float, np.ndarray],
    batch_size: int,
    vf_ev: Mapping[float, float],
) -> dict[str, Any]:
    """The row of :data:`COLUMNS` of one estimator, from its K estimates ``g``, (K, P)."""
    estimator, gamma, lam = key
    ref, ref_var = reference[gamma], reference_variance[gamma]
    gamma_ref = max(reference)
    k, mean, dev2, diff = _spread(g, ref)
    variance = float(dev2.sum())
    bias2_raw = float(diff @ diff)
    floor = variance / k + float(ref_var.sum())
    bias2 = bias2_raw - floor
    se2 = dev2 / k + ref_var
    resolved = se2 > 0
    ref_norm2 = float(ref @ ref)
    return {
        "gamma": gamma,
        "estimator": estimator,
        "lam": lam,
        "n_batches": k,
        "batch_size": batch_size,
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


def _parameter_rows(
    key: _Key,
    g: np.ndarray,
    ref: np.ndarray,
    ref_var: np.ndarray,
    policy: ActorCriticPolicy,
    actor_params: Sequence[nn.Parameter],
) -> list[dict[str, Any]]:
    """The variance and squared bias of one estimator, split by actor parameter tensor."""
    estimator, gamma, lam = key
    names = {id(p): name for name, p in policy.named_parameters()}
    bounds = np.cumsum([0, *(p.numel() for p in actor_params)])
    k, _, dev2, diff = _spread(g, ref)
    return [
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
        for param, lo, hi in zip(actor_params, bounds[:-1], bounds[1:], strict=True)
    ]


def _settings(
    value_fn: ValueFunction | None,
    lambdas: Sequence[float],
    gammas: Sequence[float],
    n_batches: int,
    n_steps: int,
    n_envs: int,
    reference_steps: int,
    reference_chunks: int,
) -> dict[str, Any]:
    """The settings part of the metadata, in the order the JSON has always had them."""
    return {
        "value_function": "value_fn" if value_fn is not None else "critic",
        "lambdas": list(lambdas),
        "gammas": list(gammas),
        "n_batches": n_batches,
        "n_steps": n_steps,
        "n_envs": n_envs,
        "batch_size": n_steps * n_envs,
        "reference_steps": reference_steps,
        "reference_batch_size": reference_steps * n_envs,
        "reference_chunks": reference_chunks,
    }


def _metadata(
    model: OnPolicyAlgorithm,
    settings: dict[str, Any],
    collector: RolloutCollector,
    reference_rollout: Rollout,
    rollouts: Sequence[Rollout],
    vf_ev: Mapping[float, float],
) -> dict[str, Any]:
    """The settings, the batch statistics and the model's hyperparameters (JSON-serialisable)."""
    lengths = reference_rollout.episode_lengths + [n for r in rollouts for n in r.episode_lengths]
    returns = reference_rollout.episode_returns + [x for r in rollouts for x in r.episode_returns]
    return {
        "model_gamma": float(model.gamma),
        "model_gae_lambda": float(getattr(model, "gae_lambda", float("nan"))),
        "model_num_timesteps": int(model.num_timesteps),
        **settings,
        "episodes": len(lengths),
        "mean_episode_length": float(np.mean(lengths)) if lengths else float("nan"),
        "mean_episode_return": float(np.mean(returns)) if returns else float("nan"),
        "env_steps": int(collector.total_steps),
        "timeouts": int(reference_rollout.timeout_steps.size + sum(r.timeout_steps.size for r in rollouts)),
        "vf_explained_variance": {str(g): vf_ev[g] for g in vf_ev},
        "normalisation": "g = (1/N) sum_n A_n grad log pi(a_n|s_n), N samples per batch, no advantage standardisation",
    }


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
        its policy's actor parameters (:func:`~sb3_gae.common.policies.actor_critic_parameters`) are the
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
    policy, lambdas, gammas, n_steps, reference_steps = _checked_arguments(
        model, lambdas, gammas, n_batches, n_steps, reference_steps, reference_chunks
    )
    vec_env = as_vec_env(model, env, n_envs, seed)
    actor_params, _ = actor_critic_parameters(policy)
    start_time = time.perf_counter()
    collector, reference_rollout, rollouts = collect_batches(
        policy, vec_env, seed, reference_steps, n_steps, n_batches, verbose
    )
    collect_time = time.perf_counter() - start_time

    policy.set_training_mode(False)
    reference, reference_variance, vf_ev = _reference_gradients(
        policy, actor_params, reference_rollout, gammas, value_fn, reference_chunks
    )
    keys = _estimator_keys(gammas, lambdas, no_value_function)
    batch_gradients = _batch_gradients(policy, actor_params, rollouts, keys, gammas, value_fn)
    batch_size = n_steps * vec_env.num_envs
    rows = [_summary_row(key, batch_gradients[key], reference, reference_variance, batch_size, vf_ev) for key in keys]
    parameter_rows = [
        row
        for key in keys
        for row in _parameter_rows(
            key, batch_gradients[key], reference[key[1]], reference_variance[key[1]], policy, actor_params
        )
    ]
    settings = _settings(value_fn, lambdas, gammas, n_batches, n_steps, vec_env.num_envs, reference_steps, reference_chunks)
    settings.update({"n_actor_parameters": int(sum(p.numel() for p in actor_params)), "seed": seed})
    metadata = _metadata(model, settings, collector, reference_rollout, rollouts, vf_ev)
    metadata.update({"collect_seconds": collect_time, "total_seconds": time.perf_counter() - start_time})
    return GradientDiagnostics(
        rows, parameter_rows, metadata, batch_gradients, reference, reference_variance, reference_rollout, rollouts
    )
