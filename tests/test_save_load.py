"""save/load round trips: identical predictions, every hyperparameter back, and learning continues."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_contrib import TRPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox
from stable_baselines3.common.save_util import load_from_zip_file

from sb3_gae import GAETRPO, LambdaReturnRolloutBuffer, NonFiniteError


@pytest.mark.parametrize("env", [IdentityEnv(4), IdentityEnvBox(eps=0.5)], ids=["Discrete", "Box"])
def test_save_load_identical_and_continues(tmp_path, env):
    model = GAETRPO("MlpPolicy", env, n_steps=64, gae_lambda=0.92, vf_lambda=0.8, vf_target_kl=0.03, seed=0)
    model.learn(128)
    obs = np.stack([env.observation_space.sample() for _ in range(20)])
    actions, _ = model.predict(obs, deterministic=True)
    with th.no_grad():
        values = model.policy.predict_values(model.policy.obs_to_tensor(obs)[0])
    model.save(tmp_path / "model")

    loaded = GAETRPO.load(tmp_path / "model", env=env)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    with th.no_grad():
        assert th.equal(loaded.policy.predict_values(loaded.policy.obs_to_tensor(obs)[0]), values)
    for name in ("gae_lambda", "vf_lambda", "vf_target_kl", "target_kl", "n_steps", "advantage_estimator"):
        assert getattr(loaded, name) == getattr(model, name)
    assert loaded.rollout_buffer.vf_lambda == 0.8

    # the reloaded model's trust-region steps move the reloaded parameters
    before = th.nn.utils.parameters_to_vector(loaded.policy.parameters()).detach().clone()
    loaded.learn(128, reset_num_timesteps=False)
    assert loaded.num_timesteps == 256
    after = th.nn.utils.parameters_to_vector(loaded.policy.parameters()).detach()
    assert not th.equal(before, after)
    assert {id(p) for p in loaded._actor_params} | {id(p) for p in loaded._critic_params} == {
        id(p) for p in loaded.policy.parameters()
    }


class _ImageEnv(gym.Env):
    observation_space = spaces.Box(0, 255, (36, 36, 1), dtype=np.uint8)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


class _DictEnv(_ImageEnv):
    observation_space = spaces.Dict({"image": _ImageEnv.observation_space, "vector": spaces.Box(-1, 1, (3,))})


@pytest.mark.parametrize(("policy", "env_class"), [("CnnPolicy", _ImageEnv), ("MultiInputPolicy", _DictEnv)])
def test_policy_save_load_round_trip(tmp_path, policy, env_class):
    """Issue 16: policy.save / type(policy).load keep GAETRPO's separate (unshared) features extractors."""
    model = GAETRPO(policy, env_class(), n_steps=64, seed=0)
    assert not model.policy.share_features_extractor
    model.policy.save(tmp_path / "policy.pth")
    loaded = type(model.policy).load(tmp_path / "policy.pth")
    assert not loaded.share_features_extractor
    state, loaded_state = model.policy.state_dict(), loaded.state_dict()
    assert state.keys() == loaded_state.keys()
    for key in state:
        assert th.equal(state[key], loaded_state[key]), key


def test_trpo_zip_gets_the_lambda_return_buffer(tmp_path):
    """Issue 16: an sb3-contrib TRPO zip loaded by GAETRPO gets the λ-return twin of SB3's buffer, with a warning."""
    TRPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, gae_lambda=0.9, seed=0).save(tmp_path / "trpo")
    with pytest.warns(UserWarning, match="LambdaReturnRolloutBuffer"):
        model = GAETRPO.load(tmp_path / "trpo", env=gym.make("CartPole-v1"))
    assert type(model.rollout_buffer) is LambdaReturnRolloutBuffer
    assert model.rollout_buffer.vf_lambda == model.vf_lambda == 1.0 and model.rollout_buffer.gae_lambda == 0.9
    model.learn(64)  # trains, and the targets are the model's λ_v = 1 Monte-Carlo returns
    buffer = model.rollout_buffer
    assert np.isfinite(buffer.returns).all()


class _NaNReward(gym.Env):
    observation_space = spaces.Box(-1, 1, (2,))
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.zeros(2, np.float32), float("nan"), False, False, {}


def test_nan_reward_is_reported_with_any_buffer_class():
    """Issue 16: the reward check does not depend on the buffer class."""

    class PlainBuffer(RolloutBuffer):
        pass

    model = GAETRPO("MlpPolicy", _NaNReward(), n_steps=16, gae_lambda=0.9, vf_lambda=0.9, rollout_buffer_class=PlainBuffer)
    before = th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone()
    with pytest.raises(NonFiniteError, match="rewards"):
        model.learn(16)
    assert th.equal(before, th.nn.utils.parameters_to_vector(model.policy.parameters()))


def test_zip_from_before_issue_18_loads_without_hand_curvature(tmp_path):
    """Zips saved while the hand-written curvature products existed carry ``hand_curvature``: it is dropped."""
    env = IdentityEnvBox(eps=0.5)
    model = GAETRPO("MlpPolicy", env, n_steps=64, seed=0)
    model.hand_curvature = False  # what such a zip's data held (True was the default)
    model.save(tmp_path / "old")
    data, _, _ = load_from_zip_file(tmp_path / "old")
    assert data["hand_curvature"] is False  # the key really is in the zip

    loaded = GAETRPO.load(tmp_path / "old", env=env)
    assert not hasattr(loaded, "hand_curvature")
    loaded.learn(64)  # and it trains with the one (autograd) curvature path
    loaded.save(tmp_path / "new")
    assert "hand_curvature" not in load_from_zip_file(tmp_path / "new")[0]
