"""The fast collector reproduces SB3's collect_rollouts bit for bit, hooks and locals included."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvMultiBinary, IdentityEnvMultiDiscrete
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.vec_env import VecNormalize

from sb3_gae import GAETRPO
from sb3_gae.common.fast_rollout import fast_path_supported

LOCAL_NAMES = ("new_obs", "rewards", "dones", "infos", "actions", "clipped_actions", "values", "log_probs", "n_steps")


class Recorder(BaseCallback):
    def __init__(self):
        super().__init__()
        self.events, self.seen = [], []

    def _on_rollout_start(self):
        self.events.append("start")

    def _on_step(self):
        self.events.append("step")
        self.seen.append({name: self.locals.get(name) for name in LOCAL_NAMES})
        return True

    def _on_rollout_end(self):
        self.events.append("end")


def run(fast, env_id, max_episode_steps, normalize=False, seed=0, n_envs=2, n_steps=100, policy_kwargs=None):
    def env_factory(env_id=env_id):
        import gymnasium as gym

        return gym.make(env_id, max_episode_steps=max_episode_steps)

    venv = make_vec_env(env_factory, n_envs=n_envs, seed=seed)
    if normalize:
        venv = VecNormalize(venv)
    model = GAETRPO("MlpPolicy", venv, n_steps=n_steps, seed=seed, fast_rollouts=fast, policy_kwargs=policy_kwargs)
    recorder = Recorder()
    model.learn(2 * n_steps * n_envs, callback=recorder)  # two iterations: the second rollout uses the updated policy
    return model, recorder


def assert_same_info(a, b, path="info"):
    """Episode info dicts equal by value (arrays bitwise), except Monitor's wall-clock time ``episode["t"]``."""
    assert sorted(a) == sorted(b), path
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            assert_same_info(x, y, f"{path}[{key!r}]")
        elif path.endswith("['episode']") and key == "t":
            continue
        else:
            np.testing.assert_array_equal(x, y, err_msg=f"{path}[{key!r}]")


BUFFER_FIELDS = (
    "observations",
    "actions",
    "rewards",
    "episode_starts",
    "values",
    "log_probs",
    "advantages",
    "returns",
    "timesteps",  # LambdaReturnRolloutBuffer's index of each sample within its episode
)


@pytest.mark.parametrize(
    ("env_id", "max_episode_steps", "normalize"),
    [
        ("Pendulum-v1", 60, False),  # Box actions, time-limit truncations (bootstrapped)
        ("Pendulum-v1", 60, True),  # ... behind VecNormalize
        ("CartPole-v1", 500, False),  # Discrete actions, terminations only
        ("CartPole-v1", 25, False),  # Discrete actions, terminations and truncations
    ],
    ids=["box-timeouts", "box-vecnormalize", "discrete-no-timeouts", "discrete-timeouts"],
)
def test_fast_collector_matches_sb3_bitwise(env_id, max_episode_steps, normalize):
    fast, fast_rec = run(True, env_id, max_episode_steps, normalize)
    slow, slow_rec = run(False, env_id, max_episode_steps, normalize)
    assert fast_path_supported(fast)
    truncations = sum(info.get("TimeLimit.truncated", False) for step in slow_rec.seen for info in step["infos"])
    assert (truncations > 0) == (max_episode_steps < 100)
    for name in BUFFER_FIELDS:
        np.testing.assert_array_equal(getattr(fast.rollout_buffer, name), getattr(slow.rollout_buffer, name), err_msg=name)
    assert th.equal(
        th.nn.utils.parameters_to_vector(fast.policy.parameters()), th.nn.utils.parameters_to_vector(slow.policy.parameters())
    )
    # the same hooks in the same order, and the same locals at every step
    assert fast_rec.events == slow_rec.events
    assert fast_rec.events.count("start") == 2 and fast_rec.events.count("step") == 200
    batched = env_id == "Pendulum-v1"  # Box observations and a Gaussian policy: critic and log-prob at the end
    for a, b in zip(fast_rec.seen, slow_rec.seen, strict=True):
        for name in ("new_obs", "rewards", "dones", "actions", "clipped_actions", "n_steps"):
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        if batched:
            assert a["values"] is None and a["log_probs"] is None
        else:
            assert th.equal(a["values"], b["values"]) and th.equal(a["log_probs"], b["log_probs"])
        assert len(a["infos"]) == len(b["infos"])
        for x, y in zip(a["infos"], b["infos"], strict=True):
            assert_same_info(x, y)
    assert fast.num_timesteps == slow.num_timesteps
    assert [e["r"] for e in fast.ep_info_buffer] == [e["r"] for e in slow.ep_info_buffer]


@pytest.mark.parametrize("env_class", [IdentityEnvMultiDiscrete, IdentityEnvMultiBinary])
def test_fast_collector_other_action_spaces(env_class):
    models = [GAETRPO("MlpPolicy", env_class(3), n_steps=64, seed=1, fast_rollouts=fast).learn(128) for fast in (True, False)]
    for name in BUFFER_FIELDS:
        np.testing.assert_array_equal(getattr(models[0].rollout_buffer, name), getattr(models[1].rollout_buffer, name))


def test_gsde_falls_back_to_sb3():
    model = GAETRPO("MlpPolicy", "Pendulum-v1", use_sde=True, n_steps=64)
    assert not fast_path_supported(model)
    model.learn(64)


@pytest.mark.parametrize(
    ("env_id", "n_envs", "activation"),
    [
        ("Hopper-v5", 1, "tanh"),
        ("Hopper-v5", 3, "tanh"),
        ("Hopper-v5", 8, "tanh"),
        ("Hopper-v5", 1, "relu"),
        ("Hopper-v5", 3, "relu"),
        ("Hopper-v5", 8, "relu"),
        ("GaeHumanoid-v0", 1, "relu"),  # 33 observations, 10 actions
        ("GaeHumanoid-v0", 8, "relu"),
    ],
)
def test_batched_critic_and_log_prob_match_sb3_on_mujoco(env_id, n_envs, activation):
    """The shapes where a flat matrix product does or does not sum like a 1-row one (Hopper: 11 obs, 3 actions)."""
    import gae_envs  # noqa: F401  (registers GaeHumanoid-v0)

    activation_fn = {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}[activation]
    kwargs = {"net_arch": {"pi": [50, 50], "vf": [50, 50]}, "activation_fn": activation_fn}
    n_steps = 64
    fast, _ = run(True, env_id, 40, n_envs=n_envs, n_steps=n_steps, policy_kwargs=kwargs)
    slow, _ = run(False, env_id, 40, n_envs=n_envs, n_steps=n_steps, policy_kwargs=kwargs)
    for name in BUFFER_FIELDS:
        np.testing.assert_array_equal(getattr(fast.rollout_buffer, name), getattr(slow.rollout_buffer, name), err_msg=name)
    lean = fast._lean_policy
    assert lean.batched_ok and lean.batched_values.replans == 0  # the plan of the first rollout held on the second


def test_early_stop_fills_the_rows_collected():
    class StopAt(BaseCallback):
        def _on_step(self):
            return self.n_calls < 30

    buffers = []
    for fast in (True, False):
        model = GAETRPO("MlpPolicy", "Pendulum-v1", n_steps=64, seed=3, fast_rollouts=fast)
        model.learn(64, callback=StopAt())
        buffers.append(model.rollout_buffer)
    assert buffers[0].pos == buffers[1].pos == 29
    for name in ("observations", "actions", "rewards", "episode_starts", "values", "log_probs", "timesteps"):
        np.testing.assert_array_equal(getattr(buffers[0], name)[:29], getattr(buffers[1], name)[:29], err_msg=name)
    np.testing.assert_array_equal(buffers[0]._episode_step, buffers[1]._episode_step)


def test_exact_batch_falls_back_to_the_loop_where_a_batched_product_differs():
    """A batched candidate off by one ulp is never used; the result keeps the per-step bits."""
    from sb3_gae.common.fast_rollout import _ExactBatch, _Linear

    layer = th.nn.Linear(5, 4)

    class OffByAnUlp(_Linear):
        def batched(self, x, n_steps, n_envs):
            return [th.nextafter(y, th.full_like(y, np.inf)) for y in super().batched(x, n_steps, n_envs)]

    good, bad = _Linear(layer), OffByAnUlp(layer)
    x = th.randn(6 * 2, 5)
    with th.no_grad():
        per_step = th.cat([th.relu(good(x[2 * t : 2 * t + 2].clone())) for t in range(6)])
        exact_batch = _ExactBatch([bad, th.relu])
        assert th.equal(exact_batch(x, 6, 2), per_step)
        assert exact_batch._plans[(6, 2)][0] < 0  # the loop for the linear layer, batching for the ReLU
        assert exact_batch._plans[(6, 2)][1] == 0
        assert th.equal(exact_batch(x, 6, 2), per_step) and exact_batch.replans == 0
        # a plan that stops matching (here: a later rollout where the candidate drifts) is chosen again
        exact_batch = _ExactBatch([good, th.relu])
        exact_batch(x, 6, 2)
        exact_batch.ops[0] = bad
        assert th.equal(exact_batch(x, 6, 2), per_step) and exact_batch.replans == 1


class _MatrixSpacesEnv(gym.Env):
    """A Box observation of shape (3, 4) and a Box action of shape (2, 2) (SB3 flattens and reshapes them)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3, 4), dtype=np.float64)
    action_space = gym.spaces.Box(-0.5, 0.5, (2, 2), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-1, 1, (3, 4)), {}

    def step(self, action):
        assert action.shape == (2, 2) and np.all(np.abs(action) <= 0.5)
        self.t += 1
        return self.np_random.uniform(-1, 1, (3, 4)), float(action.sum()), False, self.t >= 7, {}


def test_batched_path_with_matrix_shaped_spaces():
    def trained(fast):  # built and trained one after the other: the seed sets torch's global generator
        venv = make_vec_env(_MatrixSpacesEnv, n_envs=2, seed=5)
        return GAETRPO("MlpPolicy", venv, n_steps=32, seed=5, fast_rollouts=fast).learn(128)

    models = [trained(True), trained(False)]
    assert models[0]._lean_policy.batched_ok
    buffers = [model.rollout_buffer for model in models]
    for name in BUFFER_FIELDS:
        np.testing.assert_array_equal(getattr(buffers[0], name), getattr(buffers[1], name), err_msg=name)


class _TripleActor(MlpExtractor):
    def forward_actor(self, features):
        return 3 * self.policy_net(features)


class _ShiftedCritic(MlpExtractor):
    def forward_critic(self, features):
        return self.value_net(features) + 1


def _with_extractor(extractor_class):
    class Policy(ActorCriticPolicy):
        def _build_mlp_extractor(self):
            self.mlp_extractor = extractor_class(
                self.features_dim, net_arch=self.net_arch, activation_fn=self.activation_fn, device=self.device
            )

    return Policy


class _ScaledFeatures(ActorCriticPolicy):
    def extract_features(self, obs, features_extractor=None):
        features = super().extract_features(obs, features_extractor)
        return tuple(2 * f for f in features) if isinstance(features, tuple) else 2 * features


class _ShiftedDistribution(ActorCriticPolicy):
    def _get_action_dist_from_latent(self, latent_pi):
        return super()._get_action_dist_from_latent(latent_pi + 1)


class _ShiftedValues(ActorCriticPolicy):
    def predict_values(self, obs):
        return super().predict_values(obs) + 1  # SB3 uses it for the timeout bootstrap and the last values


@pytest.mark.parametrize(
    "policy_class",
    [_with_extractor(_TripleActor), _with_extractor(_ShiftedCritic), _ScaledFeatures, _ShiftedDistribution, _ShiftedValues],
    ids=["forward_actor", "forward_critic", "extract_features", "_get_action_dist_from_latent", "predict_values"],
)
def test_overridden_forward_goes_through_sb3(policy_class):
    """Issue 16: a policy whose forward pass is not SB3's own is collected by SB3's collector, not the fast one."""

    def collected(fast):
        venv = make_vec_env(lambda: gym.make("Pendulum-v1", max_episode_steps=30), n_envs=2, seed=0)
        model = GAETRPO(policy_class, venv, n_steps=50, seed=0, fast_rollouts=fast)
        model.learn(100)
        return model

    fast, slow = collected(True), collected(False)
    assert not fast_path_supported(fast)
    assert fast._curvature_models == (None, None)  # nor the hand curvature products
    for name in BUFFER_FIELDS:
        np.testing.assert_array_equal(getattr(fast.rollout_buffer, name), getattr(slow.rollout_buffer, name), err_msg=name)
