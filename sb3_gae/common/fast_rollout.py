"""
A leaner ``collect_rollouts`` with SB3's semantics and SB3's numbers.

SB3's collector spends more time in Python around the policy than in the policy's arithmetic: every step
builds a validated ``torch.distributions.Normal``, goes through a dozen ``nn.Module.__call__`` layers and
recomputes ``ones_like(mean) * exp(log_std)``. This collector runs the *same* tensor operations, in the same
order and on the same shapes, without that scaffolding:

- the MLP layers are called as ``F.linear`` / activation functions on the modules' own parameters;
- the Gaussian's standard deviation (constant during a rollout) is computed once per rollout;
- the sample and the log-probability follow ``torch.distributions.Normal.rsample`` / ``log_prob`` op for op.

So actions, values, log-probabilities, timeout bootstraps and therefore the whole rollout buffer are
bitwise identical to SB3's own ``collect_rollouts`` for the same seed (a test checks it). Callbacks get the
same hooks with the same ``locals`` names. Anything the lean path does not know (gSDE, squashed outputs,
custom modules inside the MLP, non-flatten feature extractors) falls back to the generic SB3 calls for that
part, or to SB3's collector altogether.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv
from torch import nn
from torch.nn import functional as F

__all__ = ["collect_rollouts_fast", "fast_path_supported"]

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # the constant torch's Normal.log_prob subtracts


def _linear(layer: nn.Linear) -> Callable[[th.Tensor], th.Tensor]:
    weight, bias = layer.weight, layer.bias  # the Parameters themselves: in-place updates are seen

    def forward(x: th.Tensor) -> th.Tensor:
        return F.linear(x, weight, bias)

    return forward


def _compile_sequential(module: nn.Module) -> Callable[[th.Tensor], th.Tensor]:
    """The forward of an ``nn.Sequential`` of Linear / ReLU / Tanh / Identity as plain functional calls."""
    layers = list(module) if isinstance(module, nn.Sequential) else [module]
    ops: list[Callable[[th.Tensor], th.Tensor]] = []
    for layer in layers:
        if type(layer) is nn.Linear:
            ops.append(_linear(layer))
        elif type(layer) is nn.ReLU and not layer.inplace:
            ops.append(F.relu)
        elif type(layer) is nn.Tanh:
            ops.append(th.tanh)
        elif type(layer) is nn.Identity:
            continue
        else:
            return module  # unknown layer: call the module itself (same numbers, more overhead)

    def forward(x: th.Tensor) -> th.Tensor:
        for op in ops:
            x = op(x)
        return x

    return forward


def fast_path_supported(model: OnPolicyAlgorithm) -> bool:
    """Whether :func:`collect_rollouts_fast` applies (else SB3's collector is used)."""
    policy = model.policy
    return type(policy).forward is ActorCriticPolicy.forward and not model.use_sde and not policy.squash_output


class _LeanPolicy:
    """The rollout-time forward of an ``ActorCriticPolicy`` (parameters are read live, never copied)."""

    def __init__(self, policy: ActorCriticPolicy):
        self.policy = policy
        space = policy.observation_space
        self.plain_box = (
            isinstance(space, spaces.Box)
            and not (policy.normalize_images and is_image_space(space))
            and type(policy.pi_features_extractor) is FlattenExtractor
            and type(policy.vf_features_extractor) is FlattenExtractor
        )
        self.actor = _compile_sequential(policy.mlp_extractor.policy_net)
        self.critic = _compile_sequential(policy.mlp_extractor.value_net)
        self.action_head = _compile_sequential(policy.action_net)
        self.value_head = _compile_sequential(policy.value_net)
        self.gaussian = isinstance(policy.action_dist, DiagGaussianDistribution)
        self._action_shape: tuple[int, ...] = tuple(policy.action_space.shape or ())
        self._std: th.Tensor | None = None
        self._log_std_for: th.Tensor | None = None

    def features(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        if self.plain_box:
            flat = obs.float().flatten(1)  # preprocess_obs (Box: .float()) then nn.Flatten, as SB3 does
            return flat, flat
        features = self.policy.extract_features(obs)
        if self.policy.share_features_extractor:
            return features, features  # type: ignore[return-value]
        return features  # type: ignore[return-value]

    def values(self, obs: th.Tensor) -> th.Tensor:
        if self.plain_box:
            vf_features = obs.float().flatten(1)
        else:
            vf_features = BasePolicy.extract_features(self.policy, obs, self.policy.vf_features_extractor)
        return self.value_head(self.critic(vf_features))

    def start_rollout(self, n_envs: int) -> None:
        self._std = None

    def __call__(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        pi_features, vf_features = self.features(obs)
        latent_pi = self.actor(pi_features)
        values = self.value_head(self.critic(vf_features))
        mean = self.action_head(latent_pi)
        if not self.gaussian:
            distribution = self.policy._get_action_dist_from_latent(latent_pi)
            actions = distribution.get_actions(deterministic=False)
            return actions.reshape((-1, *self._action_shape)), values, distribution.log_prob(actions)
        if self._std is None or self._std.shape != mean.shape:
            # DiagGaussianDistribution.proba_distribution: ones_like(mean) * exp(log_std), fixed during a rollout
            self._std = th.ones_like(mean) * self.policy.log_std.exp()
            self._var = self._std**2
            self._log_scale = self._std.log()
        # torch.distributions.Normal.rsample and .log_prob, op for op, then SB3's sum over action dimensions
        eps = th.empty(mean.shape, dtype=mean.dtype, device=mean.device).normal_()
        actions = mean + eps * self._std
        log_prob = (-((actions - mean) ** 2) / (2 * self._var) - self._log_scale - _LOG_SQRT_2PI).sum(dim=1)
        return actions.reshape((-1, *self._action_shape)), values, log_prob


def collect_rollouts_fast(
    model: OnPolicyAlgorithm,
    env: VecEnv,
    callback: BaseCallback,
    rollout_buffer: RolloutBuffer,
    n_rollout_steps: int,
) -> bool:
    """
    ``OnPolicyAlgorithm.collect_rollouts`` for an ``ActorCriticPolicy`` without gSDE: same hooks, same
    ``locals`` names for callbacks, same timeout bootstrap, same buffer contents.

    :param model: the algorithm
    :param env: the training environment
    :param callback: called at every step and at the start and end of the rollout
    :param rollout_buffer: buffer to fill
    :param n_rollout_steps: number of steps per environment
    :return: False if a callback stopped the rollout early
    """
    assert model._last_obs is not None, "No previous observation was provided"
    policy = model.policy
    policy.set_training_mode(False)
    lean: _LeanPolicy = getattr(model, "_lean_policy", None) or _LeanPolicy(policy)
    if lean.policy is not policy:
        lean = _LeanPolicy(policy)
    model._lean_policy = lean  # type: ignore[attr-defined]
    lean.start_rollout(env.num_envs)

    n_steps = 0
    rollout_buffer.reset()
    callback.on_rollout_start()
    device = model.device
    box = isinstance(model.action_space, spaces.Box)
    discrete = isinstance(model.action_space, spaces.Discrete)
    low = model.action_space.low if box else None  # type: ignore[attr-defined]
    high = model.action_space.high if box else None  # type: ignore[attr-defined]
    gamma = model.gamma
    new_obs: Any = None
    dones: np.ndarray = np.zeros(env.num_envs, dtype=bool)

    while n_steps < n_rollout_steps:
        with th.no_grad():
            obs_tensor = obs_as_tensor(model._last_obs, device)  # type: ignore[arg-type]
            action_tensor, values, log_probs = lean(obs_tensor)  # type: ignore[arg-type]
        actions = action_tensor.cpu().numpy()
        clipped_actions = np.clip(actions, low, high) if box else actions

        new_obs, rewards, dones, infos = env.step(clipped_actions)
        model.num_timesteps += env.num_envs

        callback.update_locals(locals())
        if not callback.on_step():
            return False

        model._update_info_buffer(infos, dones)
        n_steps += 1

        if discrete:
            actions = actions.reshape(-1, 1)

        for idx, done in enumerate(dones):
            if done and infos[idx].get("terminal_observation") is not None and infos[idx].get("TimeLimit.truncated", False):
                terminal_obs = policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                with th.no_grad():
                    terminal_value = lean.values(terminal_obs)[0]  # type: ignore[arg-type]
                rewards[idx] += gamma * terminal_value

        rollout_buffer.add(
            model._last_obs,  # type: ignore[arg-type]
            actions,
            rewards,
            model._last_episode_starts,  # type: ignore[arg-type]
            values,
            log_probs,
        )
        model._last_obs = new_obs
        model._last_episode_starts = dones

    with th.no_grad():
        values = lean.values(obs_as_tensor(new_obs, device))  # type: ignore[arg-type]

    rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
    callback.update_locals(locals())
    callback.on_rollout_end()
    return True
