"""
How can the batched robots' physics use the second core? Three ways, each measured side by side in one run:

1. **A second Python thread** (a pipelined collector would step half of the worlds' physics while the other half's
   policy, VecNormalize and callbacks run): each call (``mujoco.rollout`` of ``--n-envs`` humanoid worlds on the
   calling thread, as ``GaeSB3VecEnv`` steps them; ``mujoco.mj_step`` of one world) runs ``--calls`` times alone,
   a pure-Python loop of similar length runs alone, then the two at once (the call on a second thread). A control
   known to release the GIL (``hashlib.sha256`` of a large buffer) shows the method sees an overlap when there is
   one. ``overlap``: (time alone + loop alone − time together) / the shorter of the two: 1 when the two ran side
   by side, 0 when they took turns. A thread waiting for the GIL gets it only after the holder's switch interval
   (5 ms by default; ``--switch-interval``).
2. **MuJoCo's own pool of 2 threads**: µs per ``mj_step`` of ``mujoco.rollout`` with the pool against the calling
   thread, at the size of one call of the zoo recipe's batch (32 worlds × ``frame_skip`` steps) and at a large call
   (256 worlds × 20 steps): its threads are woken for every call.
3. **A second process** (``GaeVectorEnv(helper_process=True)``, :mod:`gae_envs.helper`): µs per transition of
   ``GaeVectorEnv.step`` for 32 worlds (random actions: falls and resets) with and without the helper, blocks of
   the two alternating.

Run it with nothing else running::

    OMP_NUM_THREADS=1 python benchmarks/second_core.py --switch-interval 0.0001 \
        --json benchmarks/results/speed/physics_helper/second_core.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np

import gae_envs  # noqa: F401 (registers the robots)

_CTRL = mujoco.mjtState.mjSTATE_CTRL.value


def _python_loop(n: int) -> None:
    total = 0
    for k in range(n):
        total += k


def _seconds(work: Callable[[], object], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        work()
    return time.perf_counter() - start


def overlap(work: Callable[[], object], loop_length: int, calls: int) -> dict[str, float]:
    """Times (s) of ``work`` alone, the Python loop alone and both at once (``work`` on a second thread)."""
    alone = _seconds(work, calls)
    loop = _seconds(lambda: _python_loop(loop_length), calls)
    thread = threading.Thread(target=_seconds, args=(work, calls))
    start = time.perf_counter()
    thread.start()
    _seconds(lambda: _python_loop(loop_length), calls)
    thread.join()
    together = time.perf_counter() - start
    return {
        "alone_us": alone / calls * 1e6,
        "loop_us": loop / calls * 1e6,
        "together_us": together / calls * 1e6,
        "overlap": (alone + loop - together) / min(alone, loop),
    }


def thread_overlaps(env_id: str, n_envs: int, calls: int, repeats: int) -> dict[str, Any]:
    """Part 1: each call alone, a Python loop alone, the two at once (the call on a second thread)."""
    venv: Any = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", nthread=1)
    venv.reset(seed=0)
    zeros = np.zeros(venv.action_space.shape)
    single: Any = gym.make(env_id).unwrapped
    single.reset(seed=0)
    frame_skip = int(single.frame_skip)
    buffer = bytes(2_000_000)
    cases: dict[str, Callable[[], object]] = {
        f"mujoco.rollout, {n_envs} worlds x {frame_skip} steps, calling thread": lambda: venv._physics(zeros),
        f"mujoco.mj_step, 1 world x {4 * frame_skip} steps": lambda: mujoco.mj_step(
            single.model, single.data, nstep=4 * frame_skip
        ),
        "control: hashlib.sha256 of 2 MB (releases the GIL)": lambda: hashlib.sha256(buffer).digest(),
    }
    print(f"1. a second thread (switch interval {sys.getswitchinterval()} s; overlap 1: side by side, 0: in turns)")
    results: dict[str, Any] = {"switch_interval_s": sys.getswitchinterval()}
    for name, work in cases.items():
        _seconds(work, 20)  # warm-up (compiled loops, caches)
        probe = _seconds(work, 50) / 50
        per_iteration = _seconds(lambda: _python_loop(10_000), 20) / 20 / 10_000
        loop_length = max(1, int(probe / per_iteration))  # a Python loop about as long as one call
        runs = [overlap(work, loop_length, calls) for _ in range(repeats)]
        median = statistics.median(run["overlap"] for run in runs)
        results[name] = {"runs": runs, "median_overlap": median}
        spread = ", ".join(f"{run['overlap']:.2f}" for run in runs)
        print(
            f"  {name}: alone {runs[-1]['alone_us']:.0f} us, loop {runs[-1]['loop_us']:.0f} us, "
            f"together {runs[-1]['together_us']:.0f} us; overlap {spread} (median {median:.2f})"
        )
    venv.close()
    single.close()
    return results


def pool_scaling(env_id: str, frame_skip: int, repeats: int) -> dict[str, Any]:
    """Part 2: µs per mj_step of mujoco.rollout on the calling thread and on a pool of 2, small and large calls."""
    single: Any = gym.make(env_id).unwrapped
    single.reset(seed=0)
    model = single.model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, single.data, start, spec)
    print("2. MuJoCo's pool of 2 threads against the calling thread (us per mj_step, best of the repeats)")
    results: dict[str, Any] = {}
    for n_worlds, n_steps in ((32, frame_skip), (256, 20)):
        state = np.tile(start, (n_worlds, 1))
        control = np.random.default_rng(0).uniform(-1.0, 1.0, (n_worlds, n_steps, model.nu))
        calls = max(1, 64_000 // (n_worlds * n_steps))
        row: dict[str, float] = {}
        for nthread in (0, 2):
            with mujoco.rollout.Rollout(nthread=nthread) as rollout:
                data = [mujoco.MjData(model) for _ in range(max(1, nthread))]

                args = ([model] * n_worlds, data, state, control)

                def call(rollout: Any = rollout, args: tuple[Any, ...] = args, n_steps: int = n_steps) -> None:
                    rollout.rollout(*args, control_spec=_CTRL, skip_checks=True, nstep=n_steps)

                call()
                row[f"nthread {nthread or 1}"] = min(
                    _seconds(call, calls) / calls / (n_worlds * n_steps) * 1e6 for _ in range(repeats)
                )
        row["speedup"] = row["nthread 1"] / row["nthread 2"]
        key = f"{n_worlds} worlds x {n_steps} steps"
        results[key] = row
        print(f"  {key}: {row['nthread 1']:.2f} us alone, {row['nthread 2']:.2f} with the pool ({row['speedup']:.2f}x)")
    single.close()
    return results


def helper_steps(env_id: str, n_envs: int, blocks: int, steps: int) -> dict[str, Any]:
    """Part 3: µs per transition of GaeVectorEnv.step with and without the helper process, alternating blocks."""
    envs: dict[bool, Any] = {}
    for helper in (False, True):
        envs[helper] = gym.make_vec(
            env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", nthread=1, helper_process=helper
        )
        envs[helper].reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1.0, 1.0, envs[False].action_space.shape) for _ in range(steps)]
    times: dict[bool, list[float]] = {False: [], True: []}
    for block in range(2 * blocks + 2):
        helper = bool(block % 2)
        env = envs[helper]
        start = time.perf_counter()
        for action in actions:
            env.step(action)
        seconds = time.perf_counter() - start
        if block >= 2:  # the first pair warms up
            times[helper].append(seconds / (steps * n_envs) * 1e6)
    for env in envs.values():
        env.close()
    ratios = [on / off for on, off in zip(times[True], times[False], strict=True)]
    row: dict[str, Any] = {"us_per_transition_off": times[False], "us_per_transition_on": times[True]}
    row["ratios"] = ratios
    row["median_ratio_on_over_off"] = statistics.median(ratios)
    print(
        f"3. a second process: GaeVectorEnv.step of {n_envs} worlds, us per transition, median "
        f"{statistics.median(times[False]):.1f} alone, {statistics.median(times[True]):.1f} with the helper "
        f"(time ratio {row['median_ratio_on_over_off']:.2f}, {sum(r < 1 for r in ratios)} of {len(ratios)} blocks faster)"
    )
    return row


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="GaeHumanoid-v0")
    parser.add_argument("--n-envs", type=int, default=16, help="worlds per rollout call of part 1 (half of the zoo's 32)")
    parser.add_argument("--calls", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--blocks", type=int, default=8, help="part 3: blocks of each kind")
    parser.add_argument(
        "--switch-interval", type=float, default=None, help="sys.setswitchinterval (s; Python's default: 0.005)"
    )
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    results: dict[str, Any] = {"mujoco": mujoco.__version__, "env": args.env}
    print(f"mujoco {mujoco.__version__}, {args.env}")
    results["thread"] = thread_overlaps(args.env, args.n_envs, args.calls, args.repeats)
    if args.switch_interval is not None:
        default = sys.getswitchinterval()
        sys.setswitchinterval(args.switch_interval)
        results["thread_short_switch"] = thread_overlaps(args.env, args.n_envs, args.calls, args.repeats)
        sys.setswitchinterval(default)
    frame_skip = int(gym.make(args.env).unwrapped.frame_skip)  # type: ignore[attr-defined]
    results["pool"] = pool_scaling(args.env, frame_skip, args.repeats)
    results["process"] = helper_steps(args.env, 32, args.blocks, 300)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=2)
    return results


if __name__ == "__main__":
    main()
