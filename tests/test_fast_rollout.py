"""
The fast collector against SB3's collect_rollouts: hooks, locals and buffer.

Each comparison runs the two collectors on the same policy: the SB3 run replays, at the start of each
rollout, the fast run's policy parameters and torch generator state (:class:`Recorder`). Observations,
actions, rewards and episode starts are then equal bit for bit; the critic and the log-probabilities, which
the batched path evaluates once on the whole rollout, and the advantages and returns computed from them,
equal SB3's to float32 rounding.
"""

import copy
import hashlib
import inspect

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvMultiBinary, IdentityEnvMultiDiscrete
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.vec_env import VecNormalize

from sb3_gae import GAETRPO
from sb3_gae.common.fast_rollout import fast_path_supported

LOCAL_NAMES = ("new_obs", "rewards", "dones", "infos", "actions", "clipped_actions", "values", "log_probs", "n_steps")
#: SB3's locals that the fast collector never sets (the loop variables of SB3's timeout bootstrap)
SB3_ONLY_LOCALS = {"idx", "done", "terminal_obs", "terminal_value"}


class Recorder(BaseCallback):
    """
    Records the hooks and the locals; the fast run records the policy and the generator at each rollout
    start, and the SB3 run (``replay``) loads them there, so both collectors run on the same policy.
    """

    def __init__(self, replay=None):
        super().__init__()
        self.events, self.seen, self.snapshots, self.replay = [], [], [], replay

    def _on_rollout_start(self):
        self.events.append("start")
        if self.replay is None:
            self.snapshots.append((copy.deepcopy(self.model.policy.state_dict()), th.get_rng_state()))
        else:
            state, rng = self.replay.snapshots[self.events.count("start") - 1]
            self.model.policy.load_state_dict(state)
            th.set_rng_state(rng)

    def _on_step(self):
        self.events.append("step")
        self.seen.append({name: self.locals.get(name) for name in LOCAL_NAMES})
        return True

    def _on_rollout_end(self):
        self.events.append("end")


def run(fast, env_id, max_episode_steps, normalize=False, seed=0, n_envs=2, n_steps=100, policy_kwargs=None, replay=None):
    def env_factory(env_id=env_id):
        import gymnasium as gym

        return gym.make(env_id, max_episode_steps=max_episode_steps)

    venv = make_vec_env(env_factory, n_envs=n_envs, seed=seed)
    if normalize:
        venv = VecNormalize(venv)
    model = GAETRPO("MlpPolicy", venv, n_steps=n_steps, seed=seed, fast_rollouts=fast, policy_kwargs=policy_kwargs)
    recorder = Recorder(replay)
    model.learn(2 * n_steps * n_envs, callback=recorder)  # two iterations: the second rollout uses the updated policy
    return model, recorder


def run_both(*args, **kwargs):
    """The fast run, then SB3's collector replaying its policy at each rollout start."""
    fast, fast_rec = run(True, *args, **kwargs)
    slow, slow_rec = run(False, *args, replay=fast_rec, **kwargs)
    return fast, fast_rec, slow, slow_rec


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


#: the buffer's fields that both collectors fill bit for bit (on one policy)
EXACT_FIELDS = (
    "observations",
    "actions",
    "rewards",
    "episode_starts",
    "timesteps",  # LambdaReturnRolloutBuffer's index of each sample within its episode
)
#: the fields the batched path computes once per rollout (and those computed from them): float32 rounding
ROUNDED_FIELDS = ("values", "log_probs", "advantages", "returns")
BUFFER_FIELDS = EXACT_FIELDS + ROUNDED_FIELDS


def assert_float32_close(actual, desired, name, scale=None):
    """Equal to float32 rounding: a few ulps of the field's own magnitude (a sum of ~64 products, then GAE's sums)."""
    scale = max(1.0, float(np.abs(desired).max())) if scale is None else scale
    np.testing.assert_allclose(actual, desired, rtol=1e-6, atol=1e-6 * scale, err_msg=name)


def assert_same_buffers(fast, slow, rows=slice(None)):
    for name in EXACT_FIELDS:
        np.testing.assert_array_equal(getattr(fast, name)[rows], getattr(slow, name)[rows], err_msg=name)
    # the advantages and returns carry the values' rounding through GAE's sums: judged on the returns' scale
    scale = max(1.0, float(np.abs(slow.returns[rows]).max()))
    for name in ROUNDED_FIELDS:
        assert_float32_close(getattr(fast, name)[rows], getattr(slow, name)[rows], name, scale)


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
def test_fast_collector_matches_sb3(env_id, max_episode_steps, normalize):
    fast, fast_rec, slow, slow_rec = run_both(env_id, max_episode_steps, normalize)
    assert fast_path_supported(fast)
    truncations = sum(info.get("TimeLimit.truncated", False) for step in slow_rec.seen for info in step["infos"])
    assert (truncations > 0) == (max_episode_steps < 100)
    # the second rollout ran on the policy the first iteration trained (read live, not a stale copy)
    (first, _), (second, _) = fast_rec.snapshots
    assert any(not th.equal(first[name], second[name]) for name in first)
    assert_same_buffers(fast.rollout_buffer, slow.rollout_buffer)
    batched = env_id == "Pendulum-v1"  # Box observations and a Gaussian policy: critic and log-prob at the end
    if not batched:  # the per-step path runs SB3's operations on SB3's shapes: the same bits
        for name in ROUNDED_FIELDS:
            np.testing.assert_array_equal(getattr(fast.rollout_buffer, name), getattr(slow.rollout_buffer, name), name)
    if normalize:  # the running statistics saw the same observations
        np.testing.assert_array_equal(fast.env.obs_rms.mean, slow.env.obs_rms.mean)
        np.testing.assert_array_equal(fast.env.ret_rms.var, slow.env.ret_rms.var)
    # the same hooks in the same order, and the same locals at every step
    assert fast_rec.events == slow_rec.events
    assert fast_rec.events.count("start") == 2 and fast_rec.events.count("step") == 200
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
    # SB3's locals names, ``self`` included, except the documented few (module docstring of fast_rollout)
    assert set(slow_rec.locals) - set(fast_rec.locals) == (
        SB3_ONLY_LOCALS if truncations else SB3_ONLY_LOCALS - {"terminal_obs", "terminal_value"}
    )
    assert fast_rec.locals["self"] is fast and fast_rec.locals["rollout_buffer"] is fast.rollout_buffer
    assert fast.num_timesteps == slow.num_timesteps
    assert len(fast.ep_info_buffer) == len(slow.ep_info_buffer) > 0
    for x, y in zip(fast.ep_info_buffer, slow.ep_info_buffer, strict=True):
        assert_same_info({"episode": x}, {"episode": y})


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
    """Shapes where a flat matrix product may sum unlike a per-step one (Hopper: 11 obs, 3 actions): float32 rounding."""
    import gae_envs  # noqa: F401  (registers GaeHumanoid-v0)

    activation_fn = {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}[activation]
    kwargs = {"net_arch": {"pi": [50, 50], "vf": [50, 50]}, "activation_fn": activation_fn}
    n_steps = 64
    fast, _, slow, _ = run_both(env_id, 40, n_envs=n_envs, n_steps=n_steps, policy_kwargs=kwargs)
    assert fast._lean_policy.batched_ok
    assert_same_buffers(fast.rollout_buffer, slow.rollout_buffer)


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
    for name in ("observations", "actions", "rewards", "episode_starts", "timesteps"):
        np.testing.assert_array_equal(getattr(buffers[0], name)[:29], getattr(buffers[1], name)[:29], err_msg=name)
    for name in ("values", "log_probs"):  # the batched path's evaluation of the 29 rows collected
        assert_float32_close(getattr(buffers[0], name)[:29], getattr(buffers[1], name)[:29], name)
    assert not buffers[0].values[29:].any() and not buffers[0].log_probs[29:].any()  # rows not collected stay empty
    np.testing.assert_array_equal(buffers[0]._episode_step, buffers[1]._episode_step)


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
    def trained(fast, replay=None):  # built and trained one after the other: the seed sets torch's global generator
        venv = make_vec_env(_MatrixSpacesEnv, n_envs=2, seed=5)
        recorder = Recorder(replay)
        return GAETRPO("MlpPolicy", venv, n_steps=32, seed=5, fast_rollouts=fast).learn(128, callback=recorder), recorder

    fast, recorder = trained(True)
    slow, _ = trained(False, replay=recorder)
    assert fast._lean_policy.batched_ok
    assert_same_buffers(fast.rollout_buffer, slow.rollout_buffer)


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
    for name in BUFFER_FIELDS:
        np.testing.assert_array_equal(getattr(fast.rollout_buffer, name), getattr(slow.rollout_buffer, name), err_msg=name)


class _DictEnv(gym.Env):
    """A Dict observation (two Box entries) with Box actions and a time limit of 7 steps."""

    observation_space = gym.spaces.Dict(
        {"position": gym.spaces.Box(-1.0, 1.0, (3,)), "velocity": gym.spaces.Box(-2.0, 2.0, (2,))}
    )
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    def _obs(self):
        return {
            "position": self.np_random.uniform(-1, 1, 3).astype(np.float32),
            "velocity": self.np_random.uniform(-2, 2, 2).astype(np.float32),
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        obs = self._obs()
        return obs, float(action @ obs["velocity"]), False, self.t >= 7, {}


def test_dict_observations_take_the_per_step_path():
    """A Dict observation goes through the fast collector's per-step path (SB3's extractor): SB3's bits."""

    def trained(fast, replay=None):
        venv = make_vec_env(_DictEnv, n_envs=2, seed=2)
        recorder = Recorder(replay)
        model = GAETRPO("MultiInputPolicy", venv, n_steps=32, seed=2, fast_rollouts=fast)
        return model.learn(128, callback=recorder), recorder

    fast, fast_rec = trained(True)
    slow, slow_rec = trained(False, replay=fast_rec)
    assert fast_path_supported(fast) and not fast._lean_policy.batched_ok
    for key in _DictEnv.observation_space.spaces:
        np.testing.assert_array_equal(fast.rollout_buffer.observations[key], slow.rollout_buffer.observations[key])
    for name in BUFFER_FIELDS[1:]:  # everything but the observations (a dict of arrays, compared above)
        np.testing.assert_array_equal(getattr(fast.rollout_buffer, name), getattr(slow.rollout_buffer, name), name)
    assert fast_rec.events == slow_rec.events
    truncations = sum(info.get("TimeLimit.truncated", False) for step in slow_rec.seen for info in step["infos"])
    assert truncations > 0
    for a, b in zip(fast_rec.seen, slow_rec.seen, strict=True):
        assert th.equal(a["values"], b["values"]) and th.equal(a["log_probs"], b["log_probs"])
        for x, y in zip(a["infos"], b["infos"], strict=True):
            assert_same_info(x, y)


#: sha256 (first 16 hex digits) of the source of each SB3 method the fast collector reproduces or leans on,
#: in stable-baselines3 2.9 (setup.cfg pins the minor series)
SB3_SOURCES = {
    OnPolicyAlgorithm.collect_rollouts: "07f9eed35d9d7392",  # the loop, hooks, locals and timeout bootstrap
    OnPolicyAlgorithm._update_info_buffer: "f3aeefb5ce5b17e1",  # called with (infos, dones)
    RolloutBuffer.add: "624274151cae9064",  # inlined by the batched path
    ActorCriticPolicy.forward: "a105334089d8fc44",  # _LeanPolicy.__call__ and _RolloutActor
    ActorCriticPolicy.predict_values: "edf8b7d894703edf",  # _LeanPolicy.values
    DiagGaussianDistribution.proba_distribution: "ae7e9a25bc2f65d7",  # the std, once per rollout
    DiagGaussianDistribution.log_prob: "b9fff6ca39b95bc9",  # _gaussian_log_prob
}


@pytest.mark.parametrize("method", list(SB3_SOURCES), ids=lambda method: method.__qualname__)
def test_sb3_collector_source_unchanged(method):
    digest = hashlib.sha256(inspect.getsource(method).encode()).hexdigest()[:16]
    assert digest == SB3_SOURCES[method], (
        f"SB3's {method.__qualname__} changed (stable-baselines3 {__import__('stable_baselines3').__version__}). "
        "sb3_gae/common/fast_rollout.py reproduces it: re-read the new source, carry any change of the hooks, "
        "the locals, the timeout bootstrap, the buffer's add or the Gaussian's sample and log-probability into "
        "the collector, run tests/test_fast_rollout.py, then update this hash and the pin in setup.cfg."
    )
