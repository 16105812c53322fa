"""save/load round trips: identical predictions, every hyperparameter back, and learning continues."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox

from sb3_gae import GAETRPO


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
