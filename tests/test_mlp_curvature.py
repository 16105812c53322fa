"""The hand-written curvature products equal autograd's: J v, Jᵀ u, the Gaussian Fisher and the critic's Gauss–Newton."""

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from torch import nn
from torch.func import functional_call, jvp

from sb3_gae import GAETRPO
from sb3_gae.common.mlp_curvature import MLPCurvature, gaussian_fisher_product_fn, mlp_gauss_newton_product_fn
from sb3_gae.common.trust_region import fisher_vector_product_fn, gauss_newton_product_fn
from sb3_gae.gae_trpo.gae_trpo import hand_curvature_models, per_state_kl


def _chain(activation, hidden):
    layers, width = [], 7
    for size in hidden:
        layers += [nn.Linear(width, size), activation()]
        width = size
    return nn.Sequential(*layers), nn.Linear(width, 3)


@pytest.mark.parametrize("activation", [nn.Tanh, nn.ReLU])
@pytest.mark.parametrize("hidden", [[], [9], [9, 5]])
def test_jvp_and_vjp_match_autograd(activation, hidden):
    th.manual_seed(0)
    body, head = _chain(activation, hidden)
    net = nn.Sequential(body, head).double()
    curvature = MLPCurvature.of(body, head)
    assert curvature is not None
    x = th.randn(32, 7, dtype=th.float64)
    out = curvature.linearize(x)
    assert th.allclose(out, net(x))
    params = dict(net.named_parameters())
    tangents = {name: th.randn_like(p) for name, p in params.items()}
    _, expected_jv = jvp(lambda p: functional_call(net, p, (x,)), (params,), (tangents,))
    ordered = [tangents[name] for name, p in params.items() if any(p is q for q in curvature.parameters)]
    assert th.allclose(curvature.jvp(ordered), expected_jv, rtol=1e-10, atol=1e-12)
    u = th.randn_like(out)
    expected_vjp = th.autograd.grad(net(x), list(net.parameters()), grad_outputs=u)
    for got, want in zip(curvature.vjp(u), expected_vjp, strict=True):
        assert th.allclose(got, want, rtol=1e-10, atol=1e-12)


def _model(activation="tanh", env="Pendulum-v1", **kwargs):
    activation_fn = {"tanh": nn.Tanh, "relu": nn.ReLU}[activation]
    policy_kwargs = {"net_arch": {"pi": [16, 16], "vf": [16, 16]}, "activation_fn": activation_fn}
    return GAETRPO("MlpPolicy", env, n_steps=64, seed=0, policy_kwargs=policy_kwargs, **kwargs)


class _Box3Env(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (3,))
    action_space = gym.spaces.Box(-1, 1, (3,))

    def reset(self, *, seed=None, options=None):
        return np.zeros(3, np.float32), {}

    def step(self, action):
        return np.zeros(3, np.float32), 0.0, False, False, {}


@pytest.mark.parametrize("activation", ["tanh", "relu"])
@pytest.mark.parametrize("log_std", [[-0.3], [-0.6, 0.0, 0.5]], ids=["1-D", "3-D"])
def test_gaussian_fisher_product_is_the_kl_hessian(activation, log_std):
    model = _model(activation, env="Pendulum-v1" if len(log_std) == 1 else _Box3Env())
    policy = model.policy
    with th.no_grad():
        policy.log_std.copy_(th.tensor(log_std))  # σ ≠ 1, a different σ per dimension: diag(1/σ²) matters
    obs = th.randn(200, 3)
    params = model._actor_params
    with th.no_grad():
        old = copy.copy(policy.get_distribution(obs))
    kl = per_state_kl(old, policy.get_distribution(obs)).mean()
    autograd_product = fisher_vector_product_fn(kl, params, damping=0.1)
    actor, _ = hand_curvature_models(policy)
    hand_product = gaussian_fisher_product_fn(actor, obs, params, policy.log_std, damping=0.1)
    assert hand_product is not None
    for _ in range(3):
        v = th.randn(sum(p.numel() for p in params))
        want = autograd_product(v)
        assert th.allclose(hand_product(v), want, rtol=1e-4, atol=1e-5 * float(want.abs().max()))


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_critic_gauss_newton_product_matches_autograd(activation):
    model = _model(activation)
    policy = model.policy
    obs = th.randn(200, 3)
    params = model._critic_params
    values = policy.predict_values(obs).flatten()
    autograd_product = gauss_newton_product_fn(values, params, sigma2=2.5, damping=1e-3)
    _, critic = hand_curvature_models(policy)
    hand_product = mlp_gauss_newton_product_fn(critic, obs, params, sigma2=2.5, damping=1e-3)
    assert hand_product is not None
    for _ in range(3):
        v = th.randn(sum(p.numel() for p in params))
        want = autograd_product(v)
        assert th.allclose(hand_product(v), want, rtol=1e-4, atol=1e-5 * float(want.abs().max()))


def test_other_policies_keep_autograd():
    # Categorical actions: no Gaussian Fisher by hand (the critic still is an MLP)
    actor, critic = hand_curvature_models(_model(env="CartPole-v1").policy)
    assert actor is None and critic is not None
    # a layer the hand products do not know
    assert MLPCurvature.of(nn.Sequential(nn.Linear(3, 4), nn.LayerNorm(4)), nn.Linear(4, 1)) is None
    # parameters that are not exactly the MLP's (here: one missing) are refused, not silently ignored
    model = _model()
    actor, _ = hand_curvature_models(model.policy)
    obs = th.randn(8, 3)
    assert gaussian_fisher_product_fn(actor, obs, model._actor_params[1:], model.policy.log_std, 0.1) is None


def test_training_with_hand_products_follows_autograd():
    """One iteration from the same seed (the same batch): the same policy and critic steps up to float32 rounding."""
    vectors = []
    for hand in (True, False):
        model = _model(hand_curvature=hand)
        model.learn(64)
        vectors.append(th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy())
    start = th.nn.utils.parameters_to_vector(_model().policy.parameters()).detach().numpy()
    moved = np.abs(vectors[1] - start).max()
    assert moved > 1e-3  # the steps were taken
    np.testing.assert_allclose(vectors[0], vectors[1], atol=1e-3 * moved)
