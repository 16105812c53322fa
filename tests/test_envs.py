"""The paper's robots (§6.2): GaeHumanoid-v0 and GaeTARS-v0 as registered Gymnasium MuJoCo environments."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must be set before a GL context is made

import copy
import dataclasses
import inspect
import pickle
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gae_envs
from gae_envs.base import GaeLocomotionEnv
from gae_envs.humanoid import GaeHumanoidEnv
from gae_envs.tars import GaeTARSEnv
from gae_envs.terms import RewardCoefficients, StepTerms, compute_step, validate_env_kwargs
from gae_envs.worlds import INSTABILITY_WARNINGS

ENV_IDS = ["GaeHumanoid-v0", "GaeTARS-v0"]
# id -> (class, obs dim, action dim, nq, nv)
SPECS = {
    "GaeHumanoid-v0": (GaeHumanoidEnv, 33, 10, 17, 16),
    "GaeTARS-v0": (GaeTARSEnv, 21, 4, 11, 10),
}
# the geoms whose impacts the paper's cost charges: the feet, the four block ends for TARS
FEET = {
    "GaeHumanoid-v0": ("foot_left", "foot_right"),
    "GaeTARS-v0": ("block_outer_left", "block_inner_left", "block_inner_right", "block_outer_right"),
}
REWARD_TERMS = ("reward_forward", "reward_ctrl", "reward_impact", "reward_alive")


def make_unwrapped(env_id: str, **kwargs) -> GaeLocomotionEnv:
    env = gym.make(env_id, **kwargs).unwrapped
    assert isinstance(env, GaeLocomotionEnv)
    return env


def zero_action(env: gym.Env) -> np.ndarray:
    return np.zeros(env.action_space.shape, dtype=np.float32)


def lay_on_floor(env: GaeLocomotionEnv) -> None:
    """Rotate the robot 90° about y (lying on its back) and put its root just above the floor."""
    qpos = env.reference_qpos
    qpos[2] = 0.12
    qpos[3:7] = [np.cos(np.pi / 4), 0.0, -np.sin(np.pi / 4), 0.0]
    env.set_state(qpos, np.zeros(env.model.nv))


# ---------------------------------------------------------------------------------- registration


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_with_string_entry_point_and_cap(env_id):
    spec = gym.spec(env_id)
    assert isinstance(spec.entry_point, str) and spec.entry_point.startswith("gae_envs.")
    assert spec.max_episode_steps == gae_envs.MAX_EPISODE_STEPS == 1000
    env = gym.make(env_id)
    assert isinstance(env.unwrapped, SPECS[env_id][0])
    env.close()


def test_assets_are_found_by_absolute_path():
    for cls in (GaeHumanoidEnv, GaeTARSEnv):
        env = cls()
        assert os.path.isabs(env.fullpath) and os.path.isfile(env.fullpath)
        assert os.path.dirname(env.fullpath) == os.path.join(os.path.dirname(gae_envs.__file__), "assets")


def test_make_in_a_fresh_subprocess():
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('gae_envs:GaeTARS-v0')\n"
        "obs, _ = env.reset(seed=0)\n"
        "env2 = gym.make('gae_envs:GaeHumanoid-v0')\n"
        "obs2, _ = env2.reset(seed=0)\n"
        "print(obs.shape, obs2.shape, env.spec.max_episode_steps)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "(21,) (33,) 1000"


def test_package_does_not_import_sb3():
    code = (
        "import sys, gae_envs, gae_envs.humanoid, gae_envs.tars\n"
        "print('stable_baselines3' in sys.modules, 'torch' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False False"


# ------------------------------------------------------------------------------- API and shapes


@pytest.mark.filterwarnings("ignore:.*Box observation space m.* value is -?infinity:UserWarning")  # unbounded MuJoCo state
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id):
    env = make_unwrapped(env_id)
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id)
    sb3_env_checker.check_env(env, warn=False)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_shapes(env_id):
    _, obs_dim, act_dim, nq, nv = SPECS[env_id]
    env = gym.make(env_id)
    assert env.observation_space.shape == (obs_dim,)
    assert env.observation_space.dtype == np.float64
    assert env.action_space.shape == (act_dim,)
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    unwrapped = env.unwrapped
    assert (unwrapped.model.nq, unwrapped.model.nv, unwrapped.model.nu) == (nq, nv, act_dim)
    # free root + hinges only, every hinge actuated
    assert unwrapped.model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert np.all(unwrapped.model.jnt_type[1:] == mujoco.mjtJoint.mjJNT_HINGE)
    assert sorted(unwrapped.model.actuator_trnid[:, 0]) == list(range(1, unwrapped.model.njnt))
    assert unwrapped.dt == pytest.approx(0.01)
    obs, info = env.reset(seed=0)
    assert obs.shape == (obs_dim,) and obs.dtype == np.float64
    np.testing.assert_array_equal(obs, np.concatenate([unwrapped.data.qpos, unwrapped.data.qvel]))
    obs, _, _, _, info = env.step(env.action_space.sample())
    assert obs.shape == (obs_dim,)
    assert set(info) >= {*REWARD_TERMS, "cost", "x_velocity", "x_position", "unstable"}


def test_humanoid_joints_are_the_papers():
    env = GaeHumanoidEnv()
    hinges = [env.model.joint(i).name for i in range(1, env.model.njnt)]
    assert hinges == [
        "hip_roll_left",
        "hip_pitch_left",
        "knee_left",
        "hip_roll_right",
        "hip_pitch_right",
        "knee_right",
        "shoulder_pitch_left",
        "shoulder_roll_left",
        "shoulder_pitch_right",
        "shoulder_roll_right",
    ]
    actuated = [env.model.joint(j).name for j in env.model.actuator_trnid[:, 0]]
    assert actuated == hinges


def test_tars_blocks_share_one_axle():
    env = GaeTARSEnv()
    axle = env.model.body("axle").id
    blocks = [env.model.body(i) for i in range(env.model.nbody) if env.model.body(i).name.startswith("block_")]
    assert len(blocks) == 4
    for block in blocks:
        assert block.parentid[0] == axle
        joint = env.model.joint(env.model.body_jntadr[block.id])
        np.testing.assert_array_equal(joint.axis, [0.0, 1.0, 0.0])  # one shared horizontal axis
        np.testing.assert_array_equal(env.model.jnt_pos[joint.id], [0.0, 0.0, 0.0])
    # upright, side by side along the axle
    ys = sorted(float(env.model.body_pos[b.id][1]) for b in blocks)
    assert np.all(np.diff(ys) > 0.05)


# ------------------------------------------------------------------------------------- rewards


def brute_force_step(env: GaeLocomotionEnv, reference: mujoco.MjData, action: np.ndarray) -> dict[str, float]:
    """The step's four terms recomputed from MuJoCo state alone, independently of the env's sensors and gae_envs.terms.

    ``reference`` holds the state before the step. Before each substep: ``mj_forward``, then the net contact
    force of the floor on each foot/block from ``mj_contactForce`` (contact frame -> world, sign by which geom
    is the foot), the centre-of-mass velocity from the subtree-COM Jacobian times qvel, the torques as
    gear × clamped control. Then ``mj_step``.
    """
    model, coefs = env.model, env.coefs
    floor = model.geom("floor").id
    feet = [model.geom(name).id for name in FEET[env.spec.id]]
    root = model.body(env.root_body).id
    weight = model.body_subtreemass[root] * -model.opt.gravity[2]
    gear = model.actuator_gear[:, 0]
    jacp = np.zeros((3, model.nv))
    wrench = np.zeros(6)
    reference.ctrl[:] = action
    velocities, torque_sq, excess_sq = [], [], []
    for _ in range(env.frame_skip):
        mujoco.mj_forward(model, reference)
        net = np.zeros(3)
        for i in range(reference.ncon):
            contact = reference.contact[i]
            pair = {int(contact.geom1), int(contact.geom2)}
            if floor not in pair or not pair & set(feet):
                continue
            mujoco.mj_contactForce(model, reference, i, wrench)
            force_on_geom2 = contact.frame.reshape(3, 3).T @ wrench[:3]
            net += force_on_geom2 if int(contact.geom2) != floor else -force_on_geom2
        mujoco.mj_jacSubtreeCom(model, reference, jacp, root)
        velocities.append(float((jacp @ reference.qvel)[0]))
        torque_sq.append(float(np.sum((gear * np.clip(action, -1.0, 1.0)) ** 2)))
        excess_sq.append(max(0.0, float(np.linalg.norm(net)) - weight) ** 2)
        mujoco.mj_step(model, reference)
    fallen = reference.qpos[2] < coefs.fall_threshold and coefs.terminate_when_fallen
    return {
        "x_velocity": float(np.mean(velocities)),
        "reward_forward": coefs.forward_reward_weight * float(np.mean(velocities)),
        "reward_ctrl": -coefs.ctrl_cost_weight * float(np.mean(torque_sq)),
        "reward_impact": -coefs.impact_cost_weight * float(np.mean(excess_sq)),
        "reward_alive": 0.0 if fallen else coefs.alive_reward,
    }


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_exact_sum_of_info_terms(env_id):
    """Each term against MuJoCo's contact forces, Jacobians and controls; the reward is their exact sum."""
    env = gym.make(env_id)
    raw = env.unwrapped
    reference = mujoco.MjData(raw.model)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    touched_down = False
    for t in range(300):
        # random actions, with bursts of full torque that make the feet stamp and the robot fall
        action = (rng.uniform(-1.0, 1.0, size=raw.model.nu) * (3.0 if t % 50 < 5 else 1.0)).astype(np.float32)
        mujoco.mj_copyData(reference, raw.model, raw.data)
        expected = brute_force_step(raw, reference, action.astype(np.float64))
        _, reward, terminated, truncated, info = env.step(action)
        np.testing.assert_array_equal(raw.data.qpos, reference.qpos)  # the same physics
        for key, value in expected.items():
            assert info[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        assert reward == info["reward_forward"] + info["reward_ctrl"] + info["reward_impact"] + info["reward_alive"]
        assert info["cost"] == -reward
        assert info["x_position"] == raw.data.qpos[0] and info["root_height"] == raw.data.qpos[2]
        assert terminated == (info["reward_alive"] == 0.0)
        touched_down |= info["reward_impact"] < -0.01
        if terminated or truncated:
            env.reset()
    assert touched_down  # the impact term was exercised, not only its zero


def _trajectory(env_id: str) -> tuple[list[np.ndarray], int]:
    """Observations, rewards, flags and every info value of 600 random steps, across resets, with a NaN action, a
    state set to a huge velocity (MuJoCo resets it) and new coefficients half-way."""
    env = gym.make(env_id)
    rng = np.random.default_rng(5)
    obs, _ = env.reset(seed=11)
    rows = [obs]
    unstable = 0
    for i in range(600):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        if i == 100:
            action[1] = np.nan
        if i == 200:
            base = env.unwrapped
            base.set_state(base.data.qpos.copy(), np.full(base.model.nv, 1e12))
        if i == 300:
            base = env.unwrapped
            base.coefs = dataclasses.replace(base.coefs, alive_reward=0.5, impact_cost_weight=1e-5)
        obs, reward, terminated, truncated, info = env.step(action)
        rows.append(np.concatenate([obs, [reward, terminated, truncated], [info[key] for key in sorted(info)]]))
        unstable += info["unstable"]
        if terminated or truncated:
            obs, _ = env.reset()
            rows.append(obs)
    return rows, unstable


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_step_repeats_bit_for_bit_across_instabilities(env_id, monkeypatch, tmp_path):
    """Two runs of the single env (a batch of one through ``mujoco.rollout``) give the same bits: every observation,
    reward, flag and info value, across resets, a NaN action, an instability and a change of coefficients; both
    bad steps are detected."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    first, unstable = _trajectory(env_id)
    second, _ = _trajectory(env_id)
    assert len(first) == len(second) > 600
    for i, (a, b) in enumerate(zip(first, second, strict=True)):
        assert a.tobytes() == b.tobytes(), i
    assert unstable == 2  # the NaN action and the huge velocity, each detected


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_deep_copy_continues_as_the_original(env_id):
    """copy.deepcopy mid-episode: a new MjData, and the copy's next steps and reset are the original's bit for bit,
    while the original is left as it was."""
    env = gym.make(env_id)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
    twin = copy.deepcopy(env)
    assert twin.unwrapped.data is not env.unwrapped.data
    for action in rng.uniform(-1.0, 1.0, (100, *env.action_space.shape)).astype(np.float32):
        a, b = env.step(action), twin.step(action)
        assert a[0].tobytes() == b[0].tobytes() and a[1:4] == b[1:4] and a[4] == b[4]
    assert env.reset()[0].tobytes() == twin.reset()[0].tobytes()  # the same generator state


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_step_records_what_mj_step_gives(env_id):
    """The sensors after each substep and the state after the step, as the rollout of one world records them, equal
    a loop of ``mujoco.mj_step`` from Python on a copy of the same state; the env's ``MjData`` is left as it leaves
    the copy."""
    env = make_unwrapped(env_id)
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
    twin = mujoco.MjData(env.model)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(env.model, spec))
    mujoco.mj_getState(env.model, env.data, state, spec)
    mujoco.mj_setState(env.model, twin, state, spec)
    action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
    env.step(action)
    twin.ctrl[:] = action
    for k in range(env.frame_skip):
        mujoco.mj_step(env.model, twin)
        assert env._worlds.sensordata[0, k].tobytes() == twin.sensordata.tobytes(), k
    assert env._worlds.terms.state[0].tobytes() == np.concatenate([twin.qpos, twin.qvel]).tobytes()
    assert env.data.time == twin.time
    assert env.data.qpos.tobytes() == twin.qpos.tobytes() and env.data.xpos.tobytes() == twin.xpos.tobytes()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_compute_step_on_a_batch_equals_each_world_alone(env_id):
    """compute_step on B records: each row bit for bit what one record alone gives, and the formulas of the terms.

    Random records (sensors, actions, states), some fallen, one NaN action, one infinite state entry and one
    world the caller flags; the terms of the stable worlds are recomputed from the sensor addresses in plain
    numpy, independently of the compiled kernel.
    """
    env = make_unwrapped(env_id)
    layout, coefs, k = env.layout, env.coefs, env.frame_skip
    n = 12
    rng = np.random.default_rng(3)
    batch = StepTerms(n, k, layout)
    batch.record[:] = rng.normal(scale=40.0, size=batch.record.shape)
    batch.qpos[:, 2] = rng.uniform(0.0, 2.0 * coefs.fall_threshold, size=n)  # about half of them fallen
    batch.action[1, 0] = np.nan
    batch.qvel[2, 3] = np.inf
    batch.caller_unstable[3] = True
    compute_step(coefs, batch)
    keys = ("reward", "reward_forward", "reward_ctrl", "reward_impact", "reward_alive", "x_velocity", "terminated")
    for i in range(n):
        one = StepTerms(1, k, layout)
        one.record[0] = batch.record[i]
        one.caller_unstable[0] = batch.caller_unstable[i]
        compute_step(coefs, one)
        for key in (*keys, "unstable"):
            assert getattr(one, key)[0].tobytes() == getattr(batch, key)[i].tobytes(), (i, key)

    unstable = np.zeros(n, dtype=bool)
    unstable[1:4] = True
    np.testing.assert_array_equal(batch.unstable, unstable)
    fallen = batch.qpos[:, 2] < coefs.fall_threshold
    np.testing.assert_array_equal(batch.terminated, fallen | unstable)
    assert 0 < fallen[~unstable].sum() < (~unstable).sum()  # both outcomes among the stable worlds
    sensors = batch.sensordata  # (n, k, nsensordata)
    x_velocity = sensors[:, :, layout.com_vel_x].mean(axis=1)
    force = sum(sensors[:, :, group] for group in layout.impact)  # (n, k, 3)
    excess_sq = (np.maximum(0.0, np.linalg.norm(force, axis=-1) - layout.weight) ** 2).mean(axis=1)
    torque_sq = (sensors[:, :, layout.torque] ** 2).sum(axis=-1).mean(axis=1)
    stable = ~unstable
    np.testing.assert_allclose(batch.x_velocity[stable], x_velocity[stable], rtol=1e-12)
    np.testing.assert_allclose(batch.reward_forward[stable], coefs.forward_reward_weight * x_velocity[stable], rtol=1e-12)
    np.testing.assert_allclose(batch.reward_ctrl[stable], -coefs.ctrl_cost_weight * torque_sq[stable], rtol=1e-12)
    np.testing.assert_allclose(batch.reward_impact[stable], -coefs.impact_cost_weight * excess_sq[stable], rtol=1e-12)
    assert (excess_sq[stable] > 0).any() and (excess_sq[stable] == 0).any()  # both sides of the weight
    np.testing.assert_array_equal(batch.reward_alive, np.where(batch.terminated, 0.0, coefs.alive_reward))
    # an unstable world: no forward, impact or alive terms, the largest control cost, velocity 0
    np.testing.assert_array_equal(batch.reward_ctrl[unstable], -coefs.ctrl_cost_weight * layout.max_torque_sq)
    for key in ("reward_forward", "reward_impact", "reward_alive", "x_velocity"):
        np.testing.assert_array_equal(getattr(batch, key)[unstable], 0.0)
    terms = [batch.reward_forward, batch.reward_ctrl, batch.reward_impact, batch.reward_alive]
    np.testing.assert_array_equal(batch.reward, ((terms[0] + terms[1]) + terms[2]) + terms[3])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_torque_cost_grows_with_action_and_is_the_squared_torque(env_id):
    env = make_unwrapped(env_id)
    gear = env.model.actuator_gear[:, 0]
    costs = []
    for magnitude in (0.0, 0.3, 0.9, 5.0):
        env.reset(seed=0)
        action = np.full(env.action_space.shape, magnitude, dtype=np.float32)
        info = env.step(action)[4]
        clipped = np.clip(action, -1.0, 1.0)
        expected = -env.coefs.ctrl_cost_weight * np.sum((gear * clipped) ** 2)
        assert info["reward_ctrl"] == pytest.approx(expected, rel=1e-12)
        costs.append(-info["reward_ctrl"])
    assert costs[0] == 0.0
    assert costs[0] < costs[1] < costs[2]
    assert costs[3] == pytest.approx(costs[2] / 0.81)  # actions are clipped to [-1, 1]


def hold_pose(env: GaeLocomotionEnv, obs: np.ndarray) -> np.ndarray:
    """Joint-space PD towards the reference pose (every hinge at 0), as an action."""
    nq, gear = env.model.nq, env.model.actuator_gear[:, 0]
    return np.clip((-60.0 * obs[7:nq] - 3.0 * obs[nq + 6 :]) / gear, -1.0, 1.0).astype(np.float32)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_impact_term_is_zero_when_standing_and_large_at_a_touchdown(env_id):
    """The impact term measures impacts: ≈ 0 while the robot's weight rests on its feet, large when it lands."""
    env = make_unwrapped(env_id)
    env.reset(seed=0)
    standing, load = [], []
    steps, settled = {"GaeHumanoid-v0": (100, 60), "GaeTARS-v0": (300, 200)}[env_id]  # the humanoid falls by ≈ 130
    for _ in range(steps):
        _, _, terminated, _, info = env.step(zero_action(env))
        assert not terminated
        standing.append(-info["reward_impact"])
        load.append(np.linalg.norm(sum(env.data.sensordata[group] for group in env.layout.impact)))
    # quiet support once the start has settled (TARS rocks on its wide stance for up to ≈ 2 s after the reset
    # noise): far below a thousandth of the alive bonus per step
    assert max(standing[settled:]) < 1e-3 * env.coefs.alive_reward
    # meanwhile the feet carry the robot's weight: the term is not a cost on the static load
    assert np.mean(load[settled:]) == pytest.approx(env.layout.weight, rel=0.05)

    qpos = env.data.qpos.copy()
    qpos[2] += 0.3  # drop from 30 cm
    env.set_state(qpos, np.zeros(env.model.nv))
    landing = [-env.step(zero_action(env))[4]["reward_impact"] for _ in range(40)]
    assert max(landing) > 0.2 * env.coefs.alive_reward
    assert max(landing) > 1e3 * max(standing[settled:])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_forward_reward_follows_forward_velocity(env_id):
    env = make_unwrapped(env_id)
    rewards = {}
    for vx in (-1.0, 0.0, 1.0):
        env.reset(seed=0)
        qvel = np.zeros(env.model.nv)
        qvel[0] = vx  # the whole robot slides along x
        env.set_state(env.data.qpos.copy(), qvel)
        x_before = float(env.data.qpos[0])
        info = env.step(zero_action(env))[4]
        rewards[vx] = info["reward_forward"]
        assert np.sign(info["x_position"] - x_before) == np.sign(vx) or vx == 0.0
    assert rewards[1.0] > 0.5
    assert rewards[-1.0] < -0.5
    assert abs(rewards[0.0]) < 0.2
    assert rewards[-1.0] < rewards[0.0] < rewards[1.0]


# ------------------------------------------------------------------------- determinism, pickling


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_excluding_the_root_xy_position_drops_exactly_those_two_observations(env_id):
    """``exclude_current_positions_from_observation`` (Gymnasium's keyword): the observation is the full state without
    ``qpos[0:2]``; the trajectory, the rewards and every ``info`` value stay those of the full-state env."""
    actions = np.random.default_rng(1).uniform(-3, 3, size=(400, SPECS[env_id][2])).astype(np.float32)
    actions[40] = np.nan  # an unstable step returns the last finite observation: still without x-y
    full, part = gym.make(env_id), gym.make(env_id, exclude_current_positions_from_observation=True)
    assert part.observation_space.shape == (full.observation_space.shape[0] - 2,)
    (obs_f, info_f), (obs_p, info_p) = full.reset(seed=5), part.reset(seed=5)
    np.testing.assert_array_equal(obs_p, obs_f[2:])
    assert info_p == info_f
    resets = 0
    for action in actions:
        out_f, out_p = full.step(action), part.step(action)
        np.testing.assert_array_equal(out_p[0], out_f[0][2:])
        assert out_p[0].shape == part.observation_space.shape and out_p[0].flags.owndata
        assert out_p[1:4] == out_f[1:4] and out_p[4] == out_f[4]
        assert out_p[4]["x_position"] == full.unwrapped.data.qpos[0] or out_p[4]["unstable"]
        if out_f[2] or out_f[3]:
            resets += 1
            (obs_f, _), (obs_p, _) = full.reset(), part.reset()
            np.testing.assert_array_equal(obs_p, obs_f[2:])
    assert resets >= 2  # the comparison crossed episode ends


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_actions_same_trajectory(env_id):
    actions = np.random.default_rng(0).uniform(-1, 1, size=(100, SPECS[env_id][2])).astype(np.float32)

    def rollout() -> list[np.ndarray]:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=123)
        trajectory = [obs]
        for action in actions:
            obs, reward, terminated, truncated, _ = env.step(action)
            trajectory.append(np.append(obs, [reward, terminated]))
            if terminated or truncated:
                trajectory.append(env.reset()[0])
        return trajectory

    first, second = rollout(), rollout()
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_pickle_round_trip(env_id):
    env = gym.make(env_id, ctrl_cost_weight=3e-4, fall_threshold=0.1, reset_noise_scale=0.05).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert type(clone) is type(env)
    assert clone.coefs == env.coefs and clone.reset_noise_scale == env.reset_noise_scale == 0.05
    assert clone.coefs.ctrl_cost_weight == 3e-4 and clone.coefs.fall_threshold == 0.1
    np.testing.assert_array_equal(env.reset(seed=7)[0], clone.reset(seed=7)[0])
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    np.testing.assert_array_equal(env.step(action)[0], clone.step(action)[0])


# ------------------------------------------------------------------------------- starting state


def floor_gap(env: GaeLocomotionEnv) -> float:
    """Signed distance (m) between the floor and the robot's lowest colliding geom, from MuJoCo's geom distance."""
    model, data = env.model, env.data
    floor = model.geom("floor").id
    mujoco.mj_kinematics(model, data)
    return min(
        mujoco.mj_geomDistance(model, data, floor, g, 10.0, None)
        for g in range(model.ngeom)
        if model.geom_bodyid[g] > 0 and model.geom_contype[g] | model.geom_conaffinity[g]
    )


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("scale", [0.0, 0.02, 0.1])
def test_reset_noise_lies_within_its_scale(env_id, scale):
    env = make_unwrapped(env_id, reset_noise_scale=scale)
    nq = env.model.nq
    reference = env.reference_qpos
    deviations = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        qpos, qvel = obs[:nq], obs[nq:]
        assert np.linalg.norm(qpos[3:7]) == pytest.approx(1.0)
        # root x-y and hinges: additive noise; the root height is the one at which the robot touches the floor
        assert np.all(np.abs(qpos[[0, 1]] - reference[[0, 1]]) <= scale + 1e-12)
        assert np.all(np.abs(qpos[7:] - reference[7:]) <= scale + 1e-12)
        assert np.all(np.abs(qvel) <= scale + 1e-12)
        # a rotation vector in the cube of half-width scale rotates by at most sqrt(3) scale
        assert 2.0 * np.arccos(min(1.0, abs(float(np.dot(qpos[3:7], reference[3:7]))))) <= np.sqrt(3) * scale + 1e-9
        deviations.append(np.abs(obs - np.append(reference, np.zeros(env.model.nv))).max())
    if scale == 0.0:
        assert max(deviations) == pytest.approx(0.0, abs=1e-12)
    else:
        assert min(deviations) > 0.3 * scale  # the noise is really there


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_draws_in_the_documented_order(env_id):
    """From the seed's generator, one uniform draw each of: root x-y, root rotation vector, hinges, velocities."""
    from gymnasium.utils import seeding

    scale = 0.1
    env = make_unwrapped(env_id, reset_noise_scale=scale)
    model = env.model
    for seed in (0, 7, 123):
        obs, _ = env.reset(seed=seed)
        rng, _ = seeding.np_random(seed)
        xy, rotvec = rng.uniform(-scale, scale, size=2), rng.uniform(-scale, scale, size=3)
        hinges, qvel = rng.uniform(-scale, scale, size=model.nq - 7), rng.uniform(-scale, scale, size=model.nv)
        expected = model.qpos0.copy()
        expected[:2] += xy
        angle = np.linalg.norm(rotvec)
        half = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * rotvec / angle])  # axis-angle quaternion
        w, v = model.qpos0[3], model.qpos0[4:7]
        expected[3:7] = np.concatenate([[w * half[0] - v @ half[1:]], w * half[1:] + half[0] * v + np.cross(v, half[1:])])
        expected[7:] += hinges
        qpos = obs[: model.nq]
        np.testing.assert_allclose(np.delete(qpos, 2), np.delete(expected, 2), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(obs[model.nq :], qvel)
        assert floor_gap(env) == pytest.approx(0.0, abs=1e-9)  # the height: resting on the floor


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("scale", [0.02, 0.1])
def test_reset_never_starts_inside_the_floor(env_id, scale):
    """Over many seeds the lowest foot/block touches the floor: no penetration, no drop, no impact at the start."""
    env = make_unwrapped(env_id, reset_noise_scale=scale)
    first_impacts = []
    for seed in range(100):
        env.reset(seed=seed)
        assert floor_gap(env) == pytest.approx(0.0, abs=1e-9)
        if seed < 10 and scale == 0.02:  # the default
            first_impacts.append(-env.step(zero_action(env))[4]["reward_impact"])
    # the first step settles the robot on its feet: far cheaper than one alive bonus
    assert scale != 0.02 or max(first_impacts) < 0.25 * env.coefs.alive_reward


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reference_stands(env_id):
    """The standing reference is a sensible start: with zero action the robot does not fall at once."""
    env = make_unwrapped(env_id)
    env.reset(seed=0)
    standing_steps = 50 if env_id == "GaeHumanoid-v0" else 500  # TARS keeps standing on its blocks
    for _ in range(standing_steps):
        _, _, terminated, _, info = env.step(zero_action(env))
        assert not terminated
        assert info["reward_alive"] == env.coefs.alive_reward
    reference_height = env.reference_qpos[2]
    assert env.root_height > 0.9 * reference_height


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("seed", [0, 1])
def test_posture_controller_stands_and_earns_reward(env_id, seed):
    """Learnability: the motors are strong enough to hold the reference pose, and holding it pays."""
    env = gym.make(env_id)
    unwrapped = env.unwrapped
    nq, gear = unwrapped.model.nq, unwrapped.model.actuator_gear[:, 0]
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for _ in range(300):
        hinge_angles, hinge_velocities = obs[7:nq], obs[nq + 6 :]
        action = np.clip((-60.0 * hinge_angles - 3.0 * hinge_velocities) / gear, -1.0, 1.0)
        obs, reward, terminated, truncated, _ = env.step(action.astype(np.float32))
        total += reward
        assert not (terminated or truncated)
    assert total > 0.0


# ---------------------------------------------------------------------------------- episode end


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_robot_lying_on_the_floor_terminates(env_id):
    env = make_unwrapped(env_id)
    env.reset(seed=0)
    lay_on_floor(env)
    _, _, terminated, truncated, info = env.step(zero_action(env))
    assert terminated and not truncated
    assert not info["unstable"]
    assert info["reward_alive"] == 0.0
    assert info["root_height"] < env.coefs.fall_threshold


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_falling_can_be_ignored(env_id):
    env = make_unwrapped(env_id, terminate_when_fallen=False)
    env.reset(seed=0)
    lay_on_floor(env)
    terminated = env.step(zero_action(env))[2]
    assert not terminated


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_truncated_at_the_cap(env_id):
    env = gym.make(env_id, max_episode_steps=5, terminate_when_fallen=False)
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[3] for _ in range(5)]
    assert flags == [False, False, False, False, True]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_2000_random_steps_stay_finite(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    episodes = 0
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs))
        assert np.isfinite(reward)
        assert not info["unstable"]
        if terminated or truncated:
            episodes += 1
            obs, _ = env.reset()
    assert episodes >= 1


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("bad_value", [1e12, np.nan, np.inf, 1e6])
def test_forced_instability_ends_the_episode(env_id, bad_value, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    env = make_unwrapped(env_id)
    obs_before, _ = env.reset(seed=0)
    qvel = env.data.qvel.copy()
    qvel[:] = bad_value
    env.set_state(env.data.qpos.copy(), qvel)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert terminated and not truncated
    assert info["unstable"] is True
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    np.testing.assert_array_equal(obs, obs_before)  # the last finite observation
    assert info["reward_alive"] == 0.0 and info["reward_forward"] == 0.0
    total = info["reward_forward"] + info["reward_ctrl"] + info["reward_impact"] + info["reward_alive"]
    assert reward == total
    # a fresh episode is healthy again
    env.reset(seed=1)
    assert not env.step(zero_action(env))[4]["unstable"]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_only_the_bad_state_warnings_flag_a_step(env_id):
    """The step reads MuJoCo's BADQPOS, BADQVEL and BADQACC counters as one slice: any of them raised since the last
    step (here by hand, as ``set_state``'s ``mj_forward`` would) flags the step unstable; any other warning does not."""
    names = [mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING))]
    assert names[INSTABILITY_WARNINGS] == ["mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC"]
    env = make_unwrapped(env_id)
    for name in names:
        env.reset(seed=0)
        env.data.warning[int(getattr(mujoco.mjtWarning, name))].number += 1
        _, _, terminated, _, info = env.step(zero_action(env))
        flagged = name in names[INSTABILITY_WARNINGS]
        assert info["unstable"] is flagged and terminated is flagged, name


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_is_unstable_and_ends_the_episode(env_id, bad, tmp_path, monkeypatch):
    """MuJoCo would zero a NaN control silently, the cheapest torque there is: the step is flagged instead."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    env = make_unwrapped(env_id)
    obs_before, _ = env.reset(seed=0)
    action = zero_action(env)
    action[1] = bad
    obs, reward, terminated, truncated, info = env.step(action)
    assert info["unstable"] is True and terminated and not truncated
    np.testing.assert_array_equal(obs, obs_before)  # the last finite observation
    assert np.isfinite(reward)
    assert info["reward_forward"] == info["reward_impact"] == info["reward_alive"] == 0.0
    # no free control cost: the largest one any action in [-1, 1] can have
    gear = env.model.actuator_gear[:, 0]
    assert info["reward_ctrl"] == pytest.approx(-env.coefs.ctrl_cost_weight * np.sum(gear**2), rel=1e-12)
    assert reward < 0.0
    env.reset(seed=1)
    assert not env.step(zero_action(env))[4]["unstable"]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("shape", [(1,), (11,), (2, 10), ()])
def test_wrong_action_shape_raises(env_id, shape):
    env = make_unwrapped(env_id)
    env.reset(seed=0)
    state = env.data.qpos.copy()
    with pytest.raises(ValueError, match="Action dimension mismatch"):
        env.step(np.zeros(shape, dtype=np.float32))
    np.testing.assert_array_equal(env.data.qpos, state)  # refused before any physics


GOOD_KWARGS = dict(
    frame_skip=2,
    forward_reward_weight=1.0,
    ctrl_cost_weight=1e-5,
    impact_cost_weight=1e-5,
    alive_reward=1.0,
    fall_threshold=0.5,
    reset_noise_scale=0.02,
    terminate_when_fallen=True,
)
BAD_KWARGS = (
    [
        (name, value)
        for name in (
            "forward_reward_weight",
            "ctrl_cost_weight",
            "impact_cost_weight",
            "alive_reward",
            "fall_threshold",
            "reset_noise_scale",
        )
        for value in (np.nan, np.inf, -np.inf, -1e-3, "1")
    ]
    + [("frame_skip", 0), ("frame_skip", -2), ("frame_skip", 1.5), ("frame_skip", True), ("terminate_when_fallen", "no")]
    + [
        ("exclude_current_positions_from_observation", 1),
        ("exclude_current_positions_from_observation", "yes"),
    ]
)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize(("name", "value"), BAD_KWARGS)
def test_bad_keyword_raises_value_error_naming_it(env_id, name, value):
    with pytest.raises(ValueError, match=name):
        gym.make(env_id, **{name: value})


def test_the_coefficients_are_one_dataclass_the_envs_share(env_id="GaeTARS-v0"):
    """Every keyword of RewardCoefficients is an env keyword; the env's coefs are one RewardCoefficients, which refuses
    a bad value naming the field; the robots declare only their model, root and defaults."""
    env = make_unwrapped(env_id, alive_reward=0.25)
    assert isinstance(env.coefs, RewardCoefficients) and env.coefs.alive_reward == 0.25
    names = [field.name for field in dataclasses.fields(RewardCoefficients)]
    for cls in (GaeHumanoidEnv, GaeTARSEnv):
        parameters = inspect.signature(cls.__init__).parameters
        assert set(names) <= set(parameters)
        for name, value in cls.defaults.items():
            assert parameters[name].default == value and "None" not in str(parameters[name].annotation)
        assert parameters["xml_file"].default.endswith(cls.model_file)
        assert cls.__init__.__qualname__ == f"{cls.__qualname__}.__init__"  # its own, made from the base's
    with pytest.raises(ValueError, match="alive_reward"):
        RewardCoefficients(**{**dataclasses.asdict(env.coefs), "alive_reward": -1.0})
    with pytest.raises(ValueError, match="terminate_when_fallen"):
        RewardCoefficients(**{**dataclasses.asdict(env.coefs), "terminate_when_fallen": 1})
    with pytest.raises(TypeError, match="no_such_keyword"):
        type("BadRobot", (GaeLocomotionEnv,), {"model_file": "gae_tars.xml", "defaults": {"no_such_keyword": 1.0}})


def test_validation_is_one_function():
    """The checks the envs run are gae_envs.terms.validate_env_kwargs (the batched env calls the same one)."""
    validate_env_kwargs(**GOOD_KWARGS)
    for name, value in BAD_KWARGS:
        with pytest.raises(ValueError, match=name):
            validate_env_kwargs(**{**GOOD_KWARGS, name: value})


# ------------------------------------------------------------------------------------ rendering


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_and_depth_rendering(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as error:  # pragma: no cover - depends on the machine's OpenGL
        pytest.skip(f"no headless OpenGL ({os.environ.get('MUJOCO_GL')}): {error}")
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
    env.step(env.action_space.sample())
    assert env.render().std() > 0
    env.close()

    depth_env = gym.make(env_id, render_mode="depth_array", width=48, height=32)
    depth_env.reset(seed=0)
    depth = depth_env.render()
    assert depth.shape == (32, 48)
    assert np.all(np.isfinite(depth)) and depth.std() > 0
    depth_env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_camera_tracks_the_robot(env_id):
    env = make_unwrapped(env_id)
    env.reset(seed=0)
    camera = env.model.camera("track")
    assert env.model.cam_mode[camera.id] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    assert env.mujoco_renderer.camera_id == camera.id
    start = env.data.cam_xpos[camera.id].copy()
    qpos = env.data.qpos.copy()
    qpos[0] += 5.0
    env.set_state(qpos, env.data.qvel.copy())
    np.testing.assert_allclose(env.data.cam_xpos[camera.id] - start, [5.0, 0.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_frame_skip_sets_the_control_step(env_id):
    env = make_unwrapped(env_id, frame_skip=4)
    assert env.dt == pytest.approx(0.02)
    assert env.metadata["render_fps"] == 50
    env.reset(seed=0)
    time_before = env.data.time
    env.step(zero_action(env))
    assert env.data.time - time_before == pytest.approx(0.02)


@pytest.mark.parametrize("cls", [GaeHumanoidEnv, GaeTARSEnv])
def test_docstring_is_an_env_card(cls):
    doc = cls.__doc__
    sections = ["Description", "Action Space", "Observation Space", "Rewards", "Starting State", "Episode End"]
    sections += ["Arguments", "Version History"]
    positions = [doc.index(f"## {section}") for section in sections]
    assert positions == sorted(positions)
    for name in ("forward_reward_weight", "ctrl_cost_weight", "impact_cost_weight", "alive_reward", "fall_threshold"):
        assert f"`{name}`" in doc
