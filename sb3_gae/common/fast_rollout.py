"""
A leaner ``collect_rollouts`` with SB3's semantics and, to float32 rounding, SB3's numbers.

SB3's collector spends more time in Python around the policy than in the policy's arithmetic: every step
builds a validated ``torch.distributions.Normal``, goes through a dozen ``nn.Module.__call__`` layers,
recomputes ``ones_like(mean) * exp(log_std)`` and evaluates the critic and the log-probability, which
nothing needs before the rollout ends. This collector runs the same tensor operations without that
scaffolding:

- the MLP layers are called as ``F.linear`` / activation functions on the modules' own parameters;
- the Gaussian's standard deviation (constant during a rollout) is computed once per rollout;
- the sample follows ``torch.distributions.Normal.rsample`` op for op (the noise from torch's generator,
  the sum ``mean + eps * std`` in float32), so the actions are SB3's bit for bit;
- for a Box observation and a Gaussian policy (the common case), the critic and the log-probabilities are
  evaluated once, on the whole rollout, after the last step. A matrix product over ``n_steps * n_envs`` rows
  may sum in another order than ``n_steps`` products over ``n_envs`` rows, so these two (and the advantages
  and returns computed from them) equal SB3's to float32 rounding, not bit for bit.

Everything else (observations, actions, rewards, timeout bootstraps, episode starts, episode infos, the
callback hooks and their order) is SB3's bit for bit on the same policy. ``tests/test_fast_rollout.py``
compares the two collectors case by case.

Callbacks get SB3's hooks in SB3's order and SB3's ``locals`` names, ``self`` (the algorithm) included,
with these exceptions: ``idx``, ``done``, ``terminal_obs`` and ``terminal_value`` (the loop variables of
SB3's timeout bootstrap) are never set, and on the batched path ``obs_tensor``, ``values`` and
``log_probs`` are ``None`` during the steps (``values`` is the last observation's value at
``on_rollout_end``; the per-step values and log-probabilities are in the buffer then). Anything the lean
path does not know (gSDE, squashed outputs, custom modules inside the MLP, non-flatten feature extractors,
a custom buffer ``add``) falls back to the generic SB3 calls for that part, or to SB3's collector
altogether.

It is a second collector, so it must pay: end to end it made ``sb3-gae train --algo gae_trpo --env Hopper-v5``
1.49x as fast as SB3's collector and the ``GaeHumanoid-v0`` gait command 1.25x (``benchmarks/fast_rollouts_ab.py``,
``benchmarks/results/speed/fast_rollouts_ab.json``); ``GAETRPO(fast_rollouts=False)`` is the one switch back.

The collector reproduces SB3 2.9's ``OnPolicyAlgorithm.collect_rollouts``, ``RolloutBuffer.add`` (inlined on
the batched path) and ``ActorCriticPolicy.forward``; setup.cfg pins ``stable-baselines3`` to that minor
series and a test fails when their source changes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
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

from sb3_gae.common.buffers import LambdaReturnRolloutBuffer
from sb3_gae.common.policy_shapes import is_standard_actor_critic, mlp_layers

__all__ = ["collect_rollouts_fast", "fast_path_supported"]

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # the constant torch's Normal.log_prob subtracts

Op = Callable[[th.Tensor], th.Tensor]


class _Linear:
    """``F.linear`` on a layer's own parameters (read live: in-place updates are seen)."""

    def __init__(self, layer: nn.Linear | None = None, weight: th.Tensor | None = None, bias: th.Tensor | None = None):
        if layer is not None:
            weight, bias = layer.weight, layer.bias
        assert weight is not None
        self.weight, self.bias = weight, bias

    def detached(self) -> _Linear:
        """The same layer through ``detach()`` views of its parameters (no graph; in-place updates seen)."""
        return _Linear(weight=self.weight.detach(), bias=None if self.bias is None else self.bias.detach())

    def __call__(self, x: th.Tensor) -> th.Tensor:
        return F.linear(x, self.weight, self.bias)


def _layer_ops(module: nn.Module) -> list[Op] | None:
    """The forward of a chain of :data:`~sb3_gae.common.policy_shapes.MLP_LAYERS` as plain calls (None: unknown)."""
    layers = mlp_layers(module)
    if layers is None:
        return None
    return [
        _Linear(layer) if isinstance(layer, nn.Linear) else th.relu if isinstance(layer, nn.ReLU) else th.tanh
        for layer in layers
    ]


def _chain(ops: Sequence[Op]) -> Op:
    def forward(x: th.Tensor) -> th.Tensor:
        for op in ops:
            x = op(x)
        return x

    return forward


def _gaussian_log_prob(actions: th.Tensor, mean: th.Tensor, std: th.Tensor) -> th.Tensor:
    """``torch.distributions.Normal.log_prob`` op for op, summed over action dimensions (``sum_independent_dims``)."""
    return (-((actions - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI).sum(dim=1)


def fast_path_supported(model: OnPolicyAlgorithm) -> bool:
    """
    Whether :func:`collect_rollouts_fast` applies (else SB3's collector is used): a policy whose forward pass is
    exactly SB3's (:func:`~sb3_gae.common.policy_shapes.is_standard_actor_critic`), without gSDE or a squashed
    output.
    """
    policy = model.policy
    return is_standard_actor_critic(policy) and not model.use_sde and not policy.squash_output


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
        actor_ops = _layer_ops(policy.mlp_extractor.policy_net)
        action_ops = _layer_ops(policy.action_net)
        critic_ops = _layer_ops(policy.mlp_extractor.value_net)
        head_ops = _layer_ops(policy.value_net)
        # unknown layers: the modules themselves (same numbers, more overhead)
        self.actor = policy.mlp_extractor.policy_net if actor_ops is None else _chain(actor_ops)
        self.action_head = policy.action_net if action_ops is None else _chain(action_ops)
        self.critic = policy.mlp_extractor.value_net if critic_ops is None else _chain(critic_ops)
        self.value_head = policy.value_net if head_ops is None else _chain(head_ops)
        self.actor_ops, self.action_ops = actor_ops or [], action_ops or []
        self.gaussian = type(policy.action_dist) is DiagGaussianDistribution
        self._action_shape: tuple[int, ...] = tuple(policy.action_space.shape or ())
        self._std: th.Tensor | None = None
        # the batched path: a flat Box observation (float dtype, as the buffer stores float32), a Gaussian
        # policy and a critic made of known layers
        self.batched_ok = (
            self.plain_box
            and self.gaussian
            and np.issubdtype(space.dtype, np.floating)  # type: ignore[arg-type]
            and critic_ops is not None
            and head_ops is not None
            and actor_ops is not None
            and action_ops is not None
            and len(action_ops) == 1
            and isinstance(action_ops[0], _Linear)
            and policy.device.type == "cpu"
        )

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

    def std(self, mean: th.Tensor) -> th.Tensor:
        if self._std is None or self._std.shape != mean.shape:
            # DiagGaussianDistribution.proba_distribution: ones_like(mean) * exp(log_std), fixed during a rollout
            self._std = th.ones_like(mean) * self.policy.log_std.exp()
        return self._std

    def __call__(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        pi_features, vf_features = self.features(obs)
        latent_pi = self.actor(pi_features)
        values = self.value_head(self.critic(vf_features))
        mean = self.action_head(latent_pi)
        if not self.gaussian:
            distribution = self.policy._get_action_dist_from_latent(latent_pi)
            actions = distribution.get_actions(deterministic=False)
            return actions.reshape((-1, *self._action_shape)), values, distribution.log_prob(actions)
        std = self.std(mean)
        # torch.distributions.Normal.rsample and .log_prob, op for op, then SB3's sum over action dimensions
        eps = th.empty(mean.shape, dtype=mean.dtype, device=mean.device).normal_()
        actions = mean + eps * std
        return actions.reshape((-1, *self._action_shape)), values, _gaussian_log_prob(actions, mean, std)


class _RolloutActor:
    """
    The batched path's per-step work for one rollout: the actor and the sample, with SB3's bits.

    The parameters are used through ``detach()`` views (same storage, so in-place updates are still seen, and
    no autograd graph is built, which spares a ``no_grad`` block per step); the observation is cast to
    float32 into one staging tensor (``.float()``'s rounding); the action head writes the mean straight into
    a per-rollout array (the log-probabilities need it at the end) and the generator the noise into one
    staging tensor; ``mean + eps * std`` is evaluated in numpy (IEEE float32, the same bits as torch)
    straight into the buffer's action row.
    """

    def __init__(self, lean: _LeanPolicy, n_steps: int, n_envs: int):
        policy = lean.policy
        (head,) = lean.action_ops
        assert isinstance(head, _Linear)
        self.actor = _chain([op.detached() if isinstance(op, _Linear) else op for op in lean.actor_ops])
        self.head_weight_t = head.weight.detach().t()
        self.head_bias = None if head.bias is None else head.bias.detach()
        obs_dim = int(np.prod(policy.observation_space.shape or ()))
        self.stage = th.empty((n_envs, obs_dim), dtype=th.float32)
        self.stage_np = self.stage.numpy()
        action_dim = int(np.prod(policy.action_space.shape or ()))
        self.means = np.empty((n_steps, n_envs, action_dim), dtype=np.float32)
        self.mean_rows = list(th.from_numpy(self.means).unbind(0))
        self.eps = th.empty((n_envs, action_dim), dtype=th.float32)
        self.eps_np = self.eps.numpy()
        with th.no_grad():
            mean_shape = th.empty((n_envs, action_dim))
            self.std = lean.std(mean_shape).numpy()  # ones_like(mean) * exp(log_std)
        self.n_envs = n_envs

    def __call__(self, obs: np.ndarray, pos: int, out: np.ndarray) -> None:
        """Sample the actions for ``obs`` into ``out`` (the buffer's action row) and keep the mean of row ``pos``."""
        np.copyto(self.stage_np, obs.reshape(self.n_envs, -1), casting="same_kind")
        latent = self.actor(self.stage)
        # F.linear on a 2-D input is addmm(bias, x, weight.t())
        if self.head_bias is None:
            th.mm(latent, self.head_weight_t, out=self.mean_rows[pos])
        else:
            th.addmm(self.head_bias, latent, self.head_weight_t, out=self.mean_rows[pos])
        self.eps.normal_()
        np.multiply(self.eps_np, self.std, out=out)
        np.add(self.means[pos], out, out=out)


def _supports_batched_buffer(rollout_buffer: RolloutBuffer) -> bool:
    return type(rollout_buffer) in (RolloutBuffer, LambdaReturnRolloutBuffer)


def _finish_batched(lean: _LeanPolicy, buffer: RolloutBuffer, means: np.ndarray, n_steps: int, n_envs: int) -> None:
    """Fill ``values`` and ``log_probs`` of the first ``n_steps`` rows of the buffer, in one evaluation each."""
    if n_steps == 0:
        return
    with th.no_grad():
        # preprocess_obs: .float() (the buffer keeps the observation space dtype)
        observations = th.from_numpy(buffer.observations[:n_steps].reshape(n_steps * n_envs, -1)).float()
        values = lean.value_head(lean.critic(observations))
        actions = th.from_numpy(buffer.actions[:n_steps].reshape(n_steps * n_envs, -1))
        rollout_means = th.from_numpy(means[:n_steps].reshape(n_steps * n_envs, -1))
        log_probs = _gaussian_log_prob(actions, rollout_means, lean.std(rollout_means[:n_envs])[:1])
    buffer.values[:n_steps] = values.numpy().reshape(n_steps, n_envs)
    buffer.log_probs[:n_steps] = log_probs.numpy().reshape(n_steps, n_envs)
    if isinstance(buffer, LambdaReturnRolloutBuffer):
        buffer.record_episode_steps_batch(n_steps)


def _lean_policy_of(model: OnPolicyAlgorithm) -> _LeanPolicy:
    """The model's :class:`_LeanPolicy`, built again when the model's policy object changed (e.g. a load)."""
    lean: _LeanPolicy | None = getattr(model, "_lean_policy", None)
    if lean is None or lean.policy is not model.policy:
        lean = _LeanPolicy(model.policy)
        model._lean_policy = lean  # type: ignore[attr-defined]
    return lean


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
    self = model  # SB3's name for the algorithm in the callbacks' locals
    policy = model.policy
    policy.set_training_mode(False)
    lean = _lean_policy_of(model)
    lean.start_rollout(env.num_envs)
    if lean.batched_ok and _supports_batched_buffer(rollout_buffer) and not isinstance(model._last_obs, dict):
        return _collect_batched(model, lean, env, callback, rollout_buffer, n_rollout_steps)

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

        _bootstrap_timeouts(lean, policy, rewards, dones, infos, gamma)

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


def _bootstrap_timeouts(
    lean: _LeanPolicy, policy: BasePolicy, rewards: np.ndarray, dones: np.ndarray, infos: list[dict], gamma: float
) -> None:
    """SB3's timeout bootstrap: add γ V(terminal observation) to the reward of a truncated episode."""
    for idx, done in enumerate(dones):
        if done and infos[idx].get("terminal_observation") is not None and infos[idx].get("TimeLimit.truncated", False):
            terminal_obs = policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
            with th.no_grad():
                terminal_value = lean.values(terminal_obs)[0]  # type: ignore[arg-type]
            rewards[idx] += gamma * terminal_value


def _collect_batched(
    model: OnPolicyAlgorithm,
    lean: _LeanPolicy,
    env: VecEnv,
    callback: BaseCallback,
    rollout_buffer: RolloutBuffer,
    n_rollout_steps: int,
) -> bool:
    """
    The loop of :func:`collect_rollouts_fast` for a Box observation and a Gaussian policy: per step only the
    actor and the sample (:class:`_RolloutActor`); the critic, the log-probabilities and the episode
    timesteps once, on the whole rollout, at the end.
    The buffer's ``add`` is inlined.
    """
    self = model  # SB3's name for the algorithm in the callbacks' locals
    policy = model.policy
    n_steps = 0
    buffer = rollout_buffer
    buffer.reset()
    callback.on_rollout_start()
    n_envs = env.num_envs
    low = model.action_space.low  # type: ignore[attr-defined]
    high = model.action_space.high  # type: ignore[attr-defined]
    action_shape = (-1, *model.action_space.shape)  # type: ignore[misc]
    gamma = model.gamma
    actor = _RolloutActor(lean, buffer.buffer_size, n_envs)
    buffer_observations, buffer_actions = buffer.observations, buffer.actions
    buffer_rewards, buffer_starts = buffer.rewards, buffer.episode_starts
    update_info_buffer = model._update_info_buffer
    new_obs: Any = None
    dones: np.ndarray = np.zeros(n_envs, dtype=bool)
    # SB3's names for the per-step policy outputs: None here (they are in the buffer at on_rollout_end)
    obs_tensor = values = log_probs = None
    pos = 0

    while n_steps < n_rollout_steps:
        obs = model._last_obs
        pos = buffer.pos
        actor(obs, pos, buffer_actions[pos])  # type: ignore[arg-type]
        actions = buffer_actions[pos].reshape(action_shape)
        clipped_actions = np.minimum(np.maximum(actions, low), high)  # np.clip, without its wrapper

        new_obs, rewards, dones, infos = env.step(clipped_actions)
        model.num_timesteps += n_envs

        callback.update_locals(locals())
        if not callback.on_step():
            _finish_batched(lean, buffer, actor.means, pos, n_envs)
            return False

        update_info_buffer(infos, dones)
        n_steps += 1

        if dones.any():
            _bootstrap_timeouts(lean, policy, rewards, dones, infos, gamma)

        # RolloutBuffer.add without the value and the log-probability (they come at the end)
        buffer_observations[pos] = obs
        buffer_rewards[pos] = rewards
        buffer_starts[pos] = model._last_episode_starts
        buffer.pos = pos + 1
        model._last_obs = new_obs
        model._last_episode_starts = dones

    buffer.full = buffer.pos == buffer.buffer_size
    _finish_batched(lean, buffer, actor.means, buffer.pos, n_envs)
    with th.no_grad():
        values = lean.values(obs_as_tensor(new_obs, model.device))  # type: ignore[arg-type]

    rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
    callback.update_locals(locals())
    callback.on_rollout_end()
    return True
