"""The single environment's step: its terms as one compiled call, and (opt-in) its MuJoCo calls compiled too.

One step of :class:`gae_envs.base.GaeLocomotionEnv` is ``frame_skip`` calls of ``mj_step`` with a copy of
``data.sensordata`` after each, the state after the last one, MuJoCo's instability counters and the reward terms
(:func:`gae_envs.terms.compute_step`). Made from Python, those are about ten calls through the bindings, and
their cost was most of what the step cost above its physics (``docs/envs.md``, "Step cost").
:class:`Binding` makes them in one compiled call: it calls the C functions of the ``libmujoco`` that the
``mujoco`` package ships (``mj_step``, ``mj_getState``), resolved by name by Numba's linker, on the env's own
``MjModel``/``MjData``, so the physics, the sensors and the state are MuJoCo's own, bit for bit what the Python
calls give (``tests/test_envs.py``). The terms are the same compiled function the batched env runs
(``gae_envs.terms._world_terms``).

The batched env does not use this module: ``mujoco.rollout`` steps its worlds.

By default the single env makes the MuJoCo calls from Python (``mujoco.mj_step``, ...) and then calls
:meth:`Binding.finish`, the compiled rest of the step: MuJoCo's error handler (``mju_error``, e.g. for a model
whose ``<size memory>`` is too small) raises ``mujoco.FatalError`` in the bindings, and the env raises it again
naming itself and the step. Called from :meth:`Binding.step`, the same error cannot unwind through the compiled
code: MuJoCo prints it and ends the process with exit code 1 (no exception, no ``finally``, no checkpoint).
So the whole compiled call is opt-in: set ``COMPILED_STEP = True`` (this module's switch, read at every step)
for a model known not to fail; ``LIBRARY_LOADED`` says whether this process found the library it needs. It
gives the same numbers bit for bit; measured, the step cost 1.15-1.26x its physics compiled against
1.48-1.72x with the calls from Python (``docs/envs.md``, "Step cost").
"""

from __future__ import annotations

import glob
import os
from typing import Any

import llvmlite.binding
import mujoco
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

from .terms import StepTerms, _world_terms

__all__ = ["COMPILED_STEP", "LIBRARY_LOADED", "REPORT", "Binding"]

_QPOS_QVEL = int(mujoco.mjtState.mjSTATE_QPOS) | int(mujoco.mjtState.mjSTATE_QVEL)
_TIME = int(mujoco.mjtState.mjSTATE_TIME)
_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def _find_libmujoco() -> str | None:
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found[0]
    return None  # pragma: no cover (every wheel we install ships it)


def _load() -> bool:
    path = _find_libmujoco()
    if path is None:  # pragma: no cover
        return False
    try:
        llvmlite.binding.load_library_permanently(path)  # the mujoco package has loaded it already: same handle
    except RuntimeError:  # pragma: no cover
        return False
    return True


#: whether MuJoCo's C library was found and loaded (what :meth:`Binding.step` calls)
LIBRARY_LOADED: bool = _load()
#: whether the single env steps through :meth:`Binding.step` (off: the MuJoCo calls from Python, whose errors
#: are Python exceptions; on needs ``LIBRARY_LOADED``, and a MuJoCo error then ends the process)
COMPILED_STEP: bool = False

# the C functions, resolved by symbol name when Numba links (so the compiled code can be cached on disk);
# pointers are passed as integers (the same register on every 64-bit ABI)
_mj_step: Any = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
_mj_getState: Any = types.ExternalFunction("mj_getState", types.void(types.intp, types.intp, types.intp, types.int32))


def _pointer_intrinsic(typingctx, address):  # type: ignore[no-untyped-def]  # pragma: no cover - compile time
    """An integer address as a ``void*`` (for ``numba.carray``)."""

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(address), codegen


_pointer: Any = intrinsic(_pointer_intrinsic)


# the slots of Binding.addresses
_MODEL, _DATA, _CTRL, _SENSORS, _COUNTERS, _SEEN = 0, 1, 2, 3, 4, 5  # MuJoCo's; the count seen (mutable)
_NU, _NSENSOR, _NSUB, _NINPUTS, _NINTEGERS = 6, 7, 8, 9, 10  # sizes
_RECORD, _INPUTS, _FLAGS, _INTEGERS, _CONSTANTS, _OUTPUTS, _CLOCK = 11, 12, 13, 14, 15, 16, 17  # our buffers
_FINITE, _REPORT = 18, 19  # the env's last finite state [qpos, qvel], the report
#: what :meth:`Binding.step` reports, in this order (``report``): ``info``'s values, the reward and the two flags
REPORT = (
    "reward_forward",
    "reward_ctrl",
    "reward_impact",
    "reward_alive",
    "cost",
    "x_velocity",
    "x_position",
    "root_height",
    "reward",
    "unstable",
    "terminated",
)


class Binding:
    """The compiled step of one env: the addresses of its ``MjModel``/``MjData`` and of its step buffers.

    :meth:`step` is one compiled call with a single argument, ``addresses`` (int64): MuJoCo's model, data,
    ``data.ctrl``, ``data.sensordata`` and bad-qpos warning counter; the bad-qpos/qvel/qacc count at the end of the
    last step or reset (:meth:`mark_counters`); the sizes; and the buffers of the env's
    :class:`gae_envs.terms.StepTerms` and of ``clock`` (float64: ``[control step, half a timestep, scratch]``).
    A call's cost grows with the number of its arguments (about 0.1 µs each), so the arrays travel as addresses;
    this object keeps them alive.

    :meth:`step` needs the action in ``terms.action[0]`` and the terms' coefficients set; it fills ``terms`` as
    :func:`gae_envs.terms.compute_step` does, copies the state into ``finite_state`` unless the step is unstable,
    and writes ``report`` (float64, the quantities named by :data:`REPORT`: one ``tolist()`` gives the step's
    ``info``). :meth:`finish` is the part after the MuJoCo calls, for a caller that made them itself. It holds
    ``model``, ``data`` and the buffers, whose addresses it uses, for as long as it lives.

    :param model: the env's model
    :param data: the env's data
    :param control_dt: the control step ``timestep · frame_skip``
    :param terms: the env's step buffers (a batch of one)
    :param finite_state: the env's last finite ``[qpos, qvel]``
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        control_dt: float,
        terms: StepTerms,
        finite_state: NDArray[np.float64],
    ) -> None:
        counters = data.warning.number[_BADQPOS : _BADQACC + 1]
        if counters.strides != (8,) or counters.dtype != np.int32:  # pragma: no cover - MuJoCo's mjWarningStat
            raise RuntimeError(f"unexpected layout of MjData.warning: {counters.dtype}, strides {counters.strides}")
        if terms.record.shape[0] != 1:
            raise ValueError(f"a Binding steps one world, got StepTerms of {terms.record.shape[0]}")
        if finite_state.shape != (model.nq + model.nv,) or not finite_state.flags.c_contiguous:
            raise ValueError(f"finite_state must be a contiguous array of nq + nv = {model.nq + model.nv}")
        self.clock = np.array([control_dt, 0.5 * model.opt.timestep, 0.0])
        self.report = np.zeros(len(REPORT))
        self._terms = terms
        self._finite_state = finite_state
        self._counters = counters
        self._mujoco = (model, data)  # alive as long as their addresses are used
        buffers = (terms.record, terms._inputs, terms._flags, terms._integers, terms._constants, terms.outputs)
        self.addresses = np.array(
            [
                model._address,
                data._address,
                data.ctrl.ctypes.data,
                data.sensordata.ctypes.data,
                counters.ctypes.data,
                0,
                model.nu,
                model.nsensordata,
                terms.substeps,
                terms._inputs.shape[1],
                terms._integers.shape[0],
                *(buffer.ctypes.data for buffer in buffers),
                self.clock.ctypes.data,
                finite_state.ctypes.data,
                self.report.ctypes.data,
            ],
            dtype=np.int64,
        )
        self.mark_counters()

    def step(self) -> None:
        """Run the step (see the class)."""
        _single_world_kernel(self.addresses)

    def finish(self) -> None:
        """The step after its MuJoCo calls: the terms, the finite state and the report (see the class)."""
        _finish_kernel(self.addresses)

    @property
    def seen(self) -> int:
        """MuJoCo's bad-qpos/qvel/qacc count at the end of the last step or reset."""
        return int(self.addresses[_SEEN])

    @seen.setter
    def seen(self, count: int) -> None:
        self.addresses[_SEEN] = count

    def mark_counters(self) -> None:
        """Remember MuJoCo's instability count now (at a reset): a later rise means the world went unstable."""
        self.seen = self.count()

    def count(self) -> int:
        """MuJoCo's bad-qpos, bad-qvel and bad-qacc warning counts now, summed."""
        return sum(self._counters.tolist())


@numba.njit(cache=True)
def _finish(addresses: NDArray[np.int64]) -> None:  # pragma: no cover - compiled; tested bit for bit
    """The terms of the step's record (:func:`gae_envs.terms._world_terms`), the finite state and the report."""
    n_sub, nsensor, nu = addresses[_NSUB], addresses[_NSENSOR], addresses[_NU]
    sensordata = numba.carray(_pointer(addresses[_RECORD]), (1, n_sub, nsensor), np.float64)
    inputs = numba.carray(_pointer(addresses[_INPUTS]), (1, addresses[_NINPUTS]), np.float64)
    flags = numba.carray(_pointer(addresses[_FLAGS]), (1, 3), np.bool_)
    integers = numba.carray(_pointer(addresses[_INTEGERS]), addresses[_NINTEGERS], np.intp)
    constants = numba.carray(_pointer(addresses[_CONSTANTS]), 7, np.float64)
    outputs = numba.carray(_pointer(addresses[_OUTPUTS]), (1, 6), np.float64)
    finite = numba.carray(_pointer(addresses[_FINITE]), addresses[_NINPUTS] - nu, np.float64)
    report = numba.carray(_pointer(addresses[_REPORT]), 11, np.float64)
    _world_terms(0, sensordata, inputs, flags, integers, constants, outputs)
    unstable, terminated = flags[0, 1], flags[0, 2]
    if not unstable:  # an unstable step keeps the last finite state (and observation)
        for j in range(finite.shape[0]):
            finite[j] = inputs[0, nu + j]
    out = outputs[0]
    report[0] = out[0]  # forward
    report[1] = out[1]  # ctrl
    report[2] = out[2]  # impact
    report[3] = out[3]  # alive
    report[4] = -out[5]  # cost
    report[5] = out[4]  # x_velocity
    report[6] = finite[0]  # x_position
    report[7] = finite[2]  # root_height
    report[8] = out[5]  # reward
    report[9] = 1.0 if unstable else 0.0
    report[10] = 1.0 if terminated else 0.0


@numba.njit(cache=True)
def _finish_kernel(addresses: NDArray[np.int64]) -> None:  # pragma: no cover - compiled; tested bit for bit
    _finish(addresses)


@numba.njit(cache=True)
def _single_world_kernel(addresses: NDArray[np.int64]) -> None:  # pragma: no cover - compiled; tested bit for bit
    model, data = addresses[_MODEL], addresses[_DATA]
    nu, nsensor, n_sub = addresses[_NU], addresses[_NSENSOR], addresses[_NSUB]
    ctrl = numba.carray(_pointer(addresses[_CTRL]), nu, np.float64)
    sensors = numba.carray(_pointer(addresses[_SENSORS]), nsensor, np.float64)
    # from the bad-qpos count on, MuJoCo's (lastinfo, number) pairs: the counts of bad qpos, qvel, qacc at 0, 2, 4
    counters = numba.carray(_pointer(addresses[_COUNTERS]), 5, np.int32)
    sensordata = numba.carray(_pointer(addresses[_RECORD]), (1, n_sub, nsensor), np.float64)
    inputs = numba.carray(_pointer(addresses[_INPUTS]), (1, addresses[_NINPUTS]), np.float64)
    flags = numba.carray(_pointer(addresses[_FLAGS]), (1, 3), np.bool_)
    clock = numba.carray(_pointer(addresses[_CLOCK]), 3, np.float64)
    time_address = addresses[_CLOCK] + 16  # clock[2]
    _mj_getState(model, data, time_address, _TIME)
    time_before = clock[2]
    for j in range(nu):  # the action as given: MuJoCo clamps it to ctrlrange, terms flag a non-finite one
        ctrl[j] = inputs[0, j]
    for k in range(n_sub):
        _mj_step(model, data)
        row = sensordata[0, k]
        for s in range(nsensor):
            row[s] = sensors[s]
    _mj_getState(model, data, addresses[_INPUTS] + 8 * nu, _QPOS_QVEL)  # the state after the action
    _mj_getState(model, data, time_address, _TIME)
    seen = counters[0] + counters[2] + counters[4]
    # an auto-reset (bad qpos/qvel/qacc) puts time back to 0 and may leave the counters lower than before
    flags[0, 0] = seen > addresses[_SEEN] or abs(clock[2] - time_before - clock[0]) > clock[1]
    addresses[_SEEN] = seen
    _finish(addresses)
