"""Shared machinery of the GAE paper's locomotion tasks (§6.2): the MuJoCo env around :mod:`gae_envs.terms`.

The paper's cost, negated into a reward, is

    r = w_fwd · v_x  −  w_ctrl · ‖τ‖²  −  w_impact · e²  +  r_alive · [state is not terminal]

with v_x the robot's centre-of-mass velocity along x, τ the joint torques (gear × action), e the net
contact force on the feet (block ends for TARS) in excess of the robot's weight (our reading of the
paper's "quadratic costs on foot impacts") and r_alive a constant. Each term is a keyword argument
of the concrete environments, and each is returned in ``info``. The terms are computed by
:func:`gae_envs.terms.compute_step` from MuJoCo's sensors, the same code the batched env runs.
"""

from __future__ import annotations

import copy
import os
import pickle
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium.envs.mujoco import MujocoEnv
from gymnasium.spaces import Box
from numpy.typing import NDArray

from . import physics
from .terms import Coefficients, SensorLayout, StepTerms, colliding_body_geoms, sample_reset_state, validate_env_kwargs

ASSETS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets")

# MuJoCo's own instability reports: a NaN, inf or huge (> mjMAXVAL) value in qpos, qvel or qacc.
# MuJoCo resets mjData to the model's default pose when it raises one (auto-reset), so the state
# stays finite, but the episode is over.
_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
#: the three counters, consecutive in mjtWarning: one slice of ``data.warning.number`` (one ``tolist()`` a step)
INSTABILITY_WARNINGS = slice(_BADQPOS, _BADQACC + 1)
_QPOS_QVEL = int(mujoco.mjtState.mjSTATE_QPOS) | int(mujoco.mjtState.mjSTATE_QVEL)  # qpos then qvel


def asset_path(file_name: str) -> str:
    """Absolute path of an MJCF file shipped in ``gae_envs/assets`` (Gymnasium looks in its own folder otherwise)."""
    return os.path.join(ASSETS_DIR, file_name)


class GaeLocomotionEnv(MujocoEnv):
    """Base class of ``GaeHumanoid`` and ``GaeTARS``; not registered itself.

    Subclasses set :attr:`root_body` and call :meth:`__init__` with their coefficients; their MJCF declares
    the sensors :class:`gae_envs.terms.SensorLayout` reads. The observation is the full MuJoCo state
    ``concatenate([qpos, qvel])``, as in the paper's state dimensions.

    :param xml_file: absolute path of the MJCF model
    :param frame_skip: MuJoCo steps per environment step (>= 1); the control step is ``timestep * frame_skip``
    :param forward_reward_weight: weight of the centre-of-mass x velocity (m/s), >= 0
    :param ctrl_cost_weight: weight of the squared joint torques ``‖τ‖²`` (N² m²), >= 0
    :param impact_cost_weight: weight of the squared foot impact force ``e²`` (N²), >= 0
    :param alive_reward: constant reward for every step whose resulting state is not terminal, >= 0
    :param fall_threshold: the episode terminates when the root's height falls below this (m), >= 0
    :param terminate_when_fallen: whether falling terminates the episode
    :param reset_noise_scale: half-width of the uniform reset noise around the reference state, >= 0
    :param exclude_current_positions_from_observation: leave the root's x-y position (``qpos[0:2]``) out of the
        observation, as Gymnasium's MuJoCo tasks do by default; ``False`` (the default) observes the full state,
        the paper's state dimensions. ``info`` has ``x_position`` either way.
    :param camera_name: name of the MJCF camera used by ``rgb_array``/``depth_array`` (the tracking camera)
    :param kwargs: passed on to :class:`gymnasium.envs.mujoco.MujocoEnv` (``render_mode``, ``width``, ``height``, ...)
    :raises ValueError: for a non-finite or negative coefficient, threshold or noise scale, ``frame_skip < 1``,
        or a flag that is not a bool
    """

    # render_fps is set per instance (it follows frame_skip); MujocoEnv asserts it equals 1 / dt
    metadata = {"render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"]}  # noqa: RUF012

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
        exclude_current_positions_from_observation: bool = False,
        camera_name: str | None = "track",
        **kwargs: Any,
    ) -> None:
        validate_env_kwargs(
            frame_skip=frame_skip,
            forward_reward_weight=forward_reward_weight,
            ctrl_cost_weight=ctrl_cost_weight,
            impact_cost_weight=impact_cost_weight,
            alive_reward=alive_reward,
            fall_threshold=fall_threshold,
            reset_noise_scale=reset_noise_scale,
            terminate_when_fallen=terminate_when_fallen,
            exclude_current_positions_from_observation=exclude_current_positions_from_observation,
        )
        #: the reward coefficients and the fall criterion
        self.coefs = Coefficients(
            forward_reward_weight=float(forward_reward_weight),
            ctrl_cost_weight=float(ctrl_cost_weight),
            impact_cost_weight=float(impact_cost_weight),
            alive_reward=float(alive_reward),
            fall_threshold=float(fall_threshold),
            terminate_when_fallen=bool(terminate_when_fallen),
        )
        #: half-width of the uniform reset noise
        self.reset_noise_scale = float(reset_noise_scale)
        #: where the observation starts in the state ``[qpos, qvel]``: 2 without the root's x-y position, else 0
        self.observation_start = 2 if exclude_current_positions_from_observation else 0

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

        obs_size = self.model.nq + self.model.nv - self.observation_start
        self.observation_space = Box(low=-np.inf, high=np.inf, shape=(obs_size,), dtype=np.float64)
        self.action_space = Box(low=-1.0, high=1.0, shape=(self.model.nu,), dtype=np.float32)

        #: where the step's quantities are in ``sensordata``
        self.layout = SensorLayout.from_model(self.model, self.root_body)
        self._floor_id = self.model.geom("floor").id
        self._body_geoms = colliding_body_geoms(self.model)
        self._scratch = mujoco.MjData(self.model)  # kinematics of the reset pose
        # the step's buffers (a batch of one), filled in place: the record compute_step reads (its rows are
        # views: the sensors after each substep, the action, the state after the step) and the outputs
        self._terms = StepTerms(1, frame_skip, self.layout)
        self._substep_sensors = list(self._terms.sensordata[0])
        self._action = self._terms.action[0]
        self._state = self._terms.state[0]
        self._caller_unstable = self._terms.caller_unstable
        self._action_shape = (self.model.nu,)
        self._control_dt = self.dt
        self._half_timestep = 0.5 * self.model.opt.timestep
        self._last_finite_state = np.concatenate([self.data.qpos, self.data.qvel])  # [qpos, qvel], not the caller's
        self._observation = self._last_finite_state[self.observation_start :]
        self._terms.set_coefficients(self.coefs)
        self._episode_steps = 0  # steps since the last reset (named in a MuJoCo error)
        #: the compiled step and MuJoCo's instability count at the end of the last step or reset
        self._binding = physics.Binding(self.model, self.data, self._control_dt, self._terms, self._last_finite_state)

    # ------------------------------------------------------------------ state

    @property
    def reference_qpos(self) -> NDArray[np.float64]:
        """The standing reference configuration: the model's ``qpos0`` (the pose written in the MJCF)."""
        return self.init_qpos.copy()

    @property
    def root_height(self) -> float:
        """Height of the root body's origin (m): ``qpos[2]``."""
        return float(self.data.qpos[2])

    # ------------------------------------------------------------------ step

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float64], np.float64, bool, bool, dict[str, Any]]:
        model, data = self.model, self.data
        if getattr(action, "shape", None) != self._action_shape and np.shape(action) != self._action_shape:
            raise ValueError(f"Action dimension mismatch. Expected {self._action_shape}, found {np.shape(action)}")
        self._action[:] = action
        terms = self._terms
        binding = self._binding
        if terms._coefs is not self.coefs:  # new coefficients
            terms.set_coefficients(self.coefs)
        self._episode_steps += 1
        if physics.COMPILED_STEP:  # opt-in: a MuJoCo error here ends the process (gae_envs.physics)
            binding.step()
        else:
            try:
                self._python_physics(model, data)
            except mujoco.FatalError as error:
                raise self.mujoco_error(error) from error
            binding.finish()
        forward, ctrl, impact, alive, cost, x_velocity, x_position, root_height, _, unstable, terminated = (
            binding.report.tolist()
        )
        info = {
            "reward_forward": forward,
            "reward_ctrl": ctrl,
            "reward_impact": impact,
            "reward_alive": alive,
            "cost": cost,
            "x_velocity": x_velocity,
            "x_position": x_position,
            "root_height": root_height,
            "unstable": unstable == 1.0,
        }
        if self.render_mode == "human":
            self.render()
        # the observation is a copy (the caller may modify it); truncation is left to gym.make's TimeLimit
        return self._observation.copy(), terms.reward[0], terminated == 1.0, False, info

    def mujoco_error(self, error: mujoco.FatalError) -> mujoco.FatalError:
        """MuJoCo's ``error`` in this env's step, as ``mujoco.FatalError`` naming the env, its model file and the step."""
        name = self.spec.id if self.spec is not None else type(self).__name__
        where = f"{name} ({type(self).__name__} on {self.fullpath}), step {self._episode_steps} of the episode"
        return mujoco.FatalError(f"{where}: MuJoCo error: {error}")

    def _python_physics(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """What :meth:`gae_envs.physics.Binding.step` does before :meth:`~gae_envs.physics.Binding.finish`, from Python."""
        # compared with the count at the end of the last step/reset, so that an instability raised in
        # between (e.g. by set_state's mj_forward, after which MuJoCo has already auto-reset) is caught too
        warnings_before = self._binding.seen
        time_before = data.time
        np.copyto(data.ctrl, self._action)  # MuJoCo clamps to ctrlrange [-1, 1]; terms.py flags a non-finite action
        for sensors in self._substep_sensors:
            mujoco.mj_step(model, data)
            np.copyto(sensors, data.sensordata)
        mujoco.mj_getState(model, data, self._state, _QPOS_QVEL)
        # an auto-reset puts time back to 0 (both paths check this); the warning counters catch the rest
        seen = self._binding.count()
        self._binding.seen = seen
        self._caller_unstable[0] = seen > warnings_before or (
            abs(data.time - time_before - self._control_dt) > self._half_timestep
        )

    def __deepcopy__(self, memo: dict[int, Any]) -> GaeLocomotionEnv:
        """A copy in the same state: a new env from the same arguments, with this one's MuJoCo state and generator.

        The state is ``mjSTATE_INTEGRATION`` (time, ``qpos``, ``qvel``, controls, applied forces, warm start), so
        the copy's next steps are this env's bit for bit. The copy is built from the constructor's arguments
        (``EzPickle``, as ``pickle`` does): changes made to ``model`` after construction are not copied.
        """
        new: GaeLocomotionEnv = pickle.loads(pickle.dumps(self))
        memo[id(self)] = new
        new.coefs = self.coefs
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.zeros(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        mujoco.mj_setState(new.model, new.data, state, spec)
        mujoco.mj_forward(new.model, new.data)
        new._last_finite_state[:] = self._last_finite_state
        new._episode_steps = self._episode_steps
        new._binding.mark_counters()  # the copy's own (fresh) MuJoCo counters
        if self._np_random is not None:
            new._np_random = copy.deepcopy(self._np_random, memo)
            new._np_random_seed = self._np_random_seed
        return new

    # ----------------------------------------------------------------- reset

    def reset_model(self) -> NDArray[np.float64]:
        """Uniform noise of half-width ``reset_noise_scale`` around the reference state, resting on the floor.

        See :func:`gae_envs.terms.sample_reset_state`: root x-y offset, root rotation vector, hinge angles and
        velocities drawn uniformly from ``[-reset_noise_scale, reset_noise_scale]``; the root height is the one
        at which the lowest foot (block) touches the floor, so no start is inside the floor or above it.
        """
        qpos, qvel = sample_reset_state(
            self.model, self._scratch, self.np_random, self.reset_noise_scale, self._floor_id, self._body_geoms
        )
        self.set_state(qpos, qvel)
        mujoco.mj_getState(self.model, self.data, self._last_finite_state, _QPOS_QVEL)
        self._binding.mark_counters()
        self._episode_steps = 0
        return self._last_finite_state[self.observation_start :].copy()

    def _get_reset_info(self) -> dict[str, Any]:
        return {"x_position": float(self.data.qpos[0]), "root_height": self.root_height}
