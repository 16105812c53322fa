"""Everything above the physics of one step of the GAE robots, batch-first: numpy buffers, one compiled loop (§6.2).

One path for the single environment (``B = 1``) and the batched one (``B`` worlds stepped by
:func:`mujoco.rollout`): a step is a function of exactly

- ``sensordata[B, K, S]``: MuJoCo's ``data.sensordata`` after each of the ``K = frame_skip`` ``mj_step``
  calls of the step. ``mj_step`` evaluates the sensors in its ``mj_forward`` *before* integrating, so
  row ``k`` holds the quantities of substep ``k``: the contact forces it integrates, the centre-of-mass
  velocity at its start and the torques it applies;
- ``qpos[B, nq]``, ``qvel[B, nv]``: the state after the last substep;
- ``action[B, nu]`` and ``unstable[B]`` (what only the caller can know: MuJoCo auto-reset the state, or
  a warning was raised).

The sensors are declared in the MJCF files, by name (see :class:`SensorLayout`):

``com_vel``
    ``subtreelinvel`` of the root body: the centre-of-mass velocity of the robot (3).
``impact_<group>``
    one ``contact`` sensor per foot (TARS: per block), ``geom1="floor"``, ``data="force"``,
    ``reduce="netforce"``: the net contact force of the floor on that foot, world frame (3 each).
``torque_<joint>``
    one ``jointactuatorfrc`` per actuated hinge, in actuator order: the joint torque τ (N m).

:func:`validate_env_kwargs` is the one check of the keyword arguments both paths accept, and
:func:`sample_reset_state` the one reset distribution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import mujoco
import numba
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RewardCoefficients",
    "SensorLayout",
    "StepTerms",
    "colliding_body_geoms",
    "compute_step",
    "sample_reset_state",
    "validate_env_kwargs",
]


def _check_non_negative(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if not math.isfinite(float(value)) or float(value) < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def _check_bool(name: str, value: Any) -> None:
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be a bool, got {value!r}")


@dataclass(frozen=True)
class RewardCoefficients:
    """The reward coefficients and the fall criterion: the robots' ``gym.make`` keywords of the same names.

    The one list of them: the envs take each as a keyword argument, the single env and the batch step with the
    env's ``coefs``, and :func:`compute_step` reads them. Built from keyword arguments, it refuses what a robot
    cannot mean (``ValueError`` naming the parameter and its range) and stores plain ``float``/``bool`` values.

    :param forward_reward_weight: weight of the centre-of-mass x velocity (m/s), finite, >= 0
    :param ctrl_cost_weight: weight of the squared joint torques ``‖τ‖²`` (N² m²), finite, >= 0
    :param impact_cost_weight: weight of the squared foot impact force ``e²`` (N²), finite, >= 0
    :param alive_reward: constant reward for every step whose resulting state is not terminal, finite, >= 0
    :param fall_threshold: the episode terminates when the root's height falls below this (m), finite, >= 0
    :param terminate_when_fallen: whether falling terminates the episode (a bool)
    """

    forward_reward_weight: float
    ctrl_cost_weight: float
    impact_cost_weight: float
    alive_reward: float
    fall_threshold: float
    terminate_when_fallen: bool = True

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if field.type == "bool":
                _check_bool(field.name, value)
                object.__setattr__(self, field.name, bool(value))
            else:
                _check_non_negative(field.name, value)
                object.__setattr__(self, field.name, float(value))


def validate_env_kwargs(
    *,
    frame_skip: Any,
    reset_noise_scale: Any,
    exclude_current_positions_from_observation: Any = False,
    **coefficients: Any,
) -> RewardCoefficients:
    """Refuse what a robot cannot mean: ``ValueError`` naming the argument and the allowed range.

    :param frame_skip: an integer >= 1
    :param reset_noise_scale: finite, >= 0
    :param exclude_current_positions_from_observation: a bool
    :param coefficients: the fields of :class:`RewardCoefficients`, checked by it
    :return: the coefficients
    """
    if isinstance(frame_skip, bool) or not isinstance(frame_skip, int | np.integer) or frame_skip < 1:
        raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
    _check_non_negative("reset_noise_scale", reset_noise_scale)
    _check_bool("exclude_current_positions_from_observation", exclude_current_positions_from_observation)
    return RewardCoefficients(**coefficients)


@dataclass(frozen=True, eq=False)
class SensorLayout:
    """Where :func:`compute_step` finds its quantities in ``sensordata``, and the model constants it needs.

    :param com_vel_x: address of the centre-of-mass x velocity (``com_vel`` sensor)
    :param impact: addresses of the net contact force of each foot/block, shape (groups, 3)
    :param torque: addresses of the joint torques, shape (nu,)
    :param weight: the robot's weight m·g (N), the static load of the feet
    :param max_torque_sq: ``Σ gear²``, the largest ‖τ‖² an action in [-1, 1] can apply (charged for a non-finite action)
    :param nsensordata: length of ``sensordata``
    :param nu: number of actuators
    :param nq: length of ``qpos``
    :param nv: length of ``qvel``
    """

    com_vel_x: int
    impact: NDArray[np.intp]
    torque: NDArray[np.intp]
    weight: float
    max_torque_sq: float
    nsensordata: int
    nu: int
    nq: int
    nv: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel, root_body: str) -> SensorLayout:
        """Read the sensor addresses by name from a robot's compiled model."""

        def address(name: str) -> int:
            return int(model.sensor_adr[model.sensor(name).id])

        sensor_names = [model.sensor(i).name for i in range(model.nsensor)]
        impact_names = [name for name in sensor_names if name.startswith("impact_")]
        torque_names = [f"torque_{model.joint(int(j)).name}" for j in model.actuator_trnid[:, 0]]
        if "com_vel" not in sensor_names or not impact_names or any(n not in sensor_names for n in torque_names):
            raise ValueError(
                "the model needs the sensors com_vel (subtreelinvel of the root), impact_<group> (contact, "
                f"netforce) and torque_<joint> (jointactuatorfrc) for every actuator; it has {sensor_names}"
            )
        root = model.body(root_body).id
        return cls(
            com_vel_x=address("com_vel"),
            impact=np.array([[address(name) + i for i in range(3)] for name in impact_names], dtype=np.intp),
            torque=np.array([address(name) for name in torque_names], dtype=np.intp),
            weight=float(model.body_subtreemass[root] * -model.opt.gravity[2]),
            max_torque_sq=float(np.sum(model.actuator_gear[:, 0] ** 2)),
            nsensordata=int(model.nsensordata),
            nu=int(model.nu),
            nq=int(model.nq),
            nv=int(model.nv),
        )


class StepTerms:
    """The inputs and the outputs of :func:`compute_step` for ``batch_size`` worlds, preallocated once.

    The caller writes a step's inputs in place, into views of one record per world
    ``[sensordata of substep 1 … K, action, qpos, qvel]``:

    - ``sensordata`` (B, K, nsensordata): ``data.sensordata`` after each ``mj_step`` of the step;
    - ``action`` (B, nu): the action as given (before MuJoCo clamps it);
    - ``state`` (B, nq + nv): ``qpos`` then ``qvel`` after the step (``qpos``, ``qvel``: views of it);
    - ``caller_unstable`` (B,): what only the caller can know (MuJoCo reset the world during the step).

    :func:`compute_step` fills the outputs, arrays of shape (B,): ``reward_forward``, ``reward_ctrl``,
    ``reward_impact``, ``reward_alive``, ``x_velocity`` and ``reward`` (the exact float sum of the four terms, left
    to right): the columns of one (B, 6) array, ``outputs``; and ``terminated`` and ``unstable``.

    The step is one compiled loop over the worlds (``_step_kernel``, compiled by Numba), which reads each
    world's record in the same order whatever B: one world alone and the same world in a batch give the same
    bits.

    :param batch_size: B
    :param substeps: K, the ``frame_skip``
    :param layout: the robot's sensor layout
    """

    def __init__(self, batch_size: int, substeps: int, layout: SensorLayout) -> None:
        b, k, s, nu = batch_size, substeps, layout.nsensordata, layout.nu
        self.substeps = k
        self.record = np.zeros((b, k * s + nu + layout.nq + layout.nv))
        self.sensordata = self.record[:, : k * s].reshape(b, k, s)
        self.action = self.record[:, k * s : k * s + nu]
        self.state = self.record[:, k * s + nu :]
        self.qpos = self.state[:, : layout.nq]
        self.qvel = self.state[:, layout.nq :]
        self._inputs = self.record[:, k * s :]  # action, qpos, qvel
        # the flags, one (B, 3) array: what the caller says, and the kernel's verdicts
        self._flags = np.zeros((b, 3), dtype=bool)
        self.caller_unstable = self._flags[:, 0]
        self.unstable = self._flags[:, 1]
        self.terminated = self._flags[:, 2]
        # the model's integers the kernel reads, one array: [com_vel_x address, column of qpos[2] in the inputs,
        # fall switch, number of feet/blocks G, their 3 G force addresses, the nu torque addresses]
        self._integers = np.concatenate(
            [[layout.com_vel_x, nu + 2, 0, len(layout.impact)], np.ravel(layout.impact), layout.torque]
        ).astype(np.intp)
        # [forward, ctrl, impact, alive weights, fall threshold (set by set_coefficients), m g, Σ gear²]
        self._constants = np.zeros(7)
        self._constants[5:] = layout.weight, layout.max_torque_sq
        self.outputs = np.zeros((b, 6))  # forward, ctrl, impact, alive, x_velocity, reward
        self.reward_forward = self.outputs[:, 0]
        self.reward_ctrl = self.outputs[:, 1]
        self.reward_impact = self.outputs[:, 2]
        self.reward_alive = self.outputs[:, 3]
        self.x_velocity = self.outputs[:, 4]
        self.reward = self.outputs[:, 5]
        self._coefs: RewardCoefficients | None = None
        #: what the compiled terms read and write besides the sensors: ``(inputs, flags, integers, constants, outputs)``
        self.arrays = (self._inputs, self._flags, self._integers, self._constants, self.outputs)

    def set_coefficients(self, coefs: RewardCoefficients) -> None:
        """The reward coefficients and the fall criterion the kernel reads."""
        self._constants[:5] = (
            coefs.forward_reward_weight,
            coefs.ctrl_cost_weight,
            coefs.impact_cost_weight,
            coefs.alive_reward,
            coefs.fall_threshold,
        )
        self._integers[2] = int(coefs.terminate_when_fallen)
        self._coefs = coefs


@numba.njit(cache=True, nogil=True)
def _world_terms(b: int, sensordata: NDArray[np.float64], arrays: Any) -> None:  # pragma: no cover - compiled
    """The terms of world ``b``: one pass over its record, in plain float arithmetic (IEEE, no fastmath).

    ``arrays`` is :attr:`StepTerms.arrays`, ``(inputs, flags, integers, constants, outputs)``; ``sensordata`` the
    (B, K, nsensordata) sensor record. Its results are tested through :func:`compute_step`.

    The one implementation of the formulas: :func:`_step_kernel` calls it for every world, and the step of the
    envs (``gae_envs.worlds._finish_step``, the single env's one world and the batch's) for each of theirs.
    """
    inputs, flags, integers, constants, outputs = arrays
    n_sub = sensordata.shape[1]
    com_vel_x, height_column, fall_terminates, n_groups = integers[0], integers[1], integers[2] != 0, integers[3]
    first_torque = 4 + 3 * n_groups
    w_forward, w_ctrl, w_impact, alive_reward = constants[0], constants[1], constants[2], constants[3]
    fall_threshold, weight, max_torque_sq = constants[4], constants[5], constants[6]
    velocity = 0.0
    torque_sq = 0.0
    excess_sq = 0.0
    for k in range(n_sub):
        row = sensordata[b, k]
        velocity += row[com_vel_x]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for g in range(4, first_torque, 3):  # the net force on all the feet (blocks)
            fx += row[integers[g]]
            fy += row[integers[g + 1]]
            fz += row[integers[g + 2]]
        excess = math.sqrt(fx * fx + fy * fy + fz * fz) - weight
        if excess > 0.0:
            excess_sq += excess * excess
        for j in range(first_torque, integers.shape[0]):
            tau = row[integers[j]]
            torque_sq += tau * tau
    total = 0.0  # a NaN or inf in the action or the final state makes the sum non-finite
    for j in range(inputs.shape[1]):
        total += inputs[b, j]
    bad = flags[b, 0] or not math.isfinite(total)
    done = bad or (fall_terminates and inputs[b, height_column] < fall_threshold)
    flags[b, 1] = bad
    flags[b, 2] = done
    out = outputs[b]
    if bad:
        out[0] = 0.0
        out[1] = -w_ctrl * max_torque_sq
        out[2] = 0.0
        out[3] = 0.0
        out[4] = 0.0
    else:
        x_velocity = velocity / n_sub
        out[0] = w_forward * x_velocity
        out[1] = -w_ctrl * (torque_sq / n_sub)
        out[2] = -w_impact * (excess_sq / n_sub)
        out[3] = 0.0 if done else alive_reward
        out[4] = x_velocity
    out[5] = out[0] + out[1] + out[2] + out[3]  # the exact float sum, left to right (tests check it with ==)


@numba.njit(cache=True, nogil=True)
def _step_kernel(sensordata: NDArray[np.float64], arrays: Any) -> None:  # pragma: no cover - compiled
    """:func:`compute_step` for every world, in order (tested through it)."""
    for b in range(sensordata.shape[0]):
        _world_terms(b, sensordata, arrays)


def compute_step(coefs: RewardCoefficients, step: StepTerms) -> StepTerms:
    """The four reward terms, the forward velocity and the termination of one step of ``B`` worlds.

    Reads the inputs the caller wrote into ``step`` (see :class:`StepTerms`) and fills its outputs:

    - ``x_velocity``: the centre-of-mass x velocity averaged over the ``K`` substeps (m/s);
    - ``reward_forward = forward_reward_weight · x_velocity``;
    - ``reward_ctrl = −ctrl_cost_weight · ‖τ‖²``, τ the joint torques, ‖τ‖² averaged over the substeps;
    - ``reward_impact = −impact_cost_weight · e²``, with ``e = max(0, ‖Σ_feet f‖ − m g)`` the net contact force
      of the floor on the feet in excess of the robot's weight, e² averaged over the substeps. By Newton's
      second law, when only the feet touch, ``Σ f − m g`` is the robot's mass times the acceleration of its
      centre of mass: e is zero in any supported pose (standing, single support, weight shifting) and
      large when the ground stops a falling body (a landing, a hop);
    - ``reward_alive = alive_reward`` unless the step is terminal;
    - terminal: unstable, or ``qpos[:, 2] < fall_threshold`` with ``terminate_when_fallen``.

    A world is unstable if ``caller_unstable`` says so or its action or final state has a non-finite entry. Its
    step has zero forward, impact and alive terms, and the largest control cost an action in [-1, 1] can
    have (a NaN action is zeroed by MuJoCo; it must not earn the best control cost), and it is terminal.

    The arithmetic is one compiled loop (``_step_kernel``): a single call whatever B, about 1 µs for one
    world, where the same terms as numpy calls cost 10–13 µs (``docs/envs.md``, "Step cost").

    :param coefs: the reward coefficients
    :param step: the inputs, written by the caller; the outputs are filled in place
    :return: ``step``
    """
    if step._coefs is not coefs:
        step.set_coefficients(coefs)
    _step_kernel(step.sensordata, step.arrays)
    return step


def sample_reset_state(
    model: mujoco.MjModel,
    scratch: mujoco.MjData,
    np_random: np.random.Generator,
    scale: float,
    floor_geom: int,
    body_geoms: NDArray[np.intp] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A start state: uniform noise of half-width ``scale`` around the reference ``qpos0``, resting on the floor.

    Draws, in this order from ``np_random``: the root's x-y offset (2), a rotation vector of the root (3),
    the hinge angles (nq − 7) and every velocity (nv), in one call (the same numbers as one call each). The
    root height is then set so that the lowest colliding geom of the robot touches the floor (signed
    distance 0): no start has a foot or block inside the floor (which would start the episode with a large
    contact force) or dropping onto it.

    :param model: the robot's model
    :param scratch: an ``MjData`` of ``model`` whose state this overwrites (kinematics only)
    :param np_random: the environment's generator
    :param scale: half-width of the noise
    :param floor_geom: id of the floor geom
    :param body_geoms: the robot's colliding geoms (:func:`colliding_body_geoms`; computed when None)
    :return: ``(qpos, qvel)``
    """
    nq = model.nq
    noise = np_random.uniform(-scale, scale, size=2 + 3 + (nq - 7) + model.nv)
    qpos = model.qpos0.copy()
    qpos[:2] += noise[:2]
    rotvec = noise[2:5]
    angle = float(np.sqrt(rotvec @ rotvec))
    if angle > 0.0:
        rotation = np.empty(4)
        mujoco.mju_axisAngle2Quat(rotation, rotvec / angle, angle)
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, qpos[3:7].copy(), rotation)
        qpos[3:7] = quat
    qpos[7:] += noise[5 : nq - 2]
    qvel = noise[nq - 2 :].copy()

    scratch.qpos[:] = qpos
    mujoco.mj_kinematics(model, scratch)
    if body_geoms is None:
        body_geoms = colliding_body_geoms(model)
    gap = min([mujoco.mj_geomDistance(model, scratch, floor_geom, g, 10.0, None) for g in body_geoms.tolist()])
    qpos[2] -= gap
    return qpos, qvel


def colliding_body_geoms(model: mujoco.MjModel) -> NDArray[np.intp]:
    """The geoms of the robot's bodies (not the world's) that collide: the ones a start rests on the floor with."""
    return np.flatnonzero((model.geom_bodyid > 0) & ((model.geom_contype | model.geom_conaffinity) > 0))
