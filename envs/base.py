"""Shared machinery of the GAE paper's locomotion tasks (§6.2): the MuJoCo env around :mod:`gae_envs.terms`.

The paper's cost, negated into a reward, is

    r = w_fwd · v_x  −  w_ctrl · ‖τ‖²  −  w_impact · e²  +  r_alive · [state is not terminal]

with v_x the robot's centre-of-mass velocity along x, τ the joint torques (gear × action), e the net
contact force on the feet (block ends for TARS) in excess of the robot's weight (our reading of the
paper's "quadratic costs on foot impacts") and r_alive a constant. Each term is a keyword argument
of the concrete environments, and each is returned in ``info``. The terms are computed by
:func:`gae_envs.terms.compute_step` from MuJoCo's sensors. The single env steps as a batch of one
(:class:`gae_envs.worlds.Worlds`): the same ``mujoco.rollout`` call and the same code after it as the batched env.
"""

from __future__ import annotations

import copy
import inspect
import os
import pickle
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium.envs.mujoco import MujocoEnv
from gymnasium.spaces import Box
from gymnasium.utils import EzPickle
from numpy.typing import NDArray

from .terms import SensorLayout, colliding_body_geoms, sample_reset_state, validate_env_kwargs
from .worlds import _FULLPHYSICS, FLOAT_INFO_KEYS, INSTABILITY_WARNINGS, Worlds

ASSETS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets")

_QPOS_QVEL = int(mujoco.mjtState.mjSTATE_QPOS) | int(mujoco.mjtState.mjSTATE_QVEL)  # qpos then qvel


def asset_path(file_name: str) -> str:
    """Absolute path of an MJCF file shipped in ``gae_envs/assets`` (Gymnasium looks in its own folder otherwise)."""
    return os.path.join(ASSETS_DIR, file_name)


class GaeLocomotionEnv(MujocoEnv, EzPickle):
    """Base class of ``GaeHumanoid`` and ``GaeTARS``; not registered itself.

    A robot (a subclass) sets ``root_body``, ``model_file`` and ``defaults`` (the keyword arguments
    whose defaults are its own; None below: the robot's); its MJCF declares the sensors
    :class:`gae_envs.terms.SensorLayout` reads. Every argument is passed to ``EzPickle`` by keyword (``pickle`` and
    ``copy.deepcopy`` rebuild the env from them). The observation is the full MuJoCo state
    ``concatenate([qpos, qvel])``, as in the paper's state dimensions.

    :param xml_file: absolute path of the MJCF model
    :param frame_skip: MuJoCo steps per environment step (>= 1); the control step is ``timestep * frame_skip``
    :param forward_reward_weight: weight of the centre-of-mass x velocity (m/s), >= 0
    :param ctrl_cost_weight: weight of the squared joint torques ``‖τ‖²`` (N² m²), >= 0
    :param impact_cost_weight: weight of the squared foot impact force ``e²`` (N²), >= 0
    :param alive_reward: constant reward for every step whose resulting state is not terminal, >= 0
    :param fall_threshold: the episode terminates when the root's height falls below this (m), >= 0
    :param terminate_when_fallen: whether falling terminates the episode (default True)
    :param reset_noise_scale: half-width of the uniform reset noise around the reference state, >= 0 (default 0.02)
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

    #: the robot's model, in ``gae_envs/assets`` (the default of ``xml_file``)
    model_file: ClassVar[str] = ""
    #: the robot's own defaults of the keyword arguments (``ctrl_cost_weight``, ``fall_threshold``, ...): a subclass's
    #: ``__init__`` is this one with these defaults in its signature (see :meth:`__init_subclass__`)
    defaults: ClassVar[dict[str, Any]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Give a robot its ``__init__``: :class:`GaeLocomotionEnv`'s, whose signature shows the robot's defaults
        (``xml_file`` from ``model_file``, the rest from ``defaults``) and which fills them in."""
        super().__init_subclass__(**kwargs)
        signature = inspect.signature(GaeLocomotionEnv.__init__)
        defaults = {"xml_file": asset_path(cls.model_file), **cls.defaults}
        unknown = set(defaults) - set(signature.parameters)
        if unknown:
            raise TypeError(f"{cls.__name__}.defaults names no keyword argument of GaeLocomotionEnv: {sorted(unknown)}")
        parameters = []
        for parameter in signature.parameters.values():
            if parameter.name in defaults:  # the robot's default: the annotation without the base's "| None"
                annotation = str(parameter.annotation).replace(" | None", "")
                parameter = parameter.replace(default=defaults[parameter.name], annotation=annotation)
            parameters.append(parameter)
        robot = signature.replace(parameters=parameters)

        def __init__(self: GaeLocomotionEnv, *args: Any, **keywords: Any) -> None:
            bound = robot.bind(self, *args, **keywords)
            bound.apply_defaults()
            GaeLocomotionEnv.__init__(*bound.args, **bound.kwargs)

        __init__.__doc__ = f"``{cls.__name__}``: the keyword arguments of the env card (Arguments)."
        __init__.__qualname__ = f"{cls.__qualname__}.__init__"
        setattr(__init__, "__signature__", robot)  # noqa: B010 (functions have no declared __signature__)
        setattr(cls, "__init__", __init__)  # noqa: B010 (mypy: a method cannot be assigned)

    def __init__(
        self,
        xml_file: str | None = None,
        frame_skip: int = 2,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float | None = None,
        impact_cost_weight: float = 1e-5,
        alive_reward: float | None = None,
        fall_threshold: float | None = None,
        terminate_when_fallen: bool = True,
        reset_noise_scale: float = 0.02,
        exclude_current_positions_from_observation: bool = False,
        camera_name: str | None = "track",
        **kwargs: Any,
    ) -> None:
        keywords: dict[str, Any] = dict(
            frame_skip=frame_skip,
            forward_reward_weight=forward_reward_weight,
            ctrl_cost_weight=ctrl_cost_weight,
            impact_cost_weight=impact_cost_weight,
            alive_reward=alive_reward,
            fall_threshold=fall_threshold,
            terminate_when_fallen=terminate_when_fallen,
            reset_noise_scale=reset_noise_scale,
            exclude_current_positions_from_observation=exclude_current_positions_from_observation,
        )
        if xml_file is None:
            xml_file = asset_path(self.model_file)
        EzPickle.__init__(self, xml_file=xml_file, camera_name=camera_name, **keywords, **kwargs)
        #: the reward coefficients and the fall criterion (validated: ``ValueError`` naming a bad keyword)
        self.coefs = validate_env_kwargs(**keywords)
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
        #: the step: a batch of one world, stepped by ``mujoco.rollout`` on this env's own ``MjData``
        self._worlds = Worlds(self.model, 1, frame_skip, self.layout, data=[self.data])
        self._action = self._worlds.action[0]
        self._action_shape = (self.model.nu,)
        self._info = np.zeros((len(FLOAT_INFO_KEYS), 1))
        self._unstable = np.zeros(1, dtype=bool)
        self._counters = self.data.warning.number[INSTABILITY_WARNINGS]
        self._last_finite_state = self._worlds.finite_state[0]  # [qpos, qvel], not the caller's
        mujoco.mj_getState(self.model, self.data, self._last_finite_state, _QPOS_QVEL)
        self._observation = self._last_finite_state[self.observation_start :]
        self._episode_steps = 0  # steps since the last reset (named in a MuJoCo error)
        self._seen = 0  # MuJoCo's instability count at the end of the last step or reset
        self._mark_counters()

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
        worlds = self._worlds
        self._action[:] = action
        self._episode_steps += 1
        # an instability raised since the last step or reset (e.g. by set_state's mj_forward, after which MuJoCo
        # has already auto-reset) flags this step: the rollout clears the counters when it starts the world
        pending = self._count() > self._seen
        mujoco.mj_getState(model, data, worlds.state[0], _FULLPHYSICS)
        worlds.controls()
        try:
            worlds.rollout(1)
        except mujoco.FatalError as error:
            raise self.mujoco_error(error) from error
        self._mark_counters()
        worlds.warned[0] = pending or self._seen > 0
        worlds.finish(self.coefs, 0, self._info, self._unstable)
        info: dict[str, Any] = dict(zip(FLOAT_INFO_KEYS, self._info[:, 0].tolist(), strict=True))
        info["unstable"] = bool(self._unstable[0])
        if self.render_mode == "human":
            self.render()
        # the observation is a copy (the caller may modify it); truncation is left to gym.make's TimeLimit
        return self._observation.copy(), worlds.rewards[0], bool(worlds.terminations[0]), False, info

    def mujoco_error(self, error: mujoco.FatalError) -> mujoco.FatalError:
        """MuJoCo's ``error`` in this env's step, as ``mujoco.FatalError`` naming the env, its model file and the step."""
        name = self.spec.id if self.spec is not None else type(self).__name__
        where = f"{name} ({type(self).__name__} on {self.fullpath}), step {self._episode_steps} of the episode"
        return mujoco.FatalError(f"{where}: MuJoCo error: {error}")

    def _count(self) -> int:
        """MuJoCo's bad-qpos, bad-qvel and bad-qacc warning counts now, summed."""
        return sum(self._counters.tolist())

    def _mark_counters(self) -> None:
        """Remember MuJoCo's instability count now: a later rise means the world went unstable."""
        self._seen = self._count()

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
        new._mark_counters()  # the copy's own (fresh) MuJoCo counters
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
        self._mark_counters()
        self._episode_steps = 0
        return self._last_finite_state[self.observation_start :].copy()

    def _get_reset_info(self) -> dict[str, Any]:
        return {"x_position": float(self.data.qpos[0]), "root_height": self.root_height}
