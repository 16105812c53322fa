"""Shared machinery of the GAE paper's locomotion tasks (§6.2): reward, termination, reset noise, instability guard.

The paper's cost, negated into a reward, is

    r = w_fwd · v_x  −  w_ctrl · ‖τ‖²  −  w_impact · ‖f‖²  +  r_alive · [state is not terminal]

with v_x the robot's centre-of-mass velocity along x, τ the joint torques (gear × action),
f the contact forces on the feet (block ends for TARS) and r_alive a constant. Each term is a
keyword argument of the concrete environments, and each is returned in ``info``.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium.envs.mujoco import MujocoEnv
from gymnasium.spaces import Box
from numpy.typing import NDArray

ASSETS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets")

# MuJoCo's own instability reports: a NaN, inf or huge (> mjMAXVAL) value in qpos, qvel or qacc.
# MuJoCo resets mjData to the model's default pose when it raises one (auto-reset), so the state
# stays finite, but the episode is over.
_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


def asset_path(file_name: str) -> str:
    """Absolute path of an MJCF file shipped in ``gae_envs/assets`` (Gymnasium looks in its own folder otherwise)."""
    return os.path.join(ASSETS_DIR, file_name)


def small_rotation_quat(rotvec: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) of the rotation vector ``rotvec`` (axis × angle, radians)."""
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    angle = float(np.linalg.norm(rotvec))
    if angle > 0.0:
        mujoco.mju_axisAngle2Quat(quat, rotvec / angle, angle)
    return quat


class GaeLocomotionEnv(MujocoEnv):
    """Base class of ``GaeHumanoid`` and ``GaeTARS``; not registered itself.

    Subclasses set :attr:`impact_geoms` (the geoms whose contact forces make up the impact cost,
    grouped per limb) and call :meth:`__init__` with their coefficients. The observation is the
    full MuJoCo state ``concatenate([qpos, qvel])``, as in the paper's state dimensions.

    :param xml_file: absolute path of the MJCF model
    :param frame_skip: MuJoCo steps per environment step; the control step is ``timestep * frame_skip``
    :param forward_reward_weight: weight of the centre-of-mass x velocity (m/s)
    :param ctrl_cost_weight: weight of the squared joint torques ``‖τ‖²`` (N² m²)
    :param impact_cost_weight: weight of the squared contact forces on the feet ``‖f‖²`` (N²)
    :param alive_reward: constant reward for every step whose resulting state is not terminal
    :param fall_threshold: the episode terminates when the root's height falls below this (m)
    :param terminate_when_fallen: whether falling terminates the episode
    :param reset_noise_scale: half-width of the uniform reset noise around the reference state
    :param camera_name: name of the MJCF camera used by ``rgb_array``/``depth_array`` (the tracking camera)
    :param kwargs: passed on to :class:`gymnasium.envs.mujoco.MujocoEnv` (``render_mode``, ``width``, ``height``, ...)
    """

    # render_fps is set per instance (it follows frame_skip); MujocoEnv asserts it equals 1 / dt
    metadata = {"render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"]}  # noqa: RUF012

    #: groups of geom names; the contact forces of each group are summed into one force vector
    impact_geoms: ClassVar[tuple[tuple[str, ...], ...]] = ()
    #: name of the free-floating root body
    root_body: ClassVar[str] = ""

    def __init__(
        self,
        xml_file: str,
        frame_skip: int,
        forward_reward_weight: float,
        ctrl_cost_weight: float,
        impact_cost_weight: float,
        alive_reward: float,
        fall_threshold: float,
        terminate_when_fallen: bool,
        reset_noise_scale: float,
        camera_name: str | None = "track",
        **kwargs: Any,
    ) -> None:
        self._forward_reward_weight = forward_reward_weight
        self._ctrl_cost_weight = ctrl_cost_weight
        self._impact_cost_weight = impact_cost_weight
        self._alive_reward = alive_reward
        self._fall_threshold = fall_threshold
        self._terminate_when_fallen = terminate_when_fallen
        self._reset_noise_scale = reset_noise_scale

        if kwargs.get("camera_id") is not None:
            camera_name = None
        MujocoEnv.__init__(
            self,
            xml_file,
            frame_skip,
            observation_space=None,
            camera_name=camera_name,
            **kwargs,
        )
        # instance-level metadata so that render_fps follows frame_skip (MujocoEnv checks it against 1 / dt)
        self.metadata = {**self.metadata, "render_fps": int(np.round(1.0 / self.dt))}

        obs_size = self.model.nq + self.model.nv
        self.observation_space = Box(low=-np.inf, high=np.inf, shape=(obs_size,), dtype=np.float64)
        self.action_space = Box(low=-1.0, high=1.0, shape=(self.model.nu,), dtype=np.float32)

        self._root_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, self.root_body)
        # geom id -> impact group (-1: not counted)
        self._impact_group = np.full(self.model.ngeom, -1, dtype=np.int64)
        for group, names in enumerate(self.impact_geoms):
            for name in names:
                self._impact_group[self.model.geom(name).id] = group
        self._contact_wrench = np.zeros(6)
        self._last_finite_obs = self._get_obs()
        self._warnings_seen = self._instability_count()

    # ------------------------------------------------------------------ state

    @property
    def reference_qpos(self) -> NDArray[np.float64]:
        """The standing reference configuration: the model's ``qpos0`` (the pose written in the MJCF)."""
        return self.init_qpos.copy()

    @property
    def root_height(self) -> float:
        """Height of the root body's origin (m): ``qpos[2]``."""
        return float(self.data.qpos[2])

    def _get_obs(self) -> NDArray[np.float64]:
        return np.concatenate([self.data.qpos, self.data.qvel]).astype(np.float64)

    def center_of_mass_x(self) -> float:
        """x position of the robot's centre of mass (m); valid after ``mj_forward``."""
        return float(self.data.subtree_com[self._root_id, 0])

    def _state_is_finite(self) -> bool:
        return bool(np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all())

    def _instability_count(self) -> int:
        return int(sum(self.data.warning[w].number for w in _INSTABILITY_WARNINGS))

    # ----------------------------------------------------------------- forces

    def impact_force_sq(self) -> float:
        """``‖f‖²``: the sum over impact groups (feet, blocks) of the squared norm of the group's net contact force (N²).

        Computed from the contacts of the last ``mj_forward``/``mj_step`` with :func:`mujoco.mj_contactForce`
        (normal and friction components), rotated to the world frame and summed per group, so the value
        does not depend on how many contact points MuJoCo uses for one foot.
        """
        n_groups = len(self.impact_geoms)
        if n_groups == 0 or self.data.ncon == 0:
            return 0.0
        forces = np.zeros((n_groups, 3))
        contact = self.data.contact
        group1 = self._impact_group[contact.geom1]
        group2 = self._impact_group[contact.geom2]
        for i in np.flatnonzero((group1 >= 0) | (group2 >= 0)):
            if contact.efc_address[i] < 0:
                continue
            mujoco.mj_contactForce(self.model, self.data, int(i), self._contact_wrench)
            # contact frame rows: normal, tangent 1, tangent 2; the force acts on geom2 (normal points 1 -> 2)
            force_world = contact.frame[i].reshape(3, 3).T @ self._contact_wrench[:3]
            if group2[i] >= 0:
                forces[group2[i]] += force_world
            if group1[i] >= 0:
                forces[group1[i]] -= force_world
        return float(np.sum(forces**2))

    # ------------------------------------------------------------------ step

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float64], np.float64, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (self.model.nu,):
            raise ValueError(f"Action dimension mismatch. Expected {(self.model.nu,)}, found {action.shape}")
        x_before = self.center_of_mass_x()
        # compared with the count at the end of the last step/reset, so that an instability raised in
        # between (e.g. by set_state's mj_forward, after which MuJoCo has already auto-reset) is caught too
        warnings_before = self._warnings_seen

        self.data.ctrl[:] = action  # MuJoCo clamps to ctrlrange [-1, 1]; a NaN control is zeroed by MuJoCo (BADCTRL)
        impact_sq = 0.0
        unstable = False
        for _ in range(self.frame_skip):
            mujoco.mj_step(self.model, self.data)
            if self._instability_count() > warnings_before or not self._state_is_finite():
                unstable = True
                break
            # forces of the contacts this substep integrated over: mean of ‖f‖² over the control step
            impact_sq += self.impact_force_sq() / self.frame_skip
        # torques actually applied: gear * clamped control, N m
        torque_sq = float(np.sum(np.square(self.data.actuator_force * self.model.actuator_gear[:, 0])))

        if not unstable:
            # bring positions, contacts and centre of mass up to date with the integrated state
            mujoco.mj_forward(self.model, self.data)
            unstable = self._instability_count() > warnings_before or not self._state_is_finite()

        self._warnings_seen = self._instability_count()

        if unstable:
            observation = self._last_finite_obs.copy()
            x_velocity = 0.0
            x_position = float(observation[0])
            fallen = True
        else:
            observation = self._get_obs()
            self._last_finite_obs = observation.copy()
            x_velocity = (self.center_of_mass_x() - x_before) / self.dt
            x_position = float(self.data.qpos[0])
            fallen = self.root_height < self._fall_threshold
        terminated = bool(unstable or (fallen and self._terminate_when_fallen))

        reward_forward = self._forward_reward_weight * x_velocity
        reward_ctrl = -self._ctrl_cost_weight * torque_sq if np.isfinite(torque_sq) else 0.0
        reward_impact = 0.0 if unstable else -self._impact_cost_weight * impact_sq
        reward_alive = 0.0 if terminated else self._alive_reward
        # the exact sum of the four floats reported in info (a test checks it with ==)
        reward = np.float64(reward_forward + reward_ctrl + reward_impact + reward_alive)

        info = {
            "reward_forward": reward_forward,
            "reward_ctrl": reward_ctrl,
            "reward_impact": reward_impact,
            "reward_alive": reward_alive,
            "cost": float(-reward),
            "x_velocity": x_velocity,
            "x_position": x_position,
            "root_height": float(observation[2]),
            "unstable": unstable,
        }
        if self.render_mode == "human":
            self.render()
        # truncation is left to the TimeLimit wrapper added by gym.make (max_episode_steps)
        return observation, reward, terminated, False, info

    # ----------------------------------------------------------------- reset

    def reset_model(self) -> NDArray[np.float64]:
        """Uniform noise of half-width ``reset_noise_scale`` around the reference state.

        Root position and hinge angles get additive noise; the root orientation is the reference one
        rotated by a rotation vector drawn uniformly from the same cube (so the quaternion stays unit);
        every velocity is uniform noise around zero.
        """
        scale = self._reset_noise_scale
        qpos = self.reference_qpos
        qpos[:3] += self.np_random.uniform(-scale, scale, size=3)
        rotation = small_rotation_quat(self.np_random.uniform(-scale, scale, size=3))
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, qpos[3:7].copy(), rotation)
        qpos[3:7] = quat
        qpos[7:] += self.np_random.uniform(-scale, scale, size=self.model.nq - 7)
        qvel = self.init_qvel + self.np_random.uniform(-scale, scale, size=self.model.nv)
        self.set_state(qpos, qvel)
        observation = self._get_obs()
        self._last_finite_obs = observation.copy()
        self._warnings_seen = self._instability_count()
        return observation

    def _get_reset_info(self) -> dict[str, Any]:
        return {"x_position": float(self.data.qpos[0]), "root_height": self.root_height}
