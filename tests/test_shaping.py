"""§4 cost shaping (Eq. 22): the telescoping of the shaped return and the invariance of GAE advantages."""

import gymnasium as gym
import numpy as np
import pytest

from gae_envs.wrappers import PotentialShaping
from sb3_gae import GAETRPO, value_potential
from sb3_gae.common.buffers import lambda_return_advantages

GAMMA = 0.97
W = np.array([0.3, -1.2, 2.0, 0.7])


def phi(obs):
    return float(np.dot(W, obs) + 0.5)


def value(obs):
    return float(np.sin(obs).sum() * 3.0 - 1.0)


def record(zero_terminal_potential: bool, n_episodes: int = 12, max_steps: int = 30):
    """Episodes of random actions on cart-pole, some terminated, some truncated by the time limit."""
    env = PotentialShaping(
        gym.make("CartPole-v1", max_episode_steps=max_steps), phi, gamma=GAMMA, zero_terminal_potential=zero_terminal_potential
    )
    env.action_space.seed(0)
    episodes = []
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=episode)
        observations, rewards, shaped = [obs.astype(np.float64)], [], []
        while True:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            observations.append(obs.astype(np.float64))
            shaped.append(reward)
            rewards.append(info["unshaped_reward"])
            assert reward == info["unshaped_reward"] + info["shaping"]
            if terminated or truncated:
                break
        episodes.append((np.array(observations), np.array(rewards), np.array(shaped), terminated))
    return episodes


@pytest.mark.parametrize("zero_terminal_potential", [True, False])
def test_shaped_return_telescopes(zero_terminal_potential):
    episodes = record(zero_terminal_potential)
    kinds = {terminated for *_, terminated in episodes}
    assert kinds == {True, False}  # both endings are covered
    for observations, rewards, shaped, terminated in episodes:
        horizon = len(rewards)
        discount = GAMMA ** np.arange(horizon)
        end_potential = 0.0 if (terminated and zero_terminal_potential) else phi(observations[-1])
        expected = np.dot(discount, rewards) - phi(observations[0]) + GAMMA**horizon * end_potential
        assert np.dot(discount, shaped) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_gae_advantages_are_invariant_to_shaping():
    episodes = record(zero_terminal_potential=True)
    lam = 0.9
    # lay the episodes end to end in one env's rollout, SB3-style: a truncation folds γ V(s_T) into the last
    # reward (the collector's bootstrap), with V for the original task and V − Φ for the shaped one
    rewards, shaped, values, shaped_values, starts = [], [], [], [], []
    for observations, r, r_shaped, terminated in episodes:
        for t in range(len(r)):
            starts.append(1.0 if t == 0 else 0.0)
            values.append(value(observations[t]))
            shaped_values.append(value(observations[t]) - phi(observations[t]))
            boot = boot_shaped = 0.0
            if t == len(r) - 1 and not terminated:
                boot = GAMMA * value(observations[-1])
                boot_shaped = GAMMA * (value(observations[-1]) - phi(observations[-1]))
            rewards.append(r[t] + boot)
            shaped.append(r_shaped[t] + boot_shaped)
    column = lambda x: np.array(x, dtype=np.float64)[:, None]  # noqa: E731
    last_done = np.array([True])
    zero = np.zeros(1)
    original = lambda_return_advantages(column(rewards), column(values), column(starts), zero, last_done, GAMMA, lam)
    reshaped = lambda_return_advantages(column(shaped), column(shaped_values), column(starts), zero, last_done, GAMMA, lam)
    np.testing.assert_allclose(reshaped, original, rtol=1e-10, atol=1e-10)


def test_value_potential_of_a_model():
    model = GAETRPO("MlpPolicy", "CartPole-v1", n_steps=64, seed=0)
    potential = value_potential(model)

    weights = {k: v.double().numpy() for k, v in model.policy.state_dict().items()}

    def v(observation):
        """The paper's critic by hand (§6.2: two ReLU layers of 50 units, linear output), from the weights alone."""
        h = np.asarray(observation, dtype=np.float64)
        for i in (0, 2):
            h = np.maximum(
                weights[f"mlp_extractor.value_net.{i}.weight"] @ h + weights[f"mlp_extractor.value_net.{i}.bias"], 0
            )
        return float((weights["value_net.weight"] @ h + weights["value_net.bias"])[0])

    env = PotentialShaping(gym.make("CartPole-v1"), potential, gamma=model.gamma)
    obs, _ = env.reset(seed=0)
    next_obs, reward, terminated, _, info = env.step(0)
    assert not terminated
    expected = model.gamma * v(next_obs) - v(obs)
    assert info["shaping"] == pytest.approx(expected, rel=1e-6)
    assert reward == info["unshaped_reward"] + info["shaping"]


def test_bad_potential_is_refused():
    with pytest.raises(ValueError, match="gamma"):
        PotentialShaping(gym.make("CartPole-v1"), phi, gamma=1.5)
    env = PotentialShaping(gym.make("CartPole-v1"), lambda obs: float("nan"))
    with pytest.raises(ValueError, match="non-finite"):
        env.reset(seed=0)
