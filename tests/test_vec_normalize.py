"""CompiledVecNormalize against SB3's VecNormalize on the same streams: statistics, outputs, pickles, the zoo's switch."""

from __future__ import annotations

import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor, VecNormalize

from sb3_gae.common.vec_env import GaeSB3VecEnv
from sb3_gae.common.vec_normalize import CompiledVecNormalize, compiled_vec_normalize


class _Stream(gym.Env):
    """Observations of several scales and offsets, random rewards, episodes that end at random (seeded)."""

    def __init__(self, dtype: Any = np.float64, dim: int = 5, seed: int = 0, top: float = 1e3) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (dim,), dtype)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._rng = np.random.default_rng(seed)
        self._scale = np.geomspace(1e-3, top, dim)

    def _obs(self) -> np.ndarray:
        return (self._rng.normal(size=self.observation_space.shape) * self._scale + self._scale).astype(
            self.observation_space.dtype
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return self._obs(), float(self._rng.normal() * 10.0), bool(self._rng.random() < 0.05), False, {}


def _pair(make: Any, **kwargs: Any) -> tuple[VecNormalize, VecNormalize]:
    return VecNormalize(make(), **kwargs), CompiledVecNormalize(make(), **kwargs)


def _dummy(n_envs: int = 7, **kwargs: Any) -> Any:
    return lambda: DummyVecEnv([lambda i=i: _Stream(seed=i, **kwargs) for i in range(n_envs)])


def _run(sb3: VecEnv, compiled: VecEnv, steps: int, exact: bool) -> int:
    """Step both with the same actions; every output and statistic must agree. Returns the episodes that ended."""
    equal = np.testing.assert_array_equal if exact else lambda a, b: np.testing.assert_allclose(a, b, rtol=2e-6, atol=1e-6)
    np.testing.assert_array_equal(sb3.reset(), compiled.reset())
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, size=(sb3.num_envs, *sb3.action_space.shape))
        a, b = sb3.step(actions), compiled.step(actions)
        assert b[0].dtype == a[0].dtype and b[1].dtype == a[1].dtype == np.float32
        equal(a[0], b[0])
        equal(a[1], b[1])
        np.testing.assert_array_equal(a[2], b[2])
        for info_a, info_b in zip(a[3], b[3], strict=True):
            assert info_a.keys() == info_b.keys()
            if "terminal_observation" in info_a:
                ended += 1
                equal(info_a["terminal_observation"], info_b["terminal_observation"])
        for name in ("obs_rms", "ret_rms") if sb3.norm_obs else ("ret_rms",):
            rms_a, rms_b = getattr(sb3, name), getattr(compiled, name)
            equal(rms_a.mean, rms_b.mean)
            equal(rms_a.var, rms_b.var)
            assert rms_a.count == rms_b.count
            assert np.shape(rms_a.mean) == np.shape(rms_b.mean)
        equal(sb3.returns, compiled.returns)
        equal(sb3.get_original_obs(), compiled.get_original_obs())
        equal(sb3.get_original_reward(), compiled.get_original_reward())
    return ended


@pytest.mark.parametrize("norm_reward", [False, True])
def test_float64_stream_bit_for_bit(norm_reward: bool) -> None:
    """Float64 observations: SB3's numbers bit for bit, step after step, terminal observations included."""
    sb3, compiled = _pair(_dummy(), norm_reward=norm_reward, clip_obs=3.0)
    assert _run(sb3, compiled, 300, exact=True) > 20


def test_float32_stream_to_rounding() -> None:
    """Float32 observations: numpy sums them in float32, the compiled loop in float64; equal to float32 rounding."""
    sb3, compiled = _pair(_dummy(dtype=np.float32), norm_reward=True)
    assert _run(sb3, compiled, 300, exact=False) > 20


def test_robots_batched_stream_bit_for_bit() -> None:
    """The stack sb3-gae train runs (GaeSB3VecEnv, VecMonitor): the humanoid falls, worlds reset, SB3's numbers."""
    sb3, compiled = _pair(lambda: VecMonitor(GaeSB3VecEnv("GaeHumanoid-v0", n_envs=6, seed=3)), norm_reward=False)
    assert _run(sb3, compiled, 120, exact=True) > 0


def test_evaluation_mode_keeps_statistics() -> None:
    """training=False: the statistics do not move; the observations are normalized by the frozen ones, as SB3's."""
    sb3, compiled = _pair(_dummy())
    _run(sb3, compiled, 50, exact=True)
    for env in (sb3, compiled):
        env.training = False
    frozen = compiled.obs_rms.mean.copy(), compiled.ret_rms.var
    _run(sb3, compiled, 50, exact=True)
    np.testing.assert_array_equal(compiled.obs_rms.mean, frozen[0])
    assert compiled.ret_rms.var == frozen[1]


def test_other_spaces_take_sb3_path() -> None:
    """A Dict observation space or norm_obs=False runs SB3's own step_wait (same outputs)."""

    def make_dict() -> DummyVecEnv:
        return DummyVecEnv(
            [
                lambda: gym.wrappers.TransformObservation(
                    _Stream(), lambda o: {"x": o}, spaces.Dict({"x": spaces.Box(-np.inf, np.inf, (5,), np.float64)})
                )
            ]
        )

    sb3, compiled = VecNormalize(make_dict()), CompiledVecNormalize(make_dict())
    assert not compiled._compiled()
    sb3.reset(), compiled.reset()
    for _ in range(20):
        a, b = sb3.step(np.zeros((1, 1))), compiled.step(np.zeros((1, 1)))
        np.testing.assert_array_equal(a[0]["x"], b[0]["x"])
    sb3, compiled = _pair(_dummy(), norm_obs=False)
    assert not compiled._compiled()
    _run(sb3, compiled, 50, exact=True)
    sb3, compiled = _pair(_dummy(dtype=np.float16, top=10.0))  # no float16 in Numba: SB3's own arithmetic
    assert not compiled._compiled()
    _run(sb3, compiled, 50, exact=True)


def test_pickles_are_plain_vecnormalize(tmp_path: Any) -> None:
    """save() writes SB3's VecNormalize (loadable without this class); the statistics round-trip exactly."""
    compiled = CompiledVecNormalize(_dummy()(), norm_reward=True)
    compiled.reset()
    for _ in range(30):
        compiled.step(np.zeros((compiled.num_envs, 1)))
    path = tmp_path / "vecnormalize.pkl"
    compiled.save(path)
    with open(path, "rb") as f:
        assert b"CompiledVecNormalize" not in f.read()
    loaded = VecNormalize.load(str(path), _dummy()())
    assert type(loaded) is VecNormalize
    np.testing.assert_array_equal(loaded.obs_rms.mean, compiled.obs_rms.mean)
    np.testing.assert_array_equal(loaded.obs_rms.var, compiled.obs_rms.var)
    assert loaded.obs_rms.count == compiled.obs_rms.count and loaded.ret_rms.var == compiled.ret_rms.var
    assert type(pickle.loads(pickle.dumps(compiled))) is VecNormalize


def test_switch_converts_only_sb3_vecnormalize() -> None:
    """compiled_vec_normalize keeps the statistics and the inner env; other VecEnvs come back as they are."""
    env = VecNormalize(_dummy()())
    env.reset()
    env.step(np.zeros((env.num_envs, 1)))
    compiled = compiled_vec_normalize(env)
    assert type(compiled) is CompiledVecNormalize
    assert compiled.venv is env.venv and compiled.obs_rms is env.obs_rms and compiled.training == env.training
    inner = _dummy()()
    assert compiled_vec_normalize(inner) is inner
    assert compiled_vec_normalize(compiled) is compiled


def test_zoo_manager_builds_and_resumes_compiled(tmp_path: Any) -> None:
    """sb3-gae train's manager (rl-zoo3's _maybe_normalize) gives the compiled class, built and loaded from a checkpoint."""
    from sb3_gae.checkpoints import ResumableExperimentManager

    manager = object.__new__(ResumableExperimentManager)  # only what _maybe_normalize reads
    manager.trained_agent, manager.env_name, manager.verbose = "", "Stream-v0", 0
    manager.normalize, manager.normalize_kwargs, manager.resume_from = True, {"norm_reward": False}, None
    manager.save_path = str(tmp_path)
    built = manager._maybe_normalize(_dummy()(), eval_env=False)
    assert type(built) is CompiledVecNormalize and built.training and not built.norm_reward
    evaluation = manager._maybe_normalize(_dummy()(), eval_env=True)
    assert type(evaluation) is CompiledVecNormalize and not evaluation.training
    built.reset()
    built.step(np.zeros((built.num_envs, 1)))
    built.save(tmp_path / "rl_model_vecnormalize_7_steps.pkl")
    manager.resume_from = (7, {"vecnormalize": True})
    resumed = manager._maybe_normalize(_dummy()(), eval_env=False)
    assert type(resumed) is CompiledVecNormalize and resumed.obs_rms.count == built.obs_rms.count
