"""A helper process that steps part of a :class:`gae_envs.vector.GaeVectorEnv` batch's physics.

MuJoCo's thread pool (``mujoco.rollout.Rollout(nthread=2)``) wakes its threads for every call; on a small
batch (32 humanoid worlds x ``frame_skip`` steps, about 0.5 ms of physics) that wake-up costs most of what the
second thread saves, and two Python threads cannot share the work either (``benchmarks/second_core.py``, part 1).
Two processes do scale. :class:`PhysicsHelper` starts one more Python process that owns the last rows of the
batch: the state, control and output arrays live in shared memory, the calling process steps rows
``[0, split)`` on its own thread while the helper steps ``[split, N)``, with the same ``mujoco.rollout`` call on
the same model (so every world's numbers are the ones one process computes).

The hand-over, each way, is one byte through a pipe: the caller writes ``s`` (step) to the work pipe, the helper
answers ``d`` (done) on the done pipe, each side writing its byte and then a counter in the shared block. A
waiting side first spins on that counter (a hint only, so that a hand-over during collection costs a few
microseconds: once the hint is seen the byte is in the pipe), then blocks in ``poll`` on the pipe; it reads the
data only after it has read the byte, so the pipe's system calls order the data's writes before its reads on
any processor. The helper spins ``spin_s`` after each step, then sleeps in ``poll`` until the next one (during
``train()``, so it leaves the cores to torch); the caller spins ``wait_spin_s``, then sleeps in ``poll`` too.

Every wait of the caller has a deadline (``timeout_s``): a helper that has exited (or is a zombie) is reported
at once as a ``RuntimeError`` naming its pid and exit code, one that has not answered by the deadline (stopped
by ``SIGSTOP``, a debugger or a frozen cgroup, or starved) as a ``RuntimeError`` naming its pid and its state
(``/proc/<pid>/stat``: ``T (stopped)``, ...). Time the caller itself spends stopped (Ctrl-Z, a ``SIGSTOP`` of
its process group, a suspended machine) does not count: a poll that returns over a second later than it asked
moves the deadline by that much. A MuJoCo error in the helper's rollout comes back as
``mujoco.FatalError`` with MuJoCo's message.

The helper runs ``python -c`` with ``SIGINT`` blocked across the exec and then ignored (Ctrl-C reaches the whole
process group; the caller handles it and closes the helper), imports ``gae_envs.helper`` (no re-import of the
caller's ``__main__``) and exits when the caller closes the batch, when the caller's process ends (its end of
the work pipe closes, or the parent changes) or after an error. The shared block is a POSIX shared-memory
segment whose name is unlinked right after it is created: the helper maps it through the file descriptor it
inherits, so no kill of either process, or of both, leaves a segment in ``/dev/shm``.
"""

from __future__ import annotations

import contextlib
import math
import mmap
import os
import pickle
import select
import signal
import subprocess
import sys
import tempfile
import time
from multiprocessing import shared_memory
from typing import Any

import mujoco
import mujoco.rollout
import numpy as np
from numpy.typing import NDArray

__all__ = ["CpuSlots", "PhysicsHelper", "claim_cpu_slots", "cpu_slot_folder", "process_state", "supported"]

_FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CTRL = mujoco.mjtState.mjSTATE_CTRL.value
#: the shared counters (hints for the spinning side; the pipes carry the hand-over): [steps requested, steps done]
_REQUEST, _DONE = 0, 1
#: the bytes of the pipes: step, quit (caller to helper); done, error (helper to caller, an error's text follows)
_STEP, _QUIT, _DONE_TOKEN, _ERROR = b"s", b"q", b"d", b"e"
#: the helper's command line: SIGINT ignored before anything else (it was blocked across the exec)
_BOOT = (
    "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); signal.pthread_sigmask(signal.SIG_UNBLOCK, "
    "{signal.SIGINT}); from gae_envs.helper import main; main()"
)
#: how often a blocked wait looks at the other process (s)
_CHECK_EVERY_S = 0.1
#: a poll that returns this much later than asked means this process was stopped, not the helper slow (s)
_SUSPENDED_AFTER_S = 1.0
_STATES = {
    "R": "running",
    "S": "sleeping",
    "D": "in uninterruptible sleep",
    "T": "stopped",
    "t": "stopped by a tracer",
    "Z": "a zombie",
    "X": "dead",
    "I": "idle",
}


def supported() -> bool:
    """
    Whether this system can run the helper: a POSIX system (pipes, ``select.poll``, POSIX shared memory, file
    descriptors inherited by a child). The hand-over's memory order comes from the pipes' system calls, so any
    processor will do; tested on Linux x86-64.
    """
    return os.name == "posix" and hasattr(select, "poll")


def process_state(pid: int) -> str:
    """Process ``pid``'s scheduler state from ``/proc/<pid>/stat``, e.g. ``"T (stopped)"``; ``"unknown"`` without it."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            fields = handle.read().rpartition(")")[2].split()
    except OSError:
        return "unknown (no /proc entry)"
    code = fields[0] if fields else "?"
    return f"{code} ({_STATES.get(code, 'unknown')})"


def cpu_slot_folder() -> str:
    """Where :func:`claim_cpu_slots` keeps its lock files: ``$GAE_ENVS_CPU_SLOTS``, else a folder of this user's in
    the temporary folder (so every process of the user on this machine sees the same slots)."""
    folder = os.environ.get("GAE_ENVS_CPU_SLOTS")
    return folder or os.path.join(tempfile.gettempdir(), f"gae-envs-cpu-slots-{os.getuid()}")


class CpuSlots:
    """
    CPU slots held by this process (:func:`claim_cpu_slots`): an exclusive ``flock`` on one file per slot. The
    kernel releases them when the process ends, however it ends; :meth:`release` gives them back earlier.

    :param held: the slots' numbers and the open descriptors that hold their locks
    :param total: the number of slots
    """

    def __init__(self, held: list[tuple[int, int]], total: int) -> None:
        self.indices = [index for index, _ in held]
        self.total = total
        self._fds = [fd for _, fd in held]

    def release(self) -> None:
        """Give the slots back (closing a descriptor drops its lock)."""
        for fd in self._fds:
            os.close(fd)
        self._fds = []

    def __enter__(self) -> CpuSlots:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def claim_cpu_slots(count: int, total: int | None = None, folder: str | None = None) -> CpuSlots | None:
    """
    Claim ``count`` of this machine's ``total`` CPU slots for processes that will spin (a trainer and its physics
    helper), all of them or none: the slots are ``flock``-ed files in ``folder`` (:func:`cpu_slot_folder`), shared
    by every process of this user, so two processes on 2 cores that each ask for 2 get them once between them.

    :param count: slots wanted (>= 1)
    :param total: slots in all (>= 1; default: the cores this process may run on, ``os.sched_getaffinity``)
    :param folder: the lock files' folder (default :func:`cpu_slot_folder`)
    :return: the slots (held until released or until this process ends), or None when fewer than ``count`` are free
    """
    import fcntl  # POSIX only, as the helper

    if total is None:
        total = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    if isinstance(total, bool) or not isinstance(total, int) or total < 1:
        raise ValueError(f"total must be an integer >= 1, got {total!r}")
    folder = folder or cpu_slot_folder()
    os.makedirs(folder, mode=0o700, exist_ok=True)
    held: list[tuple[int, int]] = []
    guard = os.open(os.path.join(folder, "claim.lock"), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(guard, fcntl.LOCK_EX)  # one claim at a time: two claims never split the free slots between them
        for index in range(total):
            if len(held) == count:
                break
            fd = os.open(os.path.join(folder, f"slot-{index}.lock"), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            held.append((index, fd))
    finally:
        os.close(guard)
    if len(held) < count:
        CpuSlots(held, total).release()
        return None
    return CpuSlots(held, total)


def _layout(n: int, nstate: int, frame_skip: int, nu: int, nsensordata: int) -> dict[str, tuple[int, ...]]:
    """The shapes of the shared arrays, in the order they sit in the block (after the int64 counters)."""
    return {
        "state": (n, nstate),
        "control": (n, frame_skip, nu),
        "state_out": (n, frame_skip, nstate),
        "sensordata": (n, frame_skip, nsensordata),
    }


def _views(buffer: Any, layout: dict[str, tuple[int, ...]]) -> tuple[NDArray[np.int64], dict[str, NDArray[np.float64]]]:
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


def _check_seconds(name: str, value: float, positive: bool) -> float:
    bound = "> 0" if positive else ">= 0"
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number of seconds {bound}, got {value!r}")
    if value < 0 or (positive and value == 0):
        raise ValueError(f"{name} must be a finite number of seconds {bound}, got {value!r}")
    return float(value)


class PhysicsHelper:
    """
    The second process of a batch's physics: owns rows ``[split, N)`` of the shared arrays (see the module).

    :param model: the batch's model (pickled to the helper, so both step the same model)
    :param num_envs: rows ``N`` of the batch
    :param split: the first row the helper steps (the caller steps ``[0, split)``)
    :param frame_skip: ``mj_step`` calls per env step
    :param spin_s: how long the helper spins after a step before it sleeps until the next one (>= 0)
    :param wait_spin_s: how long :meth:`wait` spins before it sleeps until the helper answers (>= 0)
    :param timeout_s: the deadline of every :meth:`wait` (> 0; an attribute, so it can be changed later): a helper
        that has not answered by then raises ``RuntimeError`` naming its pid and state. The first wait includes
        the helper's start (about a second)
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        split: int,
        frame_skip: int,
        spin_s: float = 0.005,
        wait_spin_s: float = 0.001,
        timeout_s: float = 60.0,
    ) -> None:
        if not supported():
            raise ValueError(f"the physics helper needs a POSIX system (pipes, select.poll), got {sys.platform!r}")
        if not 0 < split < num_envs:
            raise ValueError(f"split must be in [1, num_envs - 1] = [1, {num_envs - 1}], got {split}")
        spin_s = _check_seconds("spin_s", spin_s, positive=False)
        self.wait_spin_s = _check_seconds("wait_spin_s", wait_spin_s, positive=False)
        self.timeout_s = _check_seconds("timeout_s", timeout_s, positive=True)
        nstate = mujoco.mj_stateSize(model, _FULLPHYSICS)
        self.layout = _layout(num_envs, nstate, frame_skip, model.nu, model.nsensordata)
        size = _block_size(self.layout)
        self._memory: shared_memory.SharedMemory | None = shared_memory.SharedMemory(create=True, size=size)
        # the name goes at once (the helper maps the block through the descriptor it inherits): nothing to leak
        self._memory.unlink()
        assert self._memory.buf is not None
        self._counters, self.arrays = _views(self._memory.buf, self.layout)
        self._counters[:] = 0
        self.split = split
        self._requested = 0  # steps asked of the helper
        self._completed = 0  # steps it has answered
        self._failure: str | None = None  # set when a wait missed its deadline: the batch must be remade
        self._owner = os.getpid()  # a forked child's copy of this object must not stop the helper
        self._process: subprocess.Popen[bytes] | None = None
        work_read, self._work = os.pipe()
        self._done, done_write = os.pipe()
        config = {
            "memory_fd": self._memory._fd,  # type: ignore[attr-defined]
            "size": self._memory.size,
            "work_fd": work_read,
            "done_fd": done_write,
            "layout": self.layout,
            "split": split,
            "frame_skip": frame_skip,
            "spin_s": spin_s,
            "parent": os.getpid(),
            "model": model,
        }
        try:
            self._process = _spawn(config, (config["memory_fd"], work_read, done_write))
        finally:
            os.close(work_read)
            os.close(done_write)
        self._poller = select.poll()
        self._poller.register(self._done, select.POLLIN)

    def start(self) -> None:
        """Let the helper step its rows (their state and control are written)."""
        self._check_usable()
        if self._completed != self._requested:  # a wait was interrupted (Ctrl-C): let that step finish first
            self.wait()
        self._requested += 1
        try:
            os.write(self._work, _STEP)  # the byte first: a helper that sees the hint finds it and never sleeps
        except BrokenPipeError:
            self._raise_exited()
        self._counters[_REQUEST] = self._requested

    def wait(self) -> None:
        """
        Return once the helper has written its rows' outputs. Raise ``RuntimeError`` if it has exited or misses
        the deadline, ``mujoco.FatalError`` if MuJoCo failed in its rollout.
        """
        self._check_usable()
        target = self._requested
        counters = self._counters
        spin_end = time.perf_counter() + self.wait_spin_s
        while counters[_DONE] != target and time.perf_counter() < spin_end:
            pass
        deadline = time.monotonic() + self.timeout_s
        while self._completed != target:
            if counters[_DONE] != target:  # not announced yet: sleep until the byte comes (else it is there)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    self._missed_deadline(target)
                asked = min(remaining, _CHECK_EVERY_S)
                slept = time.monotonic()
                if not self._poller.poll(math.ceil(1000 * asked)):
                    # a poll that overslept by far: this process was stopped (Ctrl-Z, SIGSTOP of its process group)
                    # or suspended; that time is not the helper's, so the deadline moves by it
                    overslept = time.monotonic() - slept - asked
                    if overslept > _SUSPENDED_AFTER_S:
                        deadline += overslept
                    self.check_alive()
                    continue
            answer = os.read(self._done, 4096)
            error = answer.find(_ERROR)  # the first e: done bytes come before it, its pickled text after
            self._completed += answer[: len(answer) if error < 0 else error].count(_DONE_TOKEN)
            if not answer or error >= 0:
                self._raise_failure(answer[max(error, 0) :], deadline)

    def check_alive(self) -> None:
        """Raise ``RuntimeError`` if the helper process has exited, is a zombie, or was closed."""
        if self._process is None:
            raise RuntimeError("the physics helper was closed")
        if self._process.poll() is not None:  # reaps a zombie too
            self._raise_exited()

    @property
    def pid(self) -> int | None:
        """The helper's process id (None once closed)."""
        return None if self._process is None else self._process.pid

    def _check_usable(self) -> None:
        if self._failure is not None:
            raise RuntimeError(self._failure)
        if self._process is None:
            raise RuntimeError("the physics helper was closed")

    def _raise_exited(self) -> None:
        assert self._process is not None
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._process.wait(timeout=5)  # its end of the pipe closes just before it exits
        pid = self._process.pid
        code = self._process.returncode
        if code is None:
            raise RuntimeError(f"the physics helper process (pid {pid}) closed its pipe; its state: {process_state(pid)}")
        raise RuntimeError(f"the physics helper process (pid {pid}) exited with code {code}")

    def _raise_failure(self, answer: bytes, deadline: float) -> None:
        """The helper's end of the pipe closed (it died) or it reported an error (its text up to the pipe's end)."""
        if not answer:
            self._raise_exited()
        while True:  # the helper writes its error and exits: read to the end of the pipe
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._poller.poll(math.ceil(1000 * remaining)):
                break
            more = os.read(self._done, 65536)
            if not more:
                break
            answer += more
        kind, message = pickle.loads(answer[len(_ERROR) :])
        assert self._process is not None
        text = f"in the physics helper process (pid {self._process.pid}): {message}"
        self._failure = f"the physics helper failed: {text}"
        if kind == "FatalError":
            raise mujoco.FatalError(text)
        raise RuntimeError(f"{kind} {text}")

    def _missed_deadline(self, target: int) -> None:
        assert self._process is not None
        self.check_alive()
        pid = self._process.pid
        state = process_state(pid)
        hint = ""
        if state.startswith(("T", "t")):
            hint = " (a SIGSTOP, a debugger or a frozen cgroup: SIGCONT resumes it, but this batch must be made again)"
        self._failure = (
            f"the physics helper process (pid {pid}) did not finish step {target} within timeout_s = {self.timeout_s:g} s; "
            f"its state: {state}{hint}"
        )
        raise RuntimeError(self._failure)

    def close(self) -> None:
        """Stop the helper and free the shared memory (only in the process that started it)."""
        if os.getpid() != self._owner:
            return
        if self._process is not None:
            with contextlib.suppress(OSError):
                os.write(self._work, _QUIT)
            os.close(self._work)
            try:
                self._process.wait(timeout=5)
            except subprocess.TimeoutExpired:  # stopped, or stuck: SIGKILL ends it either way
                self._process.kill()
                self._process.wait()
            os.close(self._done)
            self._process = None
        if self._memory is not None:
            del self._counters, self.arrays
            self._memory.close()
            self._memory = None

    def __del__(self) -> None:
        # not contextlib.suppress: at interpreter exit, modules (contextlib among them) may be None already
        try:  # noqa: SIM105
            self.close()
        except Exception:
            pass


def _spawn(config: dict[str, Any], fds: tuple[int, ...]) -> subprocess.Popen[bytes]:
    """Start ``python -c _BOOT`` with ``fds`` inherited and SIGINT blocked across the exec (so never delivered)."""
    # the child imports gae_envs as this process does (an installed package, or a folder on sys.path)
    path = os.pathsep.join(entry for entry in sys.path if entry and os.path.isdir(entry))
    environment = {**os.environ, "PYTHONPATH": path}
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        process = subprocess.Popen([sys.executable, "-c", _BOOT], stdin=subprocess.PIPE, pass_fds=fds, env=environment)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    assert process.stdin is not None
    process.stdin.write(pickle.dumps(config))
    process.stdin.close()
    return process


def _serve(config: dict[str, Any]) -> None:
    """The helper's loop: step rows ``[split, N)`` for every ``s`` read from the work pipe."""
    block = mmap.mmap(config["memory_fd"], config["size"])
    os.close(config["memory_fd"])
    work, done = config["work_fd"], config["done_fd"]
    counters, arrays = _views(block, config["layout"])
    model = config["model"]
    split = config["split"]
    rows = config["layout"]["state"][0] - split
    rollout = mujoco.rollout.Rollout(nthread=0)
    data = [mujoco.MjData(model)]
    models = [model] * rows
    state, control = arrays["state"][split:], arrays["control"][split:]
    state_out, sensordata = arrays["state_out"][split:], arrays["sensordata"][split:]
    parent = config["parent"]
    spin_s = config["spin_s"]
    completed = 0
    poller = select.poll()
    poller.register(work, select.POLLIN)
    last = time.perf_counter()
    try:
        while True:
            if counters[_REQUEST] == completed:  # not announced (else its byte is in the pipe already)
                if time.perf_counter() - last < spin_s:
                    continue  # spin: a step is likely soon (collection)
                if not poller.poll(1000):  # sleep until a byte comes (or a second passes)
                    if os.getppid() != parent:
                        break
                    continue
            if os.read(work, 1) != _STEP:  # quit, or the caller's end closed (it exited)
                break
            try:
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
            except Exception as error:  # MuJoCo's FatalError above all: the caller raises it
                os.write(done, _ERROR + pickle.dumps((type(error).__name__, str(error))))
                break
            completed += 1
            os.write(done, _DONE_TOKEN)  # the byte first, then the hint (see PhysicsHelper.start)
            counters[_DONE] = completed
            last = time.perf_counter()
    except BrokenPipeError:  # the caller is gone
        pass
    finally:
        rollout.close()
        del counters, arrays, state, control, state_out, sensordata
        with contextlib.suppress(BufferError):
            block.close()


def main() -> None:
    """The helper process's entry point (``_BOOT``): its configuration is pickled on stdin."""
    _serve(pickle.loads(sys.stdin.buffer.read()))
