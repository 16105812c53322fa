"""learn() on every supported space, the identity tasks, seeding, the paper's defaults, the training loop order."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import (
    FakeImageEnv,
    IdentityEnv,
    IdentityEnvBox,
    IdentityEnvMultiBinary,
    IdentityEnvMultiDiscrete,
    SimpleMultiObsEnv,
)
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_gae import GAETRPO, LambdaReturnDictRolloutBuffer, LambdaReturnRolloutBuffer, NonFiniteError


@pytest.mark.parametrize(
    "env",
    [IdentityEnv(4), IdentityEnvBox(eps=0.5), IdentityEnvMultiDiscrete(3), IdentityEnvMultiBinary(3)],
    ids=["Discrete", "Box", "MultiDiscrete", "MultiBinary"],
)
def test_learn_action_spaces(env):
    model = GAETRPO("MlpPolicy", env, n_steps=128, seed=0)
    model.learn(256)
    assert model.num_timesteps == 256
    assert isinstance(model.rollout_buffer, LambdaReturnRolloutBuffer)


def test_learn_dict_observations():
    model = GAETRPO("MultiInputPolicy", SimpleMultiObsEnv(random_start=False), n_steps=64, seed=0)
    model.learn(128)
    assert isinstance(model.rollout_buffer, LambdaReturnDictRolloutBuffer)


def test_learn_image_observations():
    env = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=True)
    model = GAETRPO("CnnPolicy", env, n_steps=32, seed=0, policy_kwargs={"features_extractor_kwargs": {"features_dim": 16}})
    model.learn(64)
    # separate networks by default, so the critic has its own CNN
    assert model.policy.vf_features_extractor is not model.policy.features_extractor


def test_learn_with_gsde_and_vecnormalize():
    venv = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=0))
    model = GAETRPO("MlpPolicy", venv, n_steps=64, use_sde=True, sde_sample_freq=4, seed=0)
    model.learn(256, progress_bar=True)
    assert model.num_timesteps == 256


def test_paper_defaults():
    model = GAETRPO("MlpPolicy", "Pendulum-v1")
    assert model.gamma == 0.99 and model.vf_lambda == 1.0
    policy = model.policy
    linear = [m for m in policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)]
    assert [m.out_features for m in linear] == [50, 50]
    assert all(isinstance(m, th.nn.ReLU) for m in policy.mlp_extractor.policy_net if not isinstance(m, th.nn.Linear))
    linear = [m for m in policy.mlp_extractor.value_net if isinstance(m, th.nn.Linear)]
    assert [m.out_features for m in linear] == [50, 50]
    actor = {id(p) for p in model._actor_params}
    critic = {id(p) for p in model._critic_params}
    assert not actor & critic
    assert actor | critic == {id(p) for p in policy.parameters()}


@pytest.mark.parametrize(
    ("env", "n_steps", "timesteps"),
    [(IdentityEnv(4), 250, 3000), (IdentityEnvBox(eps=0.5), 250, 6000)],
    ids=["Discrete", "Box"],
)
def test_identity_is_learned(env, n_steps, timesteps):
    # SB3's test_identity.py threshold: 90 of the 100 reward of an episode, over 20 episodes
    venv = DummyVecEnv([lambda: env])
    model = GAETRPO("MlpPolicy", venv, gamma=0.4, n_steps=n_steps, target_kl=0.05, seed=3)
    model.learn(timesteps)
    evaluate_policy(model, venv, n_eval_episodes=20, reward_threshold=90, warn=False)


def test_seeded_runs_are_identical():
    def run():
        model = GAETRPO("MlpPolicy", "CartPole-v1", n_steps=128, seed=7)
        model.learn(384)
        return th.nn.utils.parameters_to_vector(model.policy.parameters()).detach()

    first, second = run(), run()
    assert th.equal(first, second)


def test_no_value_function_mode_keeps_v_at_zero():
    model = GAETRPO("MlpPolicy", "CartPole-v1", n_steps=128, advantage_estimator="no_value_function", seed=0)
    critic_before = [p.detach().clone() for p in model._critic_params]
    model.learn(384)
    obs = th.as_tensor(np.random.default_rng(0).normal(size=(10, 4)), dtype=th.float32)
    with th.no_grad():
        assert th.equal(model.policy.predict_values(obs), th.zeros(10, 1))
    # the critic never moved, the policy did
    assert all(th.equal(a, b) for a, b in zip(model._critic_params, critic_before, strict=True))
    assert model.logger.name_to_value.get("train/vf_step_accepted") is None


def test_no_value_function_cut_episode_has_no_gradient():
    """Issue 16: the episode cut at the rollout's end reaches the policy step with advantage exactly 0."""
    model = GAETRPO("MlpPolicy", "CartPole-v1", n_steps=128, advantage_estimator="no_value_function", seed=0)
    seen = []
    step = model._policy_step

    def spy(observations, actions, old_log_prob, advantages):
        seen.append(advantages.clone())
        return step(observations, actions, old_log_prob, advantages)

    model._policy_step = spy
    model.learn(128)
    buffer = model.rollout_buffer
    masked = int((buffer.advantages == 0).sum())  # the cut episode (plus timesteps with a single sample)
    assert masked > 0
    assert int((seen[0] == 0).sum()) == masked  # still 0 after standardisation (scale only)
    assert seen[0].std().item() == pytest.approx(1.0, rel=1e-4)


class _SharedLinearExtractor(BaseFeaturesExtractor):
    def __init__(self, observation_space, features_dim=8):
        super().__init__(observation_space, features_dim)
        self.linear = th.nn.Linear(int(np.prod(observation_space.shape)), features_dim)

    def forward(self, observations):
        return th.tanh(self.linear(observations))


def test_shared_extractor_value_step_uses_the_rollouts_v_old():
    """Issue 16: with a shared features extractor the policy step moves V; σ² and V_old are the rollout's (φ_old)."""
    policy_kwargs = {"share_features_extractor": True, "features_extractor_class": _SharedLinearExtractor}
    model = GAETRPO("MlpPolicy", "Pendulum-v1", n_steps=256, seed=0, policy_kwargs=policy_kwargs)
    captured = {}
    step = model._value_step

    def spy(observations, targets, values_old):
        with th.no_grad():
            captured["after_policy_step"] = model.policy.predict_values(observations).flatten().clone()
        captured["values_old"] = values_old.clone()
        return step(observations, targets, values_old)

    model._value_step = spy
    model.learn(256)
    buffer = model.rollout_buffer  # flattened by get(), same values
    assert model.logger.name_to_value["train/is_line_search_success"] == 1.0  # the policy step moved the extractor
    rollout_sigma2 = float(np.mean((buffer.values.astype(np.float64) - buffer.returns) ** 2))
    assert model.logger.name_to_value["train/vf_sigma2"] == pytest.approx(rollout_sigma2, rel=1e-6)
    np.testing.assert_array_equal(np.sort(captured["values_old"].numpy()), np.sort(buffer.values.flatten()))
    assert not th.allclose(captured["after_policy_step"], captured["values_old"], rtol=0, atol=1e-6)


class _HugeReward(gym.Env):
    observation_space = spaces.Box(-1, 1, (2,))
    action_space = spaces.Discrete(2)

    def __init__(self, reward):
        self.reward = reward

    def reset(self, *, seed=None, options=None):
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.full(2, 0.5, np.float32), self.reward, False, False, {}


@pytest.mark.parametrize(("reward", "match"), [(1e30, "σ²"), (1e37, "advantages|returns")])
def test_float32_overflow_is_an_error(reward, match):
    """Issue 16: σ² (float64) beyond float32, or advantages that overflow their float32 cast, stop training loudly."""
    model = GAETRPO("MlpPolicy", _HugeReward(reward), n_steps=64, seed=0)
    before = th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone()
    with pytest.raises(NonFiniteError, match=match), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's own overflow warnings on the way
        model.learn(64)
    assert th.equal(before, th.nn.utils.parameters_to_vector(model.policy.parameters()))  # neither step was taken


def test_time_limit_bootstrapped_exactly_once():
    """A truncated episode's last reward holds γ V(s_T) once (added by SB3's collector), and the buffer adds nothing."""

    class Counter(gym.Env):
        observation_space = spaces.Box(0, 10, (1,))
        action_space = spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            self.t = 0
            return np.array([0.0], dtype=np.float32), {}

        def step(self, action):
            self.t += 1
            return np.array([self.t], dtype=np.float32), 1.0, False, False, {}

    venv = make_vec_env(lambda: gym.wrappers.TimeLimit(Counter(), max_episode_steps=4), n_envs=1)
    gamma = 0.9
    model = GAETRPO("MlpPolicy", venv, n_steps=10, gamma=gamma, gae_lambda=1.0, vf_lambda=1.0, seed=0)
    model.learn(10)  # one rollout, then train() moves V: recompute the rollout's own values from the buffer
    buf = model.rollout_buffer
    rewards = buf.rewards.reshape(-1)
    values = buf.values.reshape(-1) if buf.values.ndim == 1 else buf.values[:, 0]
    returns = buf.returns.reshape(-1)
    # steps 3 and 7 end truncated episodes (obs 0,1,2,3 | 0,1,2,3 | 0,1)
    # rewards there = 1 + γ V(s=4) with V from the collection-time critic; the others are exactly 1
    np.testing.assert_allclose(rewards[[0, 1, 2, 4, 5, 6, 8]], 1.0)
    boot = rewards[3] - 1.0
    assert boot != 0.0 and rewards[7] == pytest.approx(rewards[3])
    # λ_v = 1 target of the first step, by hand: the bootstrap γ V(s_4) appears once, inside r_3
    expected_first = 1 + gamma + gamma**2 + gamma**3 * (1 + boot)
    assert returns[0] == pytest.approx(expected_first, rel=1e-5)
    # and advantages at λ = 1 are return − V
    np.testing.assert_allclose(buf.advantages.reshape(-1), returns - values, rtol=1e-5, atol=1e-5)
