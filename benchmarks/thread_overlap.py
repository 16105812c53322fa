"""
Can the robots' physics run on a second Python thread while the first runs the policy and the wrappers?

A pipelined collector (step half of the worlds' physics while the other half's policy, VecNormalize and
callbacks run) needs the physics call to run beside Python code on another thread. This script measures whether
it does, side by side in one process: each call (``mujoco.rollout`` of a batch of the humanoid's worlds on the calling thread,
as ``GaeSB3VecEnv`` steps them; ``mujoco.mj_step`` of one world) runs ``--calls`` times alone, a pure-Python
loop of similar length runs alone, then the two at once (the call on a second thread). A control that is known
to release the GIL (``hashlib.sha256`` of a large buffer) shows that the method sees an overlap when there is
one. Printed per case:

- ``overlap``: (time alone + loop alone − time together) / the shorter of the two: 1 when the two ran side by
  side, 0 when they took turns.

A thread waiting for the GIL gets it only after the holder's switch interval (5 ms by default), so the runs
are made at the default and at 0.1 ms. Run it with nothing else running::

    OMP_NUM_THREADS=1 python benchmarks/thread_overlap.py --json benchmarks/results/issue14_kernel_ab/thread_overlap.json
    OMP_NUM_THREADS=1 python benchmarks/thread_overlap.py --switch-interval 0.0001 \
        --json benchmarks/results/issue14_kernel_ab/thread_overlap_0.1ms.json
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
import numpy as np

import gae_envs  # noqa: F401 (registers the robots)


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


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="GaeHumanoid-v0")
    parser.add_argument("--n-envs", type=int, default=16, help="worlds per rollout call (half of the zoo's 32)")
    parser.add_argument("--calls", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--switch-interval", type=float, default=None, help="sys.setswitchinterval (s; Python's default: 0.005)"
    )
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)

    venv: Any = gym.make_vec(args.env, num_envs=args.n_envs, vectorization_mode="vector_entry_point", nthread=1)
    venv.reset(seed=0)
    zeros = np.zeros(venv.action_space.shape)
    single: Any = gym.make(args.env).unwrapped
    single.reset(seed=0)
    frame_skip = int(single.frame_skip)
    buffer = bytes(2_000_000)

    cases: dict[str, Callable[[], object]] = {
        f"mujoco.rollout, {args.n_envs} worlds x {frame_skip} steps, calling thread": lambda: venv._physics(zeros),
        f"mujoco.mj_step, 1 world x {4 * frame_skip} steps": lambda: mujoco.mj_step(
            single.model, single.data, nstep=4 * frame_skip
        ),
        "control: hashlib.sha256 of 2 MB (releases the GIL)": lambda: hashlib.sha256(buffer).digest(),
    }
    results: dict[str, Any] = {"mujoco": mujoco.__version__, "n_envs": args.n_envs, "calls": args.calls}
    results["switch_interval_s"] = sys.getswitchinterval()
    results["cases"] = {}
    print(
        f"mujoco {mujoco.__version__}, switch interval {sys.getswitchinterval()} s; each case {args.calls} calls, "
        f"{args.repeats} repeats "
        "(overlap 1: side by side, 0: in turns)"
    )
    for name, work in cases.items():
        # a Python loop about as long as one call
        _seconds(work, 20)  # warm-up (compiled loops, caches)
        probe = _seconds(work, 50) / 50
        per_iteration = _seconds(lambda: _python_loop(10_000), 20) / 20 / 10_000
        loop_length = max(1, int(probe / per_iteration))
        runs = [overlap(work, loop_length, args.calls) for _ in range(args.repeats)]
        median = statistics.median(run["overlap"] for run in runs)
        results["cases"][name] = {"runs": runs, "median_overlap": median}
        spread = ", ".join(f"{run['overlap']:.2f}" for run in runs)
        print(
            f"  {name}: alone {runs[-1]['alone_us']:.0f} us, loop {runs[-1]['loop_us']:.0f} us, "
            f"together {runs[-1]['together_us']:.0f} us; overlap {spread} (median {median:.2f})"
        )
    venv.close()
    single.close()
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=2)
    return results


if __name__ == "__main__":
    main()
