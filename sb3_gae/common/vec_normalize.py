"""
SB3's ``VecNormalize`` with its per-step statistics and normalization in one compiled loop.

``sb3-gae train`` wraps the batched robots (32 worlds per step) in ``VecNormalize``; SB3's ``step_wait``
spends about 100 µs per step in numpy calls on a 32 × 33 array (``np.mean`` and ``np.var`` of the
observations, the running moments, the normalization and clip, the discounted-return statistics and a Python
loop over the environments), about a tenth of the 32 worlds' physics. :class:`CompiledVecNormalize` does the
same arithmetic, in the same order, in one Numba loop (``benchmarks/vec_normalize.py`` times the two side by
side; docs/vector_envs.md, "Speed").

It is SB3's class in everything but ``step_wait``'s arithmetic: the same attributes, the same ``normalize_obs``,
``reset``, ``save``/``load``, and its pickles are plain ``VecNormalize`` pickles (loadable without this
package). Observations of float64 (the robots') give SB3's statistics and observations bit for bit; float32
observations are summed in float64 where numpy sums them in float32, so their moments equal SB3's to float32
rounding (``tests/test_vec_normalize.py``). Anything else (dict or image observations, ``norm_obs=False``, a
``RunningMeanStd`` of another shape) goes to SB3's ``step_wait`` unchanged.

:func:`compiled_vec_normalize` turns the ``VecNormalize`` that rl-zoo3 builds or loads into this class (the one
switch: ``ResumableExperimentManager._maybe_normalize``).
"""

from __future__ import annotations

import copyreg
from typing import Any

import numba
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

__all__ = ["CompiledVecNormalize", "compiled_vec_normalize"]

#: the observation dtypes of the compiled path (Numba has no float16)
_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))


@numba.njit(cache=True, nogil=True)
def _moments(
    batch: NDArray[Any], mean: NDArray[np.float64], var: NDArray[np.float64], count: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:  # pragma: no cover (compiled; tested through the class)
    """``RunningMeanStd.update(batch)`` op for op: numpy's ``mean``/``var`` along axis 0, then ``update_from_moments``."""
    n, d = batch.shape
    new_mean = np.empty(d)
    new_var = np.empty(d)
    for j in range(d):
        total = 0.0
        for i in range(n):
            total += batch[i, j]
        batch_mean = total / n
        squares = 0.0
        for i in range(n):
            diff = batch[i, j] - batch_mean
            squares += diff * diff
        batch_var = squares / n
        new_mean[j], new_var[j] = _combine(mean[j], var[j], count, batch_mean, batch_var, n)
    return new_mean, new_var, n + count


@numba.njit(cache=True, nogil=True)
def _combine(
    mean: float, var: float, count: float, batch_mean: float, batch_var: float, n: int
) -> tuple[float, float]:  # pragma: no cover (compiled; tested through the class)
    """``RunningMeanStd.update_from_moments`` for one coordinate, op for op: the new mean and variance."""
    delta = batch_mean - mean
    tot_count = count + n
    m_2 = var * count + batch_var * n + delta * delta * count * n / (count + n)
    return mean + delta * n / tot_count, m_2 / (count + n)


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(values: NDArray[np.float64]) -> float:  # pragma: no cover (compiled; tested through the class)
    """numpy's sum of a contiguous 1-D float64 array, in its order (``pairwise_sum``: 8 partial sums, halves above 128)."""
    n = values.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += values[i]
        return total
    if n <= 128:
        r = values[:8].copy()
        last = n - n % 8
        for i in range(8, last, 8):
            for k in range(8):
                r[k] += values[i + k]
        total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for i in range(last, n):
            total += values[i]
        return total
    half = n // 2
    half -= half % 8
    return _pairwise_sum(values[:half]) + _pairwise_sum(values[half:])


@numba.njit(cache=True, nogil=True)
def _step(
    obs: NDArray[Any],
    rewards: NDArray[Any],
    dones: NDArray[np.bool_],
    mean: NDArray[np.float64],
    var: NDArray[np.float64],
    count: float,
    returns: NDArray[np.float64],
    ret_mean: float,
    ret_var: float,
    ret_count: float,
    training: bool,
    norm_reward: bool,
    gamma: float,
    epsilon: float,
    clip_obs: float,
    clip_reward: float,
) -> tuple[
    NDArray[np.float32],
    NDArray[np.float32],
    NDArray[np.float64],
    NDArray[np.float64],
    float,
    NDArray[np.float64],
    float,
    float,
    float,
]:  # pragma: no cover (compiled; tested through the class)
    """
    One ``VecNormalize.step_wait``'s arithmetic, in SB3's order: with ``training``, the observation moments
    (``obs_rms.update``: ``mean``, ``var``, ``count``) and the discounted ``returns`` with their scalar moments
    (``_update_reward``: ``ret_rms``'s ``ret_mean``, ``ret_var``, ``ret_count``); then the observations
    normalized and clipped (``normalize_obs``), the rewards scaled by the return's deviation when
    ``norm_reward`` (``normalize_reward``), both as float32; the returns of the finished envs zeroed.

    :return: ``(observations, rewards, mean, var, count, returns, ret_mean, ret_var, ret_count)``, the
        statistics new (fresh arrays)
    """
    n = obs.shape[0]
    if training:
        mean, var, count = _moments(obs, mean, var, count)
        returns, ret_mean, ret_var, ret_count = _discounted_returns(returns, rewards, gamma, ret_mean, ret_var, ret_count)
    else:
        returns = returns.copy()
    normalized = _normalized(obs, mean, var, epsilon, clip_obs)
    scaled = np.empty(n, dtype=np.float32)
    reward_scale = np.sqrt(ret_var + epsilon)
    for i in range(n):
        scaled[i] = _clip(rewards[i] / reward_scale, clip_reward) if norm_reward else rewards[i]
        if dones[i]:
            returns[i] = 0.0
    return normalized, scaled, mean, var, count, returns, ret_mean, ret_var, ret_count


@numba.njit(cache=True, nogil=True)
def _normalized(
    obs: NDArray[Any], mean: NDArray[np.float64], var: NDArray[np.float64], epsilon: float, clip: float
) -> NDArray[np.float32]:  # pragma: no cover (compiled; tested through the class)
    """``np.clip((obs - mean) / np.sqrt(var + epsilon), -clip, clip).astype(np.float32)``, rows of ``obs``."""
    n, d = obs.shape
    normalized = np.empty((n, d), dtype=np.float32)
    for j in range(d):
        scale = np.sqrt(var[j] + epsilon)
        for i in range(n):
            normalized[i, j] = _clip((obs[i, j] - mean[j]) / scale, clip)
    return normalized


@numba.njit(cache=True, nogil=True)
def _clip(value: float, bound: float) -> float:  # pragma: no cover (compiled; tested through the class)
    """``np.clip(value, -bound, bound)``: NaN stays NaN."""
    if value < -bound:
        return -bound
    if value > bound:
        return bound
    return value


@numba.njit(cache=True, nogil=True)
def _discounted_returns(
    returns: NDArray[np.float64], rewards: NDArray[Any], gamma: float, mean: float, var: float, count: float
) -> tuple[NDArray[np.float64], float, float, float]:  # pragma: no cover (compiled; tested through the class)
    """``VecNormalize._update_reward``: ``returns * gamma + rewards``, then ``ret_rms.update`` of them (numpy's sums)."""
    n = returns.shape[0]
    new_returns = np.empty(n)
    for i in range(n):
        new_returns[i] = returns[i] * gamma + rewards[i]
    batch_mean = _pairwise_sum(new_returns) / n
    squares = np.empty(n)
    for i in range(n):
        diff = new_returns[i] - batch_mean
        squares[i] = diff * diff
    batch_var = _pairwise_sum(squares) / n
    new_mean, new_var = _combine(mean, var, count, batch_mean, batch_var, n)
    return new_returns, new_mean, new_var, n + count


class CompiledVecNormalize(VecNormalize):
    """
    SB3's ``VecNormalize`` whose ``step_wait`` updates the running moments and normalizes in compiled loops
    (see the module docstring); constructed like ``VecNormalize``, or from one with :func:`compiled_vec_normalize`.
    """

    def _compiled(self) -> bool:
        """Whether ``step_wait`` takes the compiled path: flat float observations with flat statistics."""
        space = self.observation_space
        return (
            self.norm_obs
            and type(space) is spaces.Box
            and len(space.shape) == 1
            and space.dtype in _FLOATS
            and type(self.obs_rms) is RunningMeanStd
            and self.obs_rms.mean.shape == space.shape
            and np.shape(self.ret_rms.mean) == ()
        )

    def step_wait(self) -> VecEnvStepReturn:
        """SB3's ``VecNormalize.step_wait``, its arithmetic in one compiled call (the same operations, the same order)."""
        if not self._compiled():
            return super().step_wait()
        obs, rewards, dones, infos = self.venv.step_wait()
        assert isinstance(obs, np.ndarray)  # a Box space
        self.old_obs = obs
        self.old_reward = rewards
        obs_rms, ret_rms = self.obs_rms, self.ret_rms
        assert isinstance(obs_rms, RunningMeanStd)
        normalized, scaled, mean, var, count, returns, ret_mean, ret_var, ret_count = _step(
            np.ascontiguousarray(obs),
            np.ascontiguousarray(rewards),
            np.ascontiguousarray(dones, dtype=np.bool_),
            obs_rms.mean,
            obs_rms.var,
            float(obs_rms.count),
            np.ascontiguousarray(self.returns, dtype=np.float64),
            float(ret_rms.mean),
            float(ret_rms.var),
            float(ret_rms.count),
            self.training,
            self.norm_reward,
            float(self.gamma),
            float(self.epsilon),
            float(self.clip_obs),
            float(self.clip_reward),
        )
        if self.training:
            obs_rms.mean, obs_rms.var, obs_rms.count = mean, var, count
            ret_rms.mean, ret_rms.var, ret_rms.count = np.float64(ret_mean), np.float64(ret_var), ret_count
        self.returns = returns
        if dones.any():  # SB3 loops over every env; only the finished ones have a terminal observation
            for idx in np.flatnonzero(dones):
                if "terminal_observation" not in infos[idx]:
                    continue
                terminal = infos[idx]["terminal_observation"]
                if isinstance(terminal, np.ndarray) and terminal.shape == obs_rms.mean.shape:  # normalize_obs, compiled
                    rows = np.ascontiguousarray(terminal).reshape(1, -1)
                    terminal = _normalized(rows, obs_rms.mean, obs_rms.var, float(self.epsilon), float(self.clip_obs))[0]
                else:
                    terminal = self.normalize_obs(terminal)
                infos[idx]["terminal_observation"] = terminal
        return normalized, scaled, dones, infos

    def __reduce_ex__(self, protocol: Any) -> Any:
        """Pickle as SB3's ``VecNormalize``: the same state, rebuilt by ``copyreg`` as that class (``save``, ``deepcopy``)."""
        return copyreg._reconstructor, (VecNormalize, object, None), self.__getstate__()  # type: ignore[attr-defined]


def compiled_vec_normalize(env: VecEnv) -> VecEnv:
    """
    ``env`` itself, or, when it is exactly SB3's ``VecNormalize`` (built or loaded by rl-zoo3) of a flat ``Box``
    observation space, the same object's state as a :class:`CompiledVecNormalize` (same statistics, same inner env).

    :param env: the VecEnv rl-zoo3 built
    :return: ``env`` or its compiled equivalent
    """
    if type(env) is not VecNormalize:
        return env
    space = env.observation_space
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        return env
    compiled = CompiledVecNormalize.__new__(CompiledVecNormalize)
    compiled.__dict__.update(env.__dict__)
    return compiled
