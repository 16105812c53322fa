"""
Faults of the robots' physics, with real processes and real signals (the physics half of the fault suite): a
stopped helper process, a process-group kill, Ctrl-C, two ``--physics-helper auto`` runs on the same cores, a
world MuJoCo resets after a blow-up with ``frame_skip=1``, and a MuJoCo error (a model whose ``<size memory>`` is
too small) in the single env, the batch and the helper.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from test_physics_helper import alive, wait_gone
from test_vector_env import LIMIT, actions_for, assert_same_infos, single_env

import gae_envs
from gae_envs.base import asset_path
from gae_envs.vector import GaeHumanoidVectorEnv

ROOT = Path(__file__).resolve().parents[1]


def _default_sigint() -> None:
    """In the child before exec: SIGINT to its default, so Python turns it into KeyboardInterrupt even when the test
    runner ignores SIGINT (a shell's background job inherits it ignored, and Python then keeps it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _kill_group_if_running(child: subprocess.Popen[str]) -> None:
    """SIGKILL the process group of a child that a failed test left running (started with its own session)."""
    if child.poll() is None:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()


def _python(code: str, **kwargs: Any) -> subprocess.Popen[str]:
    """A child Python process running ``code``, stdout and stderr piped (text), with SIGINT at its default."""
    return subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        preexec_fn=_default_sigint,
        **kwargs,
    )


def _helper_children(pid: int) -> list[int]:
    """The physics helper processes whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                parent = int(handle.read().rpartition(")")[2].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as handle:
                command = handle.read()
        except (OSError, IndexError, ValueError):
            continue
        if parent == pid and b"gae_envs.helper" in command:
            found.append(int(entry))
    return found


# ----------------------------------------------------------------------------------------- the helper's waits


def test_a_stopped_helper_raises_within_the_deadline() -> None:
    """SIGSTOP the helper: the next step blocks (not a spin) and raises at the deadline, naming pid and state; the
    batch then refuses to step again (a late answer would belong to the old step)."""
    env = GaeHumanoidVectorEnv(num_envs=2, helper_process=True)
    env.reset(seed=0)
    env.step(np.zeros((2, 10)))
    assert env.helper is not None and env.helper.pid is not None
    pid = env.helper.pid
    env.helper.timeout_s = 1.0
    # a safety net for code that would wait for ever: end the helper after 20 s
    watchdog = threading.Timer(20.0, lambda: (os.kill(pid, signal.SIGCONT), os.kill(pid, signal.SIGKILL)))
    watchdog.start()
    try:
        os.kill(pid, signal.SIGSTOP)
        wall = time.monotonic()
        cpu = time.process_time()
        with pytest.raises(RuntimeError, match=rf"physics helper process \(pid {pid}\) did not finish step 2 .*T \(stopped\)"):
            env.step(np.zeros((2, 10)))
        wall = time.monotonic() - wall
        cpu = time.process_time() - cpu
        assert 0.9 < wall < 5.0, wall
        assert cpu < 0.3 * wall, (cpu, wall)  # it slept in poll, it did not spin
        os.kill(pid, signal.SIGCONT)
        with pytest.raises(RuntimeError, match="this batch must be made again"):
            env.step(np.zeros((2, 10)))
    finally:
        watchdog.cancel()
        with contextlib.suppress(ProcessLookupError):  # the watchdog may have ended it
            os.kill(pid, signal.SIGCONT)
        env.close()
    assert wait_gone(pid)


@pytest.mark.slow
def test_a_stopped_process_group_goes_on_after_sigcont() -> None:
    """SIGSTOP the whole process group (Ctrl-Z) for longer than the helper's deadline, then SIGCONT (fg): the steps go
    on, since the time this process was stopped is not the helper's (a helper stopped alone still raises, above)."""
    script = (
        "import sys, time, numpy as np\n"
        "from gae_envs.vector import GaeHumanoidVectorEnv\n"
        "env = GaeHumanoidVectorEnv(num_envs=2, helper_process=True)\n"
        "env.reset(seed=0)\n"
        "env.helper.timeout_s = 2.0\n"
        "env.step(np.zeros((2, 10)))\n"
        "print(env.helper.pid, flush=True)\n"
        "end = time.monotonic() + 6.0\n"
        "while time.monotonic() < end:\n"
        "    env.step(np.zeros((2, 10)))\n"
        "env.close()\n"
        "print('done', flush=True)\n"
    )
    child = _python(script, start_new_session=True)
    assert child.stdout is not None
    try:
        helper_pid = int(child.stdout.readline())
        time.sleep(0.5)
        os.kill(helper_pid, signal.SIGSTOP)  # the parent now waits in its poll for the helper's answer
        time.sleep(0.3)
        os.killpg(child.pid, signal.SIGSTOP)  # Ctrl-Z while it waits
        time.sleep(3.0)  # longer than the deadline
        os.kill(child.pid, signal.SIGCONT)  # the parent goes on first (as when the helper gets no core at once) ...
        time.sleep(0.3)
        os.killpg(child.pid, signal.SIGCONT)  # ... and the rest of the group (``fg``), the helper with it, later
        out, err = child.communicate(timeout=60)
    finally:
        _kill_group_if_running(child)
    assert child.returncode == 0, err
    assert out.strip() == "done"


@pytest.mark.slow
def test_a_process_group_kill_leaves_no_shared_memory() -> None:
    """SIGKILL the whole process group of a process stepping a batch with a helper: both die, /dev/shm keeps no
    segment of theirs."""
    before = set(os.listdir("/dev/shm"))
    script = (
        "import time, numpy as np\n"
        "from gae_envs.vector import GaeHumanoidVectorEnv\n"
        "env = GaeHumanoidVectorEnv(num_envs=2, helper_process=True)\n"
        "env.reset(seed=0)\n"
        "env.step(np.zeros((2, 10)))\n"
        "print(env.helper.pid, env.helper._memory.name, flush=True)\n"
        "time.sleep(600)\n"
    )
    child = _python(script, start_new_session=True)  # its own process group, as a scheduler's job
    try:
        assert child.stdout is not None
        helper_pid, name = child.stdout.readline().split()
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert wait_gone(int(helper_pid))
    after = set(os.listdir("/dev/shm"))
    assert name.lstrip("/") not in after, sorted(after - before)


@pytest.mark.slow
def test_ctrl_c_reaches_the_parent_only() -> None:
    """SIGINT to the process group (Ctrl-C): the helper ignores it (no traceback of its own), the parent gets
    KeyboardInterrupt, closes the batch and exits cleanly; a SIGINT to the helper alone changes nothing."""
    script = (
        "import os, signal, sys, numpy as np\n"
        "from gae_envs.vector import GaeHumanoidVectorEnv\n"
        "env = GaeHumanoidVectorEnv(num_envs=2, helper_process=True)\n"
        "env.reset(seed=0)\n"
        "env.step(np.zeros((2, 10)))\n"
        "print(env.helper.pid, flush=True)\n"
        "sys.stdin.readline()\n"  # the test sends SIGINT to the helper alone meanwhile
        "env.step(np.zeros((2, 10)))\n"
        "print('stepped', flush=True)\n"
        "try:\n"
        "    while True:\n"
        "        env.step(np.zeros((2, 10)))\n"
        "except KeyboardInterrupt:\n"
        "    env.close()\n"
        "    print('closed', flush=True)\n"
    )
    child = _python(script, stdin=subprocess.PIPE, start_new_session=True)
    assert child.stdout is not None and child.stdin is not None
    try:
        helper_pid = int(child.stdout.readline())
        os.kill(helper_pid, signal.SIGINT)
        time.sleep(0.5)
        assert alive(helper_pid)
        child.stdin.write("go\n")
        child.stdin.flush()
        assert child.stdout.readline().strip() == "stepped"
        time.sleep(0.3)
        os.killpg(child.pid, signal.SIGINT)
        out, err = child.communicate(timeout=60)
    finally:
        _kill_group_if_running(child)
    assert child.returncode == 0, err
    assert out.strip() == "closed"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert wait_gone(helper_pid)


# ------------------------------------------------------------------------------------- auto and the CPU slots


_CLAIM = (
    "import sys\n"
    "from gae_envs.helper import claim_cpu_slots\n"
    "slots = claim_cpu_slots(2, total=2)\n"
    "print('on' if slots else 'off', flush=True)\n"
    "sys.stdin.readline()\n"
)


def test_two_claims_on_two_cores_get_one_helper(tmp_path: Path) -> None:
    """Two processes claiming a trainer's and its helper's slots on 2 cores at once: one gets them; once it is
    SIGKILLed, the kernel frees them for the next."""
    environment = {**os.environ, "GAE_ENVS_CPU_SLOTS": str(tmp_path)}
    children = [_python(_CLAIM, stdin=subprocess.PIPE, env=environment) for _ in range(2)]
    try:
        answers = [child.stdout.readline().strip() for child in children if child.stdout is not None]
        assert sorted(answers) == ["off", "on"], [child.stderr.read() for child in children if child.stderr]
        holder = children[answers.index("on")]
        holder.kill()
        holder.wait(timeout=30)
        late = _python(_CLAIM, stdin=subprocess.PIPE, env=environment)
        children.append(late)
        assert late.stdout is not None and late.stdout.readline().strip() == "on"
    finally:
        for child in children:
            child.kill()
            child.communicate(timeout=30)


@pytest.mark.slow
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs 2 cores")
def test_auto_train_beside_a_trainer_with_its_helper_stays_off(tmp_path: Path) -> None:
    """Two ``sb3-gae train --physics-helper auto`` on the same 2 cores: the first gets the helper, the second,
    started while the first trains, leaves it off, says why and trains."""
    environment = {**os.environ, "GAE_ENVS_CPU_SLOTS": str(tmp_path / "slots"), "OMP_NUM_THREADS": "1"}
    two_cores = "import os, sys; os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:2]); "
    two_cores += "from sb3_gae.__main__ import main; "
    command = ["--algo", "gae_trpo", "--env", "GaeHumanoid-v0", "--eval-freq", "-1", "-params", "n_steps:16"]

    def train(budget: int, folder: str) -> subprocess.Popen[str]:
        argv = ["train", *command, "-n", str(budget), "-f", str(tmp_path / folder)]
        code = f"{two_cores}sys.exit(main({argv!r}))"
        return _python(code, env=environment, start_new_session=True)

    first = train(10_000_000, "first")
    try:
        deadline = time.monotonic() + 120
        while not _helper_children(first.pid) and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.2)
        assert _helper_children(first.pid), "the first run started no helper"
        second = train(1024, "second")
        _, err = second.communicate(timeout=300)
        assert second.returncode == 0, err
        assert "--physics-helper auto: off, no 2 of the 2 CPU slots are free" in err
        assert _helper_children(first.pid)  # the first still trains with its helper
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        _, first_err = first.communicate(timeout=60)
    assert "--physics-helper auto: on (CPU slots [0, 1] of 2)" in first_err


# ------------------------------------------------------------------------------------ instability, frame_skip=1


@pytest.mark.parametrize("env_id", gae_envs.ENV_IDS)
@pytest.mark.parametrize("helper", [False, True])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_frame_skip_1_blow_up_equals_the_single_env(
    env_id: str, helper: bool, mode: AutoresetMode, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """frame_skip=1 and starts so wild (reset noise 1e11) that MuJoCo resets every world in its first step: each
    episode ends unstable at once, as in the single env (not teleported to qpos0 and going on)."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    n = 3
    kwargs = {"frame_skip": 1, "reset_noise_scale": 1e11}
    batched = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        max_episode_steps=LIMIT,
        nthread=1,
        helper_process=helper,
        **kwargs,
    )
    single = SyncVectorEnv([lambda: single_env(env_id, **kwargs) for _ in range(n)], autoreset_mode=mode)
    np.testing.assert_array_equal(batched.reset(seed=4)[0], single.reset(seed=4)[0])
    rng = np.random.default_rng(2)
    unstable = 0
    for step in range(12):
        actions = actions_for(step, rng, n, batched.single_action_space.shape[0])
        out_b, out_s = batched.step(actions), single.step(actions)
        for name, got, want in zip(("obs", "reward", "terminated", "truncated"), out_b[:4], out_s[:4], strict=True):
            np.testing.assert_array_equal(got, want, err_msg=f"{name} at step {step}")
        assert_same_infos(out_b[4], out_s[4])
        infos = out_b[4].get("final_info", out_b[4])
        if "unstable" in infos:  # not in NEXT_STEP's steps that only reset
            unstable += int(infos["unstable"][infos["_unstable"]].sum())
    assert unstable >= n * 6  # every episode's one step (every other step in NEXT_STEP mode, every step in SAME_STEP)
    batched.close()
    single.close()


# --------------------------------------------------------------------------------------------- MuJoCo errors


def _tiny_arena_model(folder: Path) -> str:
    """The humanoid's MJCF with a 13 KB arena: MuJoCo's mj_stackAlloc fails in the first steps with contacts."""
    with open(asset_path("gae_humanoid.xml")) as handle:
        text = handle.read()
    text = re.sub(r"(<mujoco[^>]*>)", r'\1\n  <size memory="13K"/>', text, count=1)
    path = folder / "humanoid_13K.xml"
    path.write_text(text)
    return str(path)


_MUJOCO_ERROR = r"step \d+.*: MuJoCo error: .*mj_stackAlloc: out of memory"


@pytest.mark.parametrize("where", ["single", "batch", "helper"])
def test_a_mujoco_error_is_a_python_exception(where: str, tmp_path: Path) -> None:
    """The single env's default step, the batch (its default: MuJoCo on the calling thread) and the helper process
    each raise mujoco.FatalError naming the env, its model file and the step."""
    xml = _tiny_arena_model(tmp_path)
    if where == "single":
        env: Any = gym.make("GaeHumanoid-v0", xml_file=xml)
        action: Any = np.zeros(10, dtype=np.float32)
        name = r"GaeHumanoid-v0 \(GaeHumanoidEnv on .*humanoid_13K\.xml\), "
    else:
        env = gym.make_vec("GaeHumanoid-v0", num_envs=4, helper_process=where == "helper", xml_file=xml)
        action = np.zeros((4, 10))
        name = r"GaeHumanoidVectorEnv\(num_envs=4\) on .*humanoid_13K\.xml, "
    env.reset(seed=0)
    with pytest.raises(mujoco.FatalError, match=name + _MUJOCO_ERROR):
        for _ in range(50):
            env.step(action)
    env.close()


@pytest.mark.slow
def test_a_mujoco_error_in_a_training_process_leaves_it_its_finally(tmp_path: Path) -> None:
    """In a process of its own, the single env's MuJoCo error is an exception the program catches (its
    ``finally`` runs, its exit code is its own), not MuJoCo ending the process with code 1."""
    xml = _tiny_arena_model(tmp_path)
    script = (
        "import sys, mujoco, numpy as np, gymnasium as gym, gae_envs\n"
        f"env = gym.make('GaeHumanoid-v0', xml_file={xml!r})\n"
        "env.reset(seed=0)\n"
        "try:\n"
        "    for _ in range(50):\n"
        "        env.step(np.zeros(10, dtype=np.float32))\n"
        "except mujoco.FatalError as error:\n"
        "    print(f'caught: {error}', file=sys.stderr)\n"
        "    sys.exit(3)\n"
        "finally:\n"
        "    print('finally ran', flush=True)\n"
    )
    child = _python(script)
    out, err = child.communicate(timeout=120)
    assert child.returncode == 3, err
    assert "finally ran" in out
    assert re.search(r"caught: GaeHumanoid-v0 .*humanoid_13K\.xml.*" + _MUJOCO_ERROR, err), err
