"""A helper process that steps part of a :class:`gae_envs.vector.GaeVectorEnv` batch's physics.

MuJoCo's thread pool (``mujoco.rollout.Rollout(nthread=2)``) wakes its threads for every call; on a small
batch (32 humanoid worlds x ``frame_skip`` steps, about 0.5 ms of physics) that wake-up costs most of what the
second thread saves, and two Python threads cannot share the work either (benchmarks/thread_overlap.py). Two
processes do scale. :class:`PhysicsHelper` starts one more Python process that owns the last rows of the
batch: the state, control and output arrays live in shared memory, the calling process steps rows
``[0, split)`` on its own thread while the helper steps ``[split, N)``, with the same ``mujoco.rollout`` call on
the same model (so every world's numbers are the ones one process computes). The two hand over through a
counter in the shared block that the helper polls: it spins while steps keep coming (collection) and sleeps in
short naps after ``spin_s`` without one (during ``train()``, so it leaves the cores to torch).

The helper runs ``python -m gae_envs.helper`` (no re-import of the caller's ``__main__``), exits when the
caller closes the batch, when the caller's process ends, or on an error, which the caller sees at its next
step as a ``RuntimeError`` naming the helper's exit code.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import platform
import subprocess
import sys
import time
from multiprocessing import resource_tracker, shared_memory
from typing import Any

import mujoco
import mujoco.rollout
import numpy as np
from numpy.typing import NDArray

__all__ = ["PhysicsHelper", "supported"]

_FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CTRL = mujoco.mjtState.mjSTATE_CTRL.value
#: the shared counters: [steps requested, steps done, stop]
_REQUEST, _DONE, _STOP = 0, 1, 2


def supported() -> bool:
    """
    Whether this machine can run the helper: an x86 processor. The hand-over is a counter written after the data
    it announces and polled without a lock, which relies on x86's store order (stores are seen in program
    order); ARM does not promise it.
    """
    return platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")


def _layout(n: int, nstate: int, frame_skip: int, nu: int, nsensordata: int) -> dict[str, tuple[int, ...]]:
    """The shapes of the shared arrays, in the order they sit in the block (after the int64 counters)."""
    return {
        "state": (n, nstate),
        "control": (n, frame_skip, nu),
        "state_out": (n, frame_skip, nstate),
        "sensordata": (n, frame_skip, nsensordata),
    }


def _views(buffer: memoryview, layout: dict[str, tuple[int, ...]]) -> tuple[NDArray[np.int64], dict[str, NDArray[np.float64]]]:
    counters = np.ndarray((4,), dtype=np.int64, buffer=buffer)
    arrays: dict[str, NDArray[np.float64]] = {}
    offset = counters.nbytes
    for name, shape in layout.items():
        array = np.ndarray(shape, dtype=np.float64, buffer=buffer, offset=offset)
        arrays[name] = array
        offset += array.nbytes
    return counters, arrays


def _block_size(layout: dict[str, tuple[int, ...]]) -> int:
    return 4 * 8 + sum(8 * int(np.prod(shape)) for shape in layout.values())


class PhysicsHelper:
    """
    The second process of a batch's physics: owns rows ``[split, N)`` of the shared arrays (see the module).

    :param model: the batch's model (pickled to the helper, so both step the same model)
    :param num_envs: rows ``N`` of the batch
    :param split: the first row the helper steps (the caller steps ``[0, split)``)
    :param frame_skip: ``mj_step`` calls per env step
    :param spin_s: how long the helper polls without pause after a step before it naps between polls
    """

    def __init__(self, model: mujoco.MjModel, num_envs: int, split: int, frame_skip: int, spin_s: float = 0.005) -> None:
        if not supported():
            raise ValueError(
                "the physics helper needs an x86 processor (its hand-over relies on x86's store order), "
                f"got {platform.machine()!r}"
            )
        if not 0 < split < num_envs:
            raise ValueError(f"split must be in [1, num_envs - 1] = [1, {num_envs - 1}], got {split}")
        nstate = mujoco.mj_stateSize(model, _FULLPHYSICS)
        self.layout = _layout(num_envs, nstate, frame_skip, model.nu, model.nsensordata)
        self._memory = shared_memory.SharedMemory(create=True, size=_block_size(self.layout))
        assert self._memory.buf is not None
        self._counters, self.arrays = _views(self._memory.buf, self.layout)
        self._counters[:] = 0
        self.split = split
        config = {
            "name": self._memory.name,
            "layout": self.layout,
            "split": split,
            "frame_skip": frame_skip,
            "spin_s": spin_s,
            "parent": os.getpid(),
            "model": model,
        }
        self._owner = os.getpid()  # a forked child's copy of this object must not stop the helper
        # the child imports gae_envs as this process does (an installed package, or a folder on sys.path)
        path = os.pathsep.join(entry for entry in sys.path if entry and os.path.isdir(entry))
        environment = {**os.environ, "PYTHONPATH": path}
        self._process: subprocess.Popen[bytes] | None = subprocess.Popen(
            [sys.executable, "-m", "gae_envs.helper"], stdin=subprocess.PIPE, close_fds=True, env=environment
        )
        assert self._process.stdin is not None
        self._process.stdin.write(pickle.dumps(config))
        self._process.stdin.close()

    def start(self) -> None:
        """Let the helper step its rows (their state and control are written)."""
        self._counters[_REQUEST] += 1

    def wait(self) -> None:
        """Return once the helper has written its rows' outputs; raise if it has exited."""
        counters, target = self._counters, self._counters[_REQUEST]
        polls = 0
        while counters[_DONE] != target:
            polls += 1
            if polls % 20_000 == 0:  # every few ms of waiting: is the helper still there?
                self.check_alive()

    def check_alive(self) -> None:
        """Raise ``RuntimeError`` if the helper process has exited (or was closed)."""
        if self._process is None:
            raise RuntimeError("the physics helper was closed")
        if self._process.poll() is not None:
            raise RuntimeError(
                f"the physics helper process (pid {self._process.pid}) exited with code {self._process.returncode}"
            )

    @property
    def pid(self) -> int | None:
        """The helper's process id (None once closed)."""
        return None if self._process is None else self._process.pid

    def close(self) -> None:
        """Stop the helper and free the shared memory (only in the process that started it)."""
        if os.getpid() != self._owner:
            return
        if self._process is not None:
            self._counters[_STOP] = 1
            try:
                self._process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None
        if self._memory is not None:
            del self._counters, self.arrays
            self._memory.close()
            self._memory.unlink()
            self._memory = None  # type: ignore[assignment]

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter exit, modules may be gone already
            self.close()


def _serve(config: dict[str, Any]) -> None:
    """The helper's loop: step rows ``[split, N)`` whenever the request counter moves."""
    memory = shared_memory.SharedMemory(name=config["name"])
    # attaching registered the block with this process's resource tracker, which would unlink it when this
    # process exits: the caller owns it
    resource_tracker.unregister(memory._name, "shared_memory")  # type: ignore[attr-defined]
    try:
        assert memory.buf is not None
        counters, arrays = _views(memory.buf, config["layout"])
        model = config["model"]
        split = config["split"]
        rows = config["layout"]["state"][0] - split
        rollout = mujoco.rollout.Rollout(nthread=0)
        data = [mujoco.MjData(model)]
        models = [model] * rows
        state, control = arrays["state"][split:], arrays["control"][split:]
        state_out, sensordata = arrays["state_out"][split:], arrays["sensordata"][split:]
        parent, spin_s, done = config["parent"], config["spin_s"], 0
        last = time.perf_counter()
        while not counters[_STOP]:
            if counters[_REQUEST] != done:
                rollout.rollout(
                    models,
                    data,
                    state,
                    control,
                    control_spec=_CTRL,
                    skip_checks=True,
                    nstep=config["frame_skip"],
                    state=state_out,
                    sensordata=sensordata,
                )
                done += 1
                counters[_DONE] = done
                last = time.perf_counter()
            else:
                idle = time.perf_counter() - last
                if idle > spin_s:  # no step for a while (train()): nap, longer the longer it lasts
                    time.sleep(0.0002 if idle < 0.05 else 0.001)
                    if os.getppid() != parent:
                        break
        rollout.close()
        del counters, arrays, state, control, state_out, sensordata
    finally:
        memory.close()


if __name__ == "__main__":
    _serve(pickle.loads(sys.stdin.buffer.read()))
