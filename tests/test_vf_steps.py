"""Several constrained value steps per iteration (``vf_steps``), against the closed form of a linear value function."""

import itertools

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import configure
from test_trust_region import Box3Env

from sb3_gae import GAETRPO

N = 256
LINEAR_V = {"net_arch": {"pi": [8], "vf": []}}  # no hidden layer: V(s) = w·s + b, linear in its parameters


def linear_critic(vf_steps: int, eps: float) -> tuple[GAETRPO, th.Tensor, th.Tensor, list]:
    """A linear critic, a fixed batch with noisy linear targets, and a record of every step the value step takes."""
    model = GAETRPO(
        "MlpPolicy",
        Box3Env(),
        n_steps=64,
        seed=0,
        vf_steps=vf_steps,
        vf_target_kl=eps,
        vf_cg_damping=0.0,
        vf_cg_max_steps=10,
        policy_kwargs=LINEAR_V,
    )
    model.set_logger(configure(None, []))
    generator = th.Generator().manual_seed(0)
    obs = th.rand(N, 3, generator=generator) * 2 - 1
    targets = obs @ th.tensor([3.0, -2.0, 1.0]) + 5.0 + 0.5 * th.randn(N, generator=generator)
    steps: list = []
    one_step = model._constrained_value_step

    def recorded(observations, step_targets, anchor, sigma2):
        result = one_step(observations, step_targets, anchor, sigma2)
        with th.no_grad():
            steps.append((anchor.clone(), model.policy.predict_values(observations).flatten(), result))
        return result

    model._constrained_value_step = recorded
    return model, obs, targets, steps


def values(model, obs):
    with th.no_grad():
        return model.policy.predict_values(obs).flatten()


def least_squares(obs, targets):
    design = th.cat([obs, th.ones(N, 1)], dim=1).double()
    solution = th.linalg.lstsq(design, targets[:, None].double()).solution
    return solution.flatten(), (design @ solution).flatten()


def test_each_step_solves_eq26_from_the_last_one():
    """
    With V linear, each step of Eq. 26 is known in closed form: in prediction space the loss is ‖p − ŷ‖² (ŷ the
    least-squares fit) up to a constant and the trust region is the ball ‖p − p_{j−1}‖² ≤ 2Nσ²ε, so a step moves the
    predictions straight toward ŷ by r = sqrt(2Nσ²ε) (or by a backtracked fraction of r), never past ŷ.
    """
    eps, k = 0.002, 5
    model, obs, targets, steps = linear_critic(k, eps)
    v_old = values(model, obs)
    result, sigma2 = model._value_step(obs, targets, v_old)
    assert sigma2 == pytest.approx(float(th.mean((v_old.double() - targets.double()) ** 2)), rel=1e-6)
    _, fitted = least_squares(obs, targets)
    radius = float(np.sqrt(2 * N * sigma2 * eps))
    assert float(th.linalg.norm(fitted - v_old.double())) > k * radius  # the trust region binds at every step

    assert len(steps) == k and model.logger.name_to_value["train/vf_steps_taken"] == k
    assert th.equal(steps[0][0], v_old)
    losses = [float(th.mean((v_old.double() - targets.double()) ** 2))]
    travelled = 0.0
    for j, (anchor, after, step) in enumerate(steps):
        if j:
            assert th.equal(anchor, steps[j - 1][1])  # each step starts where the last ended
        assert step.accepted
        moved = (after - anchor).double()
        assert float(th.mean(moved**2)) / (2 * sigma2) <= eps * (1 + 1e-6)  # Eq. 26's constraint, this step
        toward = fitted - anchor.double()
        assert float(th.nn.functional.cosine_similarity(moved, toward, dim=0)) > 1 - 1e-8  # straight toward ŷ
        assert float(th.linalg.norm(moved)) == pytest.approx(step.step_fraction * radius, rel=1e-5)
        losses.append(float(th.mean((after.double() - targets.double()) ** 2)))
        travelled += step.step_fraction * radius
    assert all(b < a for a, b in itertools.pairwise(losses))  # the loss falls at every step
    # the closed form of all k steps: p_0 moved toward ŷ by the distance the steps travelled
    direction = (fitted - v_old.double()) / th.linalg.norm(fitted - v_old.double())
    np.testing.assert_allclose(values(model, obs).double(), v_old.double() + travelled * direction, atol=2e-4)
    # one result for the iteration: the whole move from V_old, the loss before the first and after the last step
    assert result.accepted and result.objective_before == pytest.approx(-losses[0])
    assert result.objective_after == pytest.approx(-losses[-1])
    assert result.constraint == pytest.approx(travelled**2 / (2 * N * sigma2), rel=1e-4)
    assert result.constraint > eps  # further than a single step may go


def test_enough_steps_reach_least_squares_and_stop():
    model, obs, targets, steps = linear_critic(40, 0.002)
    model._value_step(obs, targets, values(model, obs))
    solution, _ = least_squares(obs, targets)
    w, b = model.policy.value_net.weight.flatten(), model.policy.value_net.bias
    np.testing.assert_allclose(th.cat([w, b]).detach().double().numpy(), solution.numpy(), rtol=1e-3, atol=1e-3)
    taken = model.logger.name_to_value["train/vf_steps_taken"]
    assert taken == sum(step.accepted for _, _, step in steps) < 40  # stopped at the first rejected step
    assert not steps[-1][2].accepted and th.equal(steps[-1][1], steps[-1][0])  # which left V unchanged


def test_one_step_is_the_papers_step():
    """vf_steps=1 (the default) is bit for bit the single step of Eq. 26."""
    single, obs, targets, _ = linear_critic(1, 0.002)
    assert GAETRPO("MlpPolicy", Box3Env(), n_steps=64).vf_steps == 1
    result, _ = single._value_step(obs, targets, values(single, obs))
    several, _, _, steps = linear_critic(3, 0.002)
    several._value_step(obs, targets, values(several, obs))
    assert steps[0][2] == result and th.equal(steps[0][1], values(single, obs))


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_vf_steps_validated(bad):
    with pytest.raises(ValueError, match=r"vf_steps must be an integer in \[1, inf\]"):
        GAETRPO("MlpPolicy", Box3Env(), n_steps=64, vf_steps=bad)


@pytest.mark.parametrize("optimizer", ["adam", "lbfgs"])
def test_vf_steps_only_for_the_trust_region_critic(optimizer):
    with pytest.raises(ValueError, match="vf_steps configure the trust-region critic"):
        GAETRPO("MlpPolicy", Box3Env(), n_steps=64, vf_optimizer=optimizer, vf_steps=2)


def test_vf_steps_trains_saves_and_loads(tmp_path):
    model = GAETRPO("MlpPolicy", Box3Env(), n_steps=64, seed=0, vf_steps=3)
    model.learn(128)
    assert 1 <= model.logger.name_to_value["train/vf_steps_taken"] <= 3
    model.save(tmp_path / "m")
    assert GAETRPO.load(tmp_path / "m").vf_steps == 3
