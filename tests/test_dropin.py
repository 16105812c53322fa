"""GAETRPO as a drop-in for sb3-contrib's TRPO, and the three critics of the ablation."""

import warnings

import pytest
import torch as th
from sb3_contrib import TRPO
from stable_baselines3.common.envs import IdentityEnvBox
from stable_baselines3.common.logger import configure

from sb3_gae import GAETRPO

# every sb3-contrib TRPO constructor argument, each away from its default
TRPO_KWARGS = {
    "learning_rate": 3e-4,
    "n_steps": 64,
    "batch_size": 32,
    "gamma": 0.98,
    "cg_max_steps": 10,
    "cg_damping": 0.05,
    "line_search_shrinking_factor": 0.7,
    "line_search_max_iter": 8,
    "n_critic_updates": 3,
    "gae_lambda": 0.9,
    "use_sde": True,
    "sde_sample_freq": 8,
    "normalize_advantage": False,
    "target_kl": 0.02,
    "sub_sampling_factor": 2,
    "stats_window_size": 50,
    "policy_kwargs": {"net_arch": {"pi": [16], "vf": [16]}},
    "verbose": 0,
    "seed": 3,
    "device": "cpu",
}


def v_old_of(model, obs):
    """V_φold(s) at the current parameters (what the rollout stored, for a fresh batch)."""
    with th.no_grad():
        return model.policy.predict_values(obs).flatten()


def logged_keys(model, tmp_path, name):
    model.set_logger(configure(str(tmp_path / name), ["csv"]))
    model.learn(128)
    return set(model.logger.name_to_value) | set(open(tmp_path / name / "progress.csv").readline().strip().split(","))


def test_every_trpo_argument_is_accepted(tmp_path):
    import inspect

    trpo_params = set(inspect.signature(TRPO.__init__).parameters) - {"self", "policy", "env", "_init_setup_model"}
    assert trpo_params <= set(inspect.signature(GAETRPO.__init__).parameters)
    assert trpo_params - {"rollout_buffer_class", "rollout_buffer_kwargs", "tensorboard_log"} <= set(TRPO_KWARGS)

    trpo_keys = logged_keys(TRPO("MlpPolicy", "Pendulum-v1", **TRPO_KWARGS), tmp_path, "trpo")
    with pytest.warns(UserWarning, match="ignores them"):
        model = GAETRPO("MlpPolicy", "Pendulum-v1", **TRPO_KWARGS)
    gae_keys = logged_keys(model, tmp_path, "gae")
    assert {k for k in trpo_keys if k.startswith("train/")} <= gae_keys
    # and the same call with sb3-contrib's critic takes no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        adam = GAETRPO("MlpPolicy", "Pendulum-v1", vf_optimizer="adam", **TRPO_KWARGS)
    assert adam.batch_size == 32 and adam.n_critic_updates == 3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"vf_optimizer": "adam", "vf_target_kl": 0.01}, "vf_target_kl"),
        ({"vf_optimizer": "lbfgs", "vf_cg_max_steps": 5}, "vf_cg_max_steps"),
        ({"vf_optimizer": "lbfgs", "batch_size": 64}, "batch_size"),
        ({"vf_optimizer": "sgd"}, "vf_optimizer"),
    ],
)
def test_conflicting_critic_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GAETRPO("MlpPolicy", "Pendulum-v1", **kwargs)


def test_critic_defaults_and_the_warning_points_at_the_caller():
    import inspect

    defaults = {"vf_target_kl": 0.05, "vf_cg_max_steps": 15, "vf_cg_damping": 1e-3, "batch_size": 128, "n_critic_updates": 10}
    signature = inspect.signature(GAETRPO.__init__).parameters
    assert all(signature[name].default is None for name in defaults)  # None: "not given", so a conflict can be seen
    for vf_optimizer in ("trust_region", "adam"):
        model = GAETRPO("MlpPolicy", "Pendulum-v1", vf_optimizer=vf_optimizer, _init_setup_model=False)
        assert {name: getattr(model, name) for name in defaults} == defaults  # the documented values
    with pytest.warns(UserWarning, match="ignores them") as record:
        GAETRPO("MlpPolicy", "Pendulum-v1", n_critic_updates=5, _init_setup_model=False)
    assert record[0].filename == __file__  # the user's GAETRPO(...) line, not the package's


def fixed_batch_model(**kwargs):
    model = GAETRPO("MlpPolicy", IdentityEnvBox(eps=0.5), n_steps=256, seed=0, device="cpu", **kwargs)
    model.learn(256)
    # targets far from V_old, kept in the buffer too: the Adam critic reads its minibatches from there
    model.rollout_buffer.returns = model.rollout_buffer.returns * 5.0 + 2.0
    data = next(model.rollout_buffer.get(batch_size=None))
    return model, data.observations, data.returns


@pytest.mark.parametrize(
    ("vf_optimizer", "kwargs"),
    [("trust_region", {}), ("adam", {"learning_rate": 1e-2, "n_critic_updates": 20}), ("lbfgs", {})],
)
def test_each_critic_lowers_its_loss(vf_optimizer, kwargs):
    model, obs, targets = fixed_batch_model(vf_optimizer=vf_optimizer, **kwargs)
    actor_before = [p.detach().clone() for p in model._actor_params]
    if vf_optimizer == "trust_region":
        result, sigma2 = model._value_step(obs, targets, v_old_of(model, obs))
    else:
        result, sigma2 = model._regression_value_step(obs, targets, v_old_of(model, obs))
    loss_after = -result.objective_after
    assert loss_after < sigma2  # σ² is the loss before the step
    assert all(th.equal(a, b) for a, b in zip(model._actor_params, actor_before, strict=True))
    eps = 0.05  # Eq. 26's ε (the trust-region default)
    if vf_optimizer == "trust_region":
        assert result.constraint <= eps * (1 + 1e-6)
    else:
        # nothing holds the regression critics to Eq. 26: on this batch they leave the trust region
        assert result.constraint > eps


@pytest.mark.parametrize("vf_optimizer", ["adam", "lbfgs"])
def test_regression_critics_train_and_save(tmp_path, vf_optimizer):
    model = GAETRPO("MlpPolicy", "CartPole-v1", n_steps=128, vf_optimizer=vf_optimizer, seed=0)
    model.learn(256)
    assert model.logger.name_to_value["train/value_loss_after"] < model.logger.name_to_value["train/value_loss"]
    model.save(tmp_path / "m")
    assert GAETRPO.load(tmp_path / "m").vf_optimizer == vf_optimizer
