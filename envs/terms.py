"""Everything above the physics of one step of the GAE robots, batch-first and in plain numpy (paper §6.2).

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
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Coefficients",
    "SensorLayout",
    "StepTerms",
    "compute_step",
    "sample_reset_state",
    "validate_env_kwargs",
]

#: the keyword arguments that must be finite and >= 0 (a negative weight would reward torques or impacts)
_NON_NEGATIVE = (
    "forward_reward_weight",
    "ctrl_cost_weight",
    "impact_cost_weight",
    "alive_reward",
    "fall_threshold",
    "reset_noise_scale",
)


def validate_env_kwargs(
    *,
    frame_skip: Any,
    forward_reward_weight: Any,
    ctrl_cost_weight: Any,
    impact_cost_weight: Any,
    alive_reward: Any,
    fall_threshold: Any,
    reset_noise_scale: Any,
    terminate_when_fallen: Any,
) -> None:
    """Refuse what a robot cannot mean: ``ValueError`` naming the argument and the allowed range.

    :param frame_skip: an integer >= 1
    :param forward_reward_weight: finite, >= 0
    :param ctrl_cost_weight: finite, >= 0
    :param impact_cost_weight: finite, >= 0
    :param alive_reward: finite, >= 0
    :param fall_threshold: finite, >= 0 (m)
    :param reset_noise_scale: finite, >= 0
    :param terminate_when_fallen: a bool
    """
    if isinstance(frame_skip, bool) or not isinstance(frame_skip, int | np.integer) or frame_skip < 1:
        raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
    values = dict(
        forward_reward_weight=forward_reward_weight,
        ctrl_cost_weight=ctrl_cost_weight,
        impact_cost_weight=impact_cost_weight,
        alive_reward=alive_reward,
        fall_threshold=fall_threshold,
        reset_noise_scale=reset_noise_scale,
    )
    for name in _NON_NEGATIVE:
        value = values[name]
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not math.isfinite(float(value)) or float(value) < 0.0:
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if not isinstance(terminate_when_fallen, bool | np.bool_):
        raise ValueError(f"terminate_when_fallen must be a bool, got {terminate_when_fallen!r}")


@dataclass(frozen=True)
class Coefficients:
    """The reward coefficients and the fall criterion (the robots' ``gym.make`` keywords of the same names)."""

    forward_reward_weight: float
    ctrl_cost_weight: float
    impact_cost_weight: float
    alive_reward: float
    fall_threshold: float
    terminate_when_fallen: bool = True


@dataclass(frozen=True, eq=False)
class SensorLayout:
    """Where :func:`compute_step` finds its quantities in ``sensordata``, and the model constants it needs.

    The addresses are folded into two matrices so that a step's reductions are a few array operations
    whatever the batch size: ``sensordata @ pick`` gives per substep the columns (v_x, F_x, F_y, F_z, τ_1 … τ_nu),
    F the sum over the feet/blocks of their net contact forces; ``(those columns 1:)² @ fold`` gives (‖τ‖², ‖F‖²).

    :param com_vel_x: address of the centre-of-mass x velocity (``com_vel`` sensor)
    :param impact: addresses of the net contact force of each foot/block, shape (groups, 3)
    :param torque: addresses of the joint torques, shape (nu,)
    :param weight: the robot's weight m·g (N), the static load of the feet
    :param max_torque_sq: ``Σ gear²``, the largest ‖τ‖² an action in [-1, 1] can apply (charged for a non-finite action)
    :param pick: (nsensordata, 4 + nu), 0/1 entries
    :param fold: (3 + nu, 2), 0/1 entries
    """

    com_vel_x: int
    impact: NDArray[np.intp]
    torque: NDArray[np.intp]
    weight: float
    max_torque_sq: float
    pick: NDArray[np.float64]
    fold: NDArray[np.float64]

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
        com_vel_x = address("com_vel")
        impact = np.array([[address(name) + i for i in range(3)] for name in impact_names], dtype=np.intp)
        torque = np.array([address(name) for name in torque_names], dtype=np.intp)
        nu = len(torque)
        pick = np.zeros((model.nsensordata, 4 + nu))
        pick[com_vel_x, 0] = 1.0
        for group in impact:
            pick[group, [1, 2, 3]] = 1.0
        pick[torque, 4 + np.arange(nu)] = 1.0
        fold = np.zeros((3 + nu, 2))
        fold[3:, 0] = 1.0
        fold[:3, 1] = 1.0
        root = model.body(root_body).id
        return cls(
            com_vel_x=com_vel_x,
            impact=impact,
            torque=torque,
            weight=float(model.body_subtreemass[root] * -model.opt.gravity[2]),
            max_torque_sq=float(np.sum(model.actuator_gear[:, 0] ** 2)),
            pick=pick,
            fold=fold,
        )


class StepTerms:
    """Preallocated outputs of :func:`compute_step` for a batch of ``batch_size`` worlds (arrays of shape (B,)).

    ``reward`` is the exact float sum ``reward_forward + reward_ctrl + reward_impact + reward_alive`` (left
    to right); ``x_velocity`` the mean centre-of-mass x velocity (m/s). The work arrays are allocated on the
    first call.
    """

    def __init__(self, batch_size: int) -> None:
        shape = (batch_size,)
        self._terms = np.zeros((batch_size, 4))  # forward, ctrl, impact, alive: summed in this order
        self.reward = np.zeros(shape)
        self.reward_forward = self._terms[:, 0]
        self.reward_ctrl = self._terms[:, 1]
        self.reward_impact = self._terms[:, 2]
        self.reward_alive = self._terms[:, 3]
        self.x_velocity = np.zeros(shape)
        self.terminated = np.zeros(shape, dtype=bool)
        self.unstable = np.zeros(shape, dtype=bool)
        self._finite = np.zeros(shape, dtype=bool)
        self._scratch = np.zeros(shape)
        self._sums = np.zeros((batch_size, 3))  # per world: Σ_k v_x, Σ_k ‖τ‖², Σ_k e²
        self._picked: NDArray[np.float64] | None = None
        self._coefs: Coefficients | None = None

    def _allocate(self, substeps: int, layout: SensorLayout) -> None:
        batch_size = self.reward.shape[0]
        self._picked = np.zeros((batch_size, substeps, layout.pick.shape[1]))
        self._squares = np.zeros((batch_size, substeps, layout.pick.shape[1] - 1))
        self._folded = np.zeros((batch_size, substeps, 3))  # v_x, ‖τ‖², e² per substep
        self._coefs = None  # the per-step weights depend on the substeps too

    def _set_coefficients(self, coefs: Coefficients, substeps: int) -> None:
        # Σ_k over the substeps -> the three weighted means: forward, ctrl, impact
        self._per_step = np.array([coefs.forward_reward_weight, -coefs.ctrl_cost_weight, -coefs.impact_cost_weight])
        self._per_step /= substeps
        self._coefs = coefs


def compute_step(
    coefs: Coefficients,
    layout: SensorLayout,
    sensordata: NDArray[np.float64],
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    action: NDArray[np.float64],
    unstable: NDArray[np.bool_],
    out: StepTerms,
) -> StepTerms:
    """The four reward terms, the forward velocity and the termination of one step of ``B`` worlds.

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

    A world is unstable if ``unstable`` says so or its action or final state has a non-finite entry. Its
    step has zero forward, impact and alive terms, and the largest control cost an action in [-1, 1] can
    have (a NaN action is zeroed by MuJoCo; it must not earn the best control cost), and it is terminal.

    :param coefs: the reward coefficients
    :param layout: the sensor addresses of the robot
    :param sensordata: (B, K, nsensordata)
    :param qpos: (B, nq), the state after the step
    :param qvel: (B, nv)
    :param action: (B, nu), the action as given (before MuJoCo clamps it)
    :param unstable: (B,), what the caller knows: MuJoCo reset the world during the step
    :param out: the preallocated outputs, filled in place
    :return: ``out``
    """
    substeps = sensordata.shape[1]
    if out._picked is None or out._picked.shape[1] != substeps:
        out._allocate(substeps, layout)
    if out._coefs is not coefs:
        out._set_coefficients(coefs, substeps)
    sums = _substep_sums(layout, sensordata, out)
    np.multiply(sums, out._per_step, out=out._terms[:, :3])  # forward, ctrl, impact
    np.multiply(sums[:, 0], 1.0 / substeps, out=out.x_velocity)

    # unstable: flagged by the caller, or a non-finite action or final state (a NaN anywhere makes the sum NaN)
    np.add.reduce(action, axis=1, out=out._scratch)
    out._scratch += np.add.reduce(qpos, axis=1)
    out._scratch += np.add.reduce(qvel, axis=1)
    np.isfinite(out._scratch, out=out._finite)
    np.logical_or(unstable, ~out._finite, out=out.unstable)

    if coefs.terminate_when_fallen:
        np.less(qpos[:, 2], coefs.fall_threshold, out=out.terminated)
        out.terminated |= out.unstable
    else:
        out.terminated[:] = out.unstable
    np.multiply(~out.terminated, coefs.alive_reward, out=out.reward_alive)

    if out.unstable.any():
        out._terms[out.unstable, :3] = (0.0, -coefs.ctrl_cost_weight * layout.max_torque_sq, 0.0)
        out.x_velocity[out.unstable] = 0.0

    # the exact float sum of the four terms, left to right (tests check it with ==)
    np.add.reduce(out._terms, axis=1, out=out.reward)
    return out


def _substep_sums(layout: SensorLayout, sensordata: NDArray[np.float64], out: StepTerms) -> NDArray[np.float64]:
    """Per world, the sums over the substeps of v_x, ‖τ‖² and e² = max(0, ‖F‖ − m g)², in ``out``'s buffers."""
    picked, squares, folded, sums = out._picked, out._squares, out._folded, out._sums
    assert picked is not None
    # per substep: v_x, F (3), τ (nu) -> v_x, ‖τ‖², e²
    np.matmul(sensordata, layout.pick, out=picked)
    np.square(picked[:, :, 1:], out=squares)
    np.matmul(squares, layout.fold, out=folded[:, :, 1:])  # ‖τ‖², ‖F‖²
    force = folded[:, :, 2]
    np.sqrt(force, out=force)
    force -= layout.weight
    np.maximum(force, 0.0, out=force)
    np.square(force, out=force)
    folded[:, :, 0] = picked[:, :, 0]
    np.add.reduce(folded, axis=1, out=sums)
    return sums


def sample_reset_state(
    model: mujoco.MjModel,
    scratch: mujoco.MjData,
    np_random: np.random.Generator,
    scale: float,
    floor_geom: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A start state: uniform noise of half-width ``scale`` around the reference ``qpos0``, resting on the floor.

    Draws, in this order from ``np_random``: the root's x-y offset (2), a rotation vector of the root (3),
    the hinge angles (nq − 7) and every velocity (nv). The root height is then set so that the lowest
    colliding geom of the robot touches the floor (signed distance 0): no start has a foot or block inside
    the floor (which would start the episode with a large contact force) or dropping onto it.

    :param model: the robot's model
    :param scratch: an ``MjData`` of ``model`` whose state this overwrites (kinematics only)
    :param np_random: the environment's generator
    :param scale: half-width of the noise
    :param floor_geom: id of the floor geom
    :return: ``(qpos, qvel)``
    """
    qpos = model.qpos0.copy()
    qpos[:2] += np_random.uniform(-scale, scale, size=2)
    rotvec = np_random.uniform(-scale, scale, size=3)
    angle = float(np.linalg.norm(rotvec))
    if angle > 0.0:
        rotation = np.zeros(4)
        mujoco.mju_axisAngle2Quat(rotation, rotvec / angle, angle)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, qpos[3:7].copy(), rotation)
        qpos[3:7] = quat
    qpos[7:] += np_random.uniform(-scale, scale, size=model.nq - 7)
    qvel = np_random.uniform(-scale, scale, size=model.nv)

    scratch.qpos[:] = qpos
    mujoco.mj_kinematics(model, scratch)
    body_geoms = np.flatnonzero((model.geom_bodyid > 0) & ((model.geom_contype | model.geom_conaffinity) > 0))
    gap = min(mujoco.mj_geomDistance(model, scratch, floor_geom, int(g), 10.0, None) for g in body_geoms)
    qpos[2] -= gap
    return qpos, qvel
