"""
Known-answer tests of the λ-return buffer against brute force from the paper's definitions:
the k-step estimators Â^(k) and their exponentially weighted average (Eq. 15), not the recursion.
"""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_gae import LambdaReturnDictRolloutBuffer, LambdaReturnRolloutBuffer, NonFiniteError

GAMMA = 0.9


def random_rollout(seed: int, n_steps: int = 40, n_envs: int = 3, p_end: float = 0.15):
    """Random rewards, values and episode boundaries in SB3's conventions."""
    rng = np.random.default_rng(seed)
    rewards = rng.normal(size=(n_steps, n_envs)).astype(np.float32)
    values = rng.normal(size=(n_steps, n_envs)).astype(np.float32)
    starts = (rng.random((n_steps, n_envs)) < p_end).astype(np.float32)
    starts[0] = 1.0
    last_values = rng.normal(size=n_envs).astype(np.float32)
    dones = np.array([False, True, False][:n_envs])
    return rewards, values, starts, last_values, dones


def segment_end(starts, dones, t, env):
    """(index one past the last step of the segment holding t, value to bootstrap with there)."""
    n_steps = starts.shape[0]
    for u in range(t + 1, n_steps):
        if starts[u, env]:
            return u, None  # episode ended at u - 1 (termination, or truncation folded into the reward)
    return n_steps, None if dones[env] else "last"


def k_step_advantage(rewards, values, starts, last_values, dones, t, env, k, gamma):
    """Â_t^(k) = −V_t + Σ_{l<k} γ^l r_t+l + γ^k V_t+k, with sums stopped at the segment's end."""
    end, boot = segment_end(starts, dones, t, env)
    horizon = min(k, end - t)
    total = -float(values[t, env])
    for step in range(horizon):
        total += gamma**step * float(rewards[t + step, env])
    if t + horizon < end:
        total += gamma**horizon * float(values[t + horizon, env])
    elif boot == "last":
        total += gamma**horizon * float(last_values[env])
    return total


def brute_force_gae(rewards, values, starts, last_values, dones, gamma, lam):
    """Eq. 15: Â^λ = (1 − λ) Σ_k≥1 λ^(k−1) Â^(k); past the segment's end every Â^(k) equals the last one."""
    n_steps, n_envs = rewards.shape
    out = np.zeros((n_steps, n_envs))
    for env in range(n_envs):
        for t in range(n_steps):
            end, _ = segment_end(starts, dones, t, env)
            horizon = end - t
            est = [
                k_step_advantage(rewards, values, starts, last_values, dones, t, env, k, gamma) for k in range(1, horizon + 1)
            ]
            if lam == 1.0:
                out[t, env] = est[-1]
                continue
            total = sum((1 - lam) * lam ** (k - 1) * est[k - 1] for k in range(1, horizon))
            total += lam ** (horizon - 1) * est[-1]  # the tail (1 − λ) Σ_{k≥H} λ^(k−1) = λ^(H−1)
            out[t, env] = total
    return out


def filled_buffer(rewards, values, starts, gae_lambda, vf_lambda, estimator="gae"):
    n_steps, n_envs = rewards.shape
    buffer = LambdaReturnRolloutBuffer(
        n_steps,
        spaces.Box(-1, 1, (2,)),
        spaces.Discrete(2),
        device="cpu",
        gae_lambda=gae_lambda,
        gamma=GAMMA,
        n_envs=n_envs,
        vf_lambda=vf_lambda,
        advantage_estimator=estimator,
    )
    for t in range(n_steps):
        buffer.add(
            np.zeros((n_envs, 2), dtype=np.float32),
            np.zeros((n_envs, 1)),
            rewards[t],
            starts[t],
            th.as_tensor(values[t]),
            th.zeros(n_envs),
        )
    return buffer


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("lam", [0.0, 0.5, 0.96, 1.0])
def test_gae_matches_eq15_brute_force(seed, lam):
    rewards, values, starts, last_values, dones = random_rollout(seed)
    buffer = filled_buffer(rewards, values, starts, gae_lambda=lam, vf_lambda=1.0)
    buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
    expected = brute_force_gae(rewards, values, starts, last_values, dones, GAMMA, lam)
    np.testing.assert_allclose(buffer.advantages, expected, rtol=1e-5, atol=1e-5)


def test_limiting_cases():
    rewards, values, starts, last_values, dones = random_rollout(3)
    n_steps, n_envs = rewards.shape
    # λ = 0: δ_t = r_t + γ V(s_t+1) − V(s_t) (Eq. 21)
    buffer = filled_buffer(rewards, values, starts, gae_lambda=0.0, vf_lambda=0.0)
    buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
    for env in range(n_envs):
        for t in range(n_steps):
            if t + 1 < n_steps:
                nxt = 0.0 if starts[t + 1, env] else values[t + 1, env]
            else:
                nxt = 0.0 if dones[env] else last_values[env]
            delta = rewards[t, env] + GAMMA * nxt - values[t, env]
            assert buffer.advantages[t, env] == pytest.approx(delta, abs=1e-5)
    # λ = 1: discounted return (bootstrapped at the rollout cut only) − V(s_t) (Eq. 19)
    buffer = filled_buffer(rewards, values, starts, gae_lambda=1.0, vf_lambda=1.0)
    buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
    for env in range(n_envs):
        for t in range(n_steps):
            end, boot = segment_end(starts, dones, t, env)
            ret = sum(GAMMA ** (u - t) * rewards[u, env] for u in range(t, end))
            if boot == "last":
                ret += GAMMA ** (end - t) * last_values[env]
            assert buffer.advantages[t, env] == pytest.approx(ret - values[t, env], abs=1e-4)
            # Eq. 25 value target: the discounted return itself
            assert buffer.returns[t, env] == pytest.approx(ret, abs=1e-4)


@pytest.mark.parametrize("vf_lambda", [1.0, 0.7, 0.0])
def test_value_targets_have_their_own_lambda(vf_lambda):
    rewards, values, starts, last_values, dones = random_rollout(4)
    buffer = filled_buffer(rewards, values, starts, gae_lambda=0.96, vf_lambda=vf_lambda)
    buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
    # advantages still use λ = 0.96 ...
    np.testing.assert_allclose(
        buffer.advantages, brute_force_gae(rewards, values, starts, last_values, dones, GAMMA, 0.96), atol=1e-5
    )
    # ... and the targets are V_old + Â^(λ_v) (§5 footnote; λ_v = 1 is Eq. 25)
    expected = values + brute_force_gae(rewards, values, starts, last_values, dones, GAMMA, vf_lambda)
    np.testing.assert_allclose(buffer.returns, expected, rtol=1e-5, atol=1e-5)


def _complete(starts, dones, t, env):
    """Whether the episode holding (t, env) ends inside the rollout."""
    n_steps = starts.shape[0]
    return any(starts[u, env] for u in range(t + 1, n_steps)) or bool(dones[env])


@pytest.mark.parametrize("seed", [5, 6])
def test_no_value_function_estimator(seed):
    rewards, values, starts, last_values, dones = random_rollout(seed, n_steps=30, n_envs=3, p_end=0.1)
    buffer = filled_buffer(rewards, values, starts, gae_lambda=0.5, vf_lambda=1.0, estimator="no_value_function")
    buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
    n_steps, n_envs = rewards.shape
    returns = np.zeros((n_steps, n_envs))
    timestep = np.zeros((n_steps, n_envs), dtype=int)
    complete = np.zeros((n_steps, n_envs), dtype=bool)
    for env in range(n_envs):
        for t in range(n_steps):
            end, _ = segment_end(starts, dones, t, env)
            returns[t, env] = sum(GAMMA ** (u - t) * rewards[u, env] for u in range(t, end))  # no V anywhere
            start = max(u for u in range(t + 1) if starts[u, env])
            timestep[t, env] = t - start
            complete[t, env] = _complete(starts, dones, t, env)
    assert complete.any() and not complete.all()  # both kinds of sample are present
    for env in range(n_envs):
        for t in range(n_steps):
            # the other complete-episode samples at the same timestep (leave-one-out)
            others = [
                returns[u, e]
                for u in range(n_steps)
                for e in range(n_envs)
                if (u, e) != (t, env) and complete[u, e] and timestep[u, e] == timestep[t, env]
            ]
            expected = returns[t, env] - np.mean(others) if complete[t, env] and others else 0.0
            assert buffer.advantages[t, env] == pytest.approx(expected, abs=1e-4)
    np.testing.assert_array_equal(buffer.timesteps, timestep)
    # values played no part
    other = filled_buffer(rewards, values * 100, starts, gae_lambda=0.5, vf_lambda=1.0, estimator="no_value_function")
    other.compute_returns_and_advantage(th.as_tensor(last_values * 100), dones)
    np.testing.assert_array_equal(other.advantages, buffer.advantages)


def test_no_value_function_constant_reward_has_zero_advantage():
    """
    Issue 16: reward 1 per step, 1000-step episodes, 2000-step rollouts, so every true advantage is 0. Env 0's
    episodes fill the rollout; env 1's are offset by 500 steps: its first 500 samples end an episode begun in the
    previous rollout, its last 500 are an episode cut by the rollout's end.
    """
    n_steps, episode = 2000, 1000
    steps = np.arange(n_steps)
    timesteps = np.stack([steps % episode, (steps + episode // 2) % episode], axis=1)
    starts = (timesteps == 0).astype(np.float32)
    starts[0] = 1.0
    rewards = np.ones((n_steps, 2), dtype=np.float32)
    buffer = filled_buffer(rewards, np.zeros_like(rewards), starts, 1.0, 1.0, estimator="no_value_function")
    starts[0, 1] = 0.0  # env 1's first sample continues an episode (its timestep says so)
    buffer.episode_starts[:] = starts
    buffer.timesteps[:] = timesteps
    buffer.compute_returns_and_advantage(th.zeros(2), np.array([True, False]))
    cut = np.zeros((n_steps, 2), dtype=bool)
    cut[1500:, 1] = True
    np.testing.assert_allclose(buffer.advantages[~cut], 0.0, atol=1e-6)  # equal returns at equal timesteps
    np.testing.assert_array_equal(buffer.advantages[cut], 0.0)  # the cut episode: masked, no gradient
    assert buffer.returns[1500, 1] == pytest.approx((1 - GAMMA**500) / (1 - GAMMA), rel=1e-5)  # its cut return


def test_episode_timesteps_carry_across_rollouts():
    rewards, values, starts, _, _ = random_rollout(6, n_steps=5, n_envs=1, p_end=0.0)
    buffer = filled_buffer(rewards, values, starts, 0.9, 1.0)
    buffer.reset()
    for _ in range(3):
        buffer.add(np.zeros((1, 2)), np.zeros((1, 1)), np.zeros(1), np.zeros(1), th.zeros(1), th.zeros(1))
    assert buffer.timesteps[:3, 0].tolist() == [5, 6, 7]


def test_dict_buffer_twin_matches():
    rewards, values, starts, last_values, dones = random_rollout(7)
    n_steps, n_envs = rewards.shape
    obs_space = spaces.Dict({"a": spaces.Box(-1, 1, (2,)), "b": spaces.Box(-1, 1, (3,))})
    buffer = LambdaReturnDictRolloutBuffer(
        n_steps, obs_space, spaces.Discrete(2), device="cpu", gae_lambda=0.9, gamma=GAMMA, n_envs=n_envs, vf_lambda=0.5
    )
    for t in range(n_steps):
        obs = {"a": np.zeros((n_envs, 2), dtype=np.float32), "b": np.zeros((n_envs, 3), dtype=np.float32)}
        buffer.add(obs, np.zeros((n_envs, 1)), rewards[t], starts[t], th.as_tensor(values[t]), th.zeros(n_envs))
    buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
    np.testing.assert_allclose(
        buffer.advantages, brute_force_gae(rewards, values, starts, last_values, dones, GAMMA, 0.9), atol=1e-5
    )
    np.testing.assert_allclose(
        buffer.returns, values + brute_force_gae(rewards, values, starts, last_values, dones, GAMMA, 0.5), atol=1e-5
    )


@pytest.mark.parametrize("where", ["rewards", "values", "last_values"])
def test_non_finite_data_is_reported_by_name(where):
    """A non-finite input makes the advantages non-finite: the error names that input, not its consequence. (The
    env's observations and rewards are checked where they enter, at each step: tests/test_validation.py.)"""
    rewards, values, starts, last_values, dones = random_rollout(8, n_steps=6, n_envs=2)
    if where == "rewards":
        rewards[3, 1] = np.nan
    if where == "values":
        values[2, 0] = np.inf
    if where == "last_values":
        last_values[1] = np.nan
    buffer = filled_buffer(rewards, values, starts, 0.9, 1.0)
    with pytest.raises(NonFiniteError, match=rf"Non-finite {where} in the rollout buffer"):
        buffer.compute_returns_and_advantage(th.as_tensor(last_values), dones)
