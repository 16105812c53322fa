"""The one physics path of the GAE robots: ``N`` worlds stepped by one :mod:`mujoco.rollout` call, then finished.

A step of ``N`` worlds (the batched env :class:`gae_envs.vector.GaeVectorEnv`, or the single env
:class:`gae_envs.base.GaeLocomotionEnv` as a batch of one) is

1. the controls of every substep of every world (``_controls``, compiled by Numba);
2. one ``mujoco.rollout`` call (:meth:`Worlds.rollout`), which runs the ``frame_skip`` ``mj_step`` calls of every
   world and records the state and the sensors after each substep (the batch's helper process steps its half of
   the rows with the same call, :mod:`gae_envs.helper`);
3. everything after the physics, world by world, in one compiled loop (``_finish_step``, :meth:`Worlds.finish`):
   whether MuJoCo reset the world during the step, the reward terms (``gae_envs.terms._world_terms``),
   termination, the last finite state, truncation and the step's info values.

So a world gives the same bits alone and in a batch (``tests/test_vector_env.py``). The single env hands the
rollout its own ``MjData``, which is left as ``frame_skip`` calls of ``mj_step`` leave it (rendering, ``data.qpos``).
"""

from __future__ import annotations

from typing import Any

import mujoco
import mujoco.rollout
import numba
import numpy as np
from numpy.typing import NDArray

from .terms import RewardCoefficients, SensorLayout, StepTerms, _world_terms

__all__ = ["FLOAT_INFO_KEYS", "INFO_KEYS", "INSTABILITY_WARNINGS", "Worlds"]

# MuJoCo's own instability reports: a NaN, inf or huge (> mjMAXVAL) value in qpos, qvel or qacc.
# MuJoCo resets mjData to the model's default pose when it raises one (auto-reset), so the state
# stays finite, but the episode is over.
_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
#: the three counters, consecutive in mjtWarning: one slice of ``data.warning.number``
INSTABILITY_WARNINGS = slice(_BADQPOS, _BADQACC + 1)
_FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CTRL = mujoco.mjtState.mjSTATE_CTRL.value
#: the info keys a step reports for every world, in the single environment's order
INFO_KEYS = (
    "reward_forward",
    "reward_ctrl",
    "reward_impact",
    "reward_alive",
    "cost",
    "x_velocity",
    "x_position",
    "root_height",
    "unstable",
)
#: the float keys of a step's info: the rows of the (8, N) block :meth:`Worlds.finish` fills
FLOAT_INFO_KEYS = INFO_KEYS[:-1]


@numba.njit(cache=True, nogil=True)
def _controls(action: NDArray[np.float64], control: NDArray[np.float64], max_value: float) -> None:  # pragma: no cover
    """Every substep's control of every world: its action, or zeros for a row with an entry that is not finite or
    beyond ``mjMAXVAL`` (compiled by Numba; tested through the step).

    ``mj_step`` zeroes the whole ``ctrl`` of a single ``MjData`` with such an entry (warning BADCTRL); the rollout
    would instead stop that world at its first warning. The terms flag the non-finite action themselves.
    """
    n_worlds, n_sub, nu = control.shape
    for b in range(n_worlds):
        good = True
        for j in range(nu):
            if not abs(action[b, j]) <= max_value:  # False for NaN
                good = False
        for k in range(n_sub):
            for j in range(nu):
                control[b, k, j] = action[b, j] if good else 0.0


@numba.njit(cache=True, nogil=True)
def _finish_step(
    record: Any, terms: Any, results: Any, max_episode_steps: int, control_dt: float, half_timestep: float
) -> None:  # pragma: no cover - compiled; its results are tested through the step
    """Everything a step does after the rollout, world by world, in one compiled loop.

    ``record`` is ``(state_out, sensordata, state, finite_state, elapsed, warned)`` (:class:`Worlds`), ``terms``
    :attr:`gae_envs.terms.StepTerms.arrays`, ``results`` ``(rewards, terminations, truncations, info, unstable)``.
    For world ``b``: its final ``[qpos, qvel]`` into the terms' record (the terms read the rollout's sensor
    readings where the rollout wrote them); whether MuJoCo reset (or stopped) it during the step: ``warned[b]``
    (its warning counters, read by the caller), or its time is not the start time plus ``control_dt`` (an
    automatic reset sets it to 0, and a warning stops the world's rollout); the terms
    (``gae_envs.terms._world_terms``); the new state, the last finite ``[qpos, qvel]``, the episode step count,
    the reward, the termination and the truncation (``max_episode_steps`` < 1: none); and the step's info values,
    the rows of ``info`` in the order of ``FLOAT_INFO_KEYS``, and ``info_unstable``.
    """
    state_out, rollout_sensordata, state, finite_state, elapsed, warned = record
    rewards, terminations, truncations, info, info_unstable = results
    inputs, flags = terms[0], terms[1]
    outputs = terms[4]
    n_worlds, n_sub, n_state = state_out.shape
    n_qv = finite_state.shape[1]
    n_action = inputs.shape[1] - n_qv
    for b in range(n_worlds):
        final = state_out[b, n_sub - 1]
        for j in range(n_qv):
            inputs[b, n_action + j] = final[1 + j]
        flags[b, 0] = warned[b] or abs(final[0] - (state[b, 0] + control_dt)) > half_timestep
        _world_terms(b, rollout_sensordata, terms)
        unstable = flags[b, 1]
        for j in range(n_state):
            state[b, j] = final[j]
        if not unstable:
            for j in range(n_qv):
                finite_state[b, j] = final[1 + j]
        elapsed[b] += 1
        reward = outputs[b, 5]
        rewards[b] = reward
        terminations[b] = flags[b, 2]
        truncations[b] = max_episode_steps > 0 and elapsed[b] >= max_episode_steps
        for j in range(4):  # reward_forward, reward_ctrl, reward_impact, reward_alive
            info[j, b] = outputs[b, j]
        info[4, b] = -reward  # cost
        info[5, b] = outputs[b, 4]  # x_velocity
        info[6, b] = finite_state[b, 0]  # x_position
        info[7, b] = finite_state[b, 2]  # root_height
        info_unstable[b] = unstable


class Worlds:
    """The physics of ``num_envs`` worlds of one robot: their arrays and the rollout that steps them.

    The arrays, filled in place (``N = num_envs``, ``K = frame_skip``):

    - ``state`` (N, FULLPHYSICS size): each world's state before the step (``time, qpos, qvel, ...``), then after it;
    - ``control`` (N, K, nu), ``state_out`` (N, K, size), ``sensordata`` (N, K, nsensordata): the rollout's
      controls and its record of each substep;
    - ``finite_state`` (N, nq + nv): each world's last finite ``[qpos, qvel]`` (the observation is a view of it);
    - ``action`` (N, nu): the step's actions (a view of the terms' record), ``warned`` (N,): whether MuJoCo's
      instability counters rose in the step (the caller reads them), ``elapsed`` (N,): the steps of the episode;
    - ``rewards``, ``terminations``, ``truncations`` (N,): the step's results.

    :param model: the robot's model
    :param num_envs: N
    :param frame_skip: K
    :param layout: the robot's sensor layout
    :param nthread: threads of MuJoCo's pool (1: no pool, every world on the calling thread)
    :param data: the ``MjData`` the rollout steps with (one per thread); None: new ones
    :param shared: ``state``, ``control``, ``state_out`` and ``sensordata`` from elsewhere (the helper's shared block)
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        frame_skip: int,
        layout: SensorLayout,
        nthread: int = 1,
        data: list[mujoco.MjData] | None = None,
        shared: dict[str, NDArray[np.float64]] | None = None,
    ) -> None:
        n, k = num_envs, frame_skip
        nstate = mujoco.mj_stateSize(model, _FULLPHYSICS)
        self.model = model
        self.num_envs = n
        self.frame_skip = k
        if shared is None:
            shared = {
                "state": np.zeros((n, nstate)),
                "control": np.zeros((n, k, model.nu)),
                "state_out": np.zeros((n, k, nstate)),
                "sensordata": np.zeros((n, k, model.nsensordata)),
            }
        self.state = shared["state"]
        self.control = shared["control"]
        self.state_out = shared["state_out"]
        self.sensordata = shared["sensordata"]
        self.finite_state = np.zeros((n, model.nq + model.nv))
        self.terms = StepTerms(n, k, layout)
        self.action = self.terms.action
        self.warned = np.zeros(n, dtype=bool)
        self.elapsed = np.zeros(n, dtype=np.int64)
        self.rewards = np.zeros(n)
        self.terminations = np.zeros(n, dtype=bool)
        self.truncations = np.zeros(n, dtype=bool)
        self.control_dt = k * float(model.opt.timestep)  # the time one step advances a stable world
        self.half_timestep = 0.5 * float(model.opt.timestep)
        self.data = data if data is not None else [mujoco.MjData(model) for _ in range(nthread)]
        self._models = [model] * n
        self._record = (self.state_out, self.sensordata, self.state, self.finite_state, self.elapsed, self.warned)
        self._rollout: mujoco.rollout.Rollout | None = mujoco.rollout.Rollout(nthread=nthread if nthread > 1 else 0)

    def controls(self) -> None:
        """Every substep's control from ``action`` (a world with a non-finite entry gets zeros)."""
        _controls(self.action, self.control, mujoco.mjMAXVAL)

    def rollout(self, rows: int, chunk_size: int = 1) -> None:
        """Step worlds ``[0, rows)`` ``frame_skip`` times from ``state`` with ``control`` (``mujoco.FatalError``
        on a MuJoCo error). MuJoCo clears the warning counters of the ``MjData`` it starts a world with."""
        if self._rollout is None:
            raise RuntimeError("the worlds' rollout was closed")
        self._rollout.rollout(
            self._models[:rows],
            self.data,
            self.state[:rows],
            self.control[:rows],
            control_spec=_CTRL,
            skip_checks=True,
            nstep=self.frame_skip,
            state=self.state_out[:rows],
            sensordata=self.sensordata[:rows],
            chunk_size=chunk_size,
        )

    def finish(
        self, coefs: RewardCoefficients, max_episode_steps: int, info: NDArray[np.float64], unstable: NDArray[np.bool_]
    ) -> None:
        """The step after the rollout (``_finish_step``): ``info`` (8, N) gets the rows of :data:`FLOAT_INFO_KEYS`,
        ``unstable`` (N,) ``info["unstable"]``; ``max_episode_steps`` < 1: no truncation."""
        terms = self.terms
        if terms._coefs is not coefs:
            terms.set_coefficients(coefs)
        _finish_step(
            self._record,
            terms.arrays,
            (self.rewards, self.terminations, self.truncations, info, unstable),
            max_episode_steps,
            self.control_dt,
            self.half_timestep,
        )

    def close(self) -> None:
        """Stop MuJoCo's thread pool."""
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None
