"""Bad input is refused at construction; non-finite data is reported before any parameter changes."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer

from sb3_gae import GAETRPO, NonFiniteError

BAD = [
    ("gamma", 0.0, r"\(0.0, 1.0\]"),
    ("gamma", 1.5, r"\(0.0, 1.0\]"),
    ("gae_lambda", -0.1, r"\[0.0, 1.0\]"),
    ("gae_lambda", 1.01, r"\[0.0, 1.0\]"),
    ("vf_lambda", 2.0, r"\[0.0, 1.0\]"),
    ("vf_lambda", float("nan"), r"\[0.0, 1.0\]"),
    ("target_kl", 0.0, r"\(0.0, inf\)"),
    ("target_kl", -1.0, r"\(0.0, inf\)"),
    ("vf_target_kl", 0.0, r"\(0.0, inf\)"),
    ("vf_target_kl", float("inf"), r"\(0.0, inf\)"),
    ("cg_max_steps", 0, r"\[1, inf\]"),
    ("cg_max_steps", 2.5, "an integer"),
    ("vf_cg_max_steps", -3, r"\[1, inf\]"),
    ("cg_damping", -0.1, r"\[0.0, inf\)"),
    ("vf_cg_damping", -1e-3, r"\[0.0, inf\)"),
    ("line_search_shrinking_factor", 1.0, r"\(0.0, 1.0\)"),
    ("line_search_shrinking_factor", 0.0, r"\(0.0, 1.0\)"),
    ("line_search_max_iter", 0, r"\[1, inf\]"),
    ("n_steps", 0, r"\[1, inf\]"),
    ("curvature_sub_sampling_factor", 0, r"\[1, inf\]"),
    ("sub_sampling_factor", 1.5, "an integer"),
    ("advantage_estimator", "td", "gae"),
]


@pytest.mark.parametrize(("name", "value", "allowed"), BAD, ids=[f"{n}={v}" for n, v, _ in BAD])
def test_bad_hyperparameters_raise_naming_the_parameter(name, value, allowed):
    with pytest.raises(ValueError, match=name) as info:
        GAETRPO("MlpPolicy", "CartPole-v1", **{name: value})
    assert info.match(allowed)


def test_single_sample_batch_cannot_be_normalised():
    with pytest.raises(ValueError, match="n_steps \\* n_envs"):
        GAETRPO("MlpPolicy", "CartPole-v1", n_steps=1)


def test_foreign_buffer_cannot_carry_vf_lambda():
    with pytest.raises(ValueError, match="rollout_buffer_class"):
        GAETRPO("MlpPolicy", "CartPole-v1", rollout_buffer_class=RolloutBuffer, gae_lambda=0.9, vf_lambda=1.0)
    GAETRPO("MlpPolicy", "CartPole-v1", rollout_buffer_class=RolloutBuffer, gae_lambda=0.9, vf_lambda=0.9)


class NaNAfter(gym.Env):
    """Finite for `after` steps, then a NaN in the reward or in the observation."""

    observation_space = spaces.Box(-1, 1, (3,))
    action_space = spaces.Discrete(2)

    def __init__(self, where: str, after: int = 100):
        self.where, self.after, self.t = where, after, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.full(3, 0.1, dtype=np.float32)
        reward = 1.0
        if self.t > self.after:
            if self.where == "rewards":
                reward = float("nan")
            else:
                obs[1] = np.inf
        return obs, reward, False, self.t % 20 == 0, {}


@pytest.mark.parametrize("where", ["rewards", "observations"])
def test_non_finite_env_data_raises_before_any_update(where):
    model = GAETRPO("MlpPolicy", NaNAfter(where), n_steps=64, seed=0)
    model.learn(64)  # first batch is clean: one update happens
    before = th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone()
    with pytest.raises(NonFiniteError, match=f"Non-finite {where}"):
        model.learn(64, reset_num_timesteps=False)
    after = th.nn.utils.parameters_to_vector(model.policy.parameters()).detach()
    assert th.equal(before, after)
    assert th.isfinite(after).all()
