"""
End-to-end A/B of the single robot env's physics paths: SB3 ``PPO("MlpPolicy", DummyVecEnv([GaeHumanoid-v0]))``.

The 15 % rule (a second path stays only if it gains >= 15 % end to end on a documented command) applied to the
single env's step. One PPO model learns in one process; its training alternates between the paths every
``--segment`` timesteps (whole rollouts of ``n_steps``), round after round, so that the load of other processes
on a shared machine hits every path alike. The paths give the same numbers bit for bit, so the learning run is
the same whichever path steps it. The paths:

- ``compiled``: the Numba kernel calling MuJoCo's C functions (``gae_envs.physics.COMPILED_STEP = True``);
- ``python``: the MuJoCo calls from Python (``mujoco.mj_step`` per substep, ``mj_getState``), then the terms;
- ``rollout``: one ``mujoco.rollout`` call for the world (a batch of one), then the terms: the env's own path
  now, and in an earlier checkout the prototype ``_rollout_physics`` below.

Each path's process CPU time per segment (collection and training), collection CPU time and wall time are recorded, with the
machine's load average. ``--variants`` picks the paths a checkout has: since the single env steps as a batch of
one, only ``rollout``; ``compiled`` and ``python`` need an earlier checkout's ``gae_envs`` on ``PYTHONPATH``. The
committed result (``benchmarks/results/speed/single_env_path.json``) ran one path per process, alternating::

    OMP_NUM_THREADS=1 PYTHONPATH=<checkout> python benchmarks/single_env_path.py --variants <path> --rounds 1 \
        --segment 16384 --warmup 2048 --append runs.jsonl
    python benchmarks/single_env_path.py --variants compiled python rollout --summarize runs.jsonl --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

import gae_envs
from gae_envs.base import GaeLocomotionEnv

_FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CTRL = mujoco.mjtState.mjSTATE_CTRL.value


def _load() -> list[float]:
    return list(os.getloadavg())


class _CollectionClock(BaseCallback):
    """Wall seconds spent in ``collect_rollouts`` (rollout start to end)."""

    def __init__(self) -> None:
        super().__init__()
        self.seconds = 0.0
        self._start = 0.0

    def _on_rollout_start(self) -> None:
        self._start = time.process_time()

    def _on_rollout_end(self) -> None:
        self.seconds += time.process_time() - self._start

    def _on_step(self) -> bool:
        return True


def _select(variant: str) -> Callable[[], None]:
    """Switch the single env to ``variant``; return the function that switches back."""
    import gae_envs.base as base

    if variant == "compiled":
        import gae_envs.physics as physics

        physics.COMPILED_STEP = True
        return lambda: setattr(physics, "COMPILED_STEP", False)
    if variant == "python":
        return lambda: None
    if variant == "rollout" and hasattr(base.GaeLocomotionEnv, "_python_physics"):
        original = base.GaeLocomotionEnv._python_physics
        base.GaeLocomotionEnv._python_physics = _rollout_physics  # type: ignore[method-assign]
        return lambda: setattr(base.GaeLocomotionEnv, "_python_physics", original)
    if variant == "rollout":  # the env's own path
        return lambda: None
    raise ValueError(f"unknown variant {variant!r}")


def _rollout_physics(self: Any, model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """The world as a batch of one through ``mujoco.rollout`` on the env's own ``MjData`` (the prototype)."""
    buffers = self.__dict__.get("_ab_rollout")
    if buffers is None:
        size = mujoco.mj_stateSize(model, _FULLPHYSICS)
        k = self.frame_skip
        buffers = (
            mujoco.rollout.Rollout(nthread=0),
            np.zeros((1, size)),
            np.zeros((1, k, model.nu)),
            np.zeros((1, k, size)),
            np.zeros((1, k, model.nsensordata)),
        )
        self._ab_rollout = buffers
    rollout, state, control, state_out, sensordata = buffers
    warnings_before = self._binding.seen
    mujoco.mj_getState(model, data, state[0], _FULLPHYSICS)
    action = self._action
    control[0] = action if np.all(np.abs(action) <= mujoco.mjMAXVAL) else 0.0
    rollout.rollout(
        [model],
        [data],
        state,
        control,
        control_spec=_CTRL,
        skip_checks=True,
        nstep=self.frame_skip,
        state=state_out,
        sensordata=sensordata,
        chunk_size=1,
    )
    self._terms.sensordata[0] = sensordata[0]
    final = state_out[0, -1]
    self._state[:] = final[1 : 1 + model.nq + model.nv]
    seen = self._binding.count()
    self._binding.seen = seen
    self._caller_unstable[0] = seen > warnings_before or abs(final[0] - state[0, 0] - self._control_dt) > self._half_timestep


def summarize(records: list[dict[str, Any]], variants: list[str]) -> dict[str, Any]:
    """Per path: CPU seconds and collection CPU seconds summed over its segments, and the ratio of the last path's
    CPU time to each path's, overall and round by round (> 1: the path is faster than the last one)."""
    summary: dict[str, Any] = {}
    reference = [r["cpu_s"] for r in records if r["variant"] == variants[-1]]
    for variant in variants:
        cpu = [r["cpu_s"] for r in records if r["variant"] == variant]
        collect = [r["collect_cpu_s"] for r in records if r["variant"] == variant]
        summary[variant] = {
            "cpu_s": float(np.sum(cpu)),
            "collect_cpu_s": float(np.sum(collect)),
            f"speedup_vs_{variants[-1]}": float(np.sum(reference) / np.sum(cpu)),
            f"per_round_speedup_vs_{variants[-1]}": [b / a for a, b in zip(cpu, reference, strict=True)],
        }
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="GaeHumanoid-v0", choices=gae_envs.ENV_IDS)
    parser.add_argument("--variants", nargs="+", default=["rollout"])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--segment", type=int, default=10240, help="timesteps per path per round (x n_steps 2048)")
    parser.add_argument("--warmup", type=int, default=2048)
    parser.add_argument("--json", default=None, help="write the run's records and summary here")
    parser.add_argument("--append", default=None, help="append the run's records to this JSON-lines file")
    parser.add_argument("--label", default="", help="a name for this process's checkout (recorded)")
    parser.add_argument("--summarize", default=None, help="summarize a JSON-lines file of --append runs into --json")
    args = parser.parse_args()
    if args.summarize:
        with open(args.summarize) as handle:
            loaded = [json.loads(line) for line in handle]
        result: dict[str, Any] = {"records": loaded, "summary": summarize(loaded, args.variants)}
        result["load_avg_after"] = _load()
        print(json.dumps(result["summary"], indent=1))
        if args.json:
            with open(args.json, "w") as handle:
                json.dump(result, handle, indent=1)
        return

    th.set_num_threads(1)
    venv = DummyVecEnv([lambda: gym.make(args.env)])
    raw = venv.envs[0].unwrapped
    assert isinstance(raw, GaeLocomotionEnv)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", verbose=0)
    clock = _CollectionClock()
    for variant in args.variants:  # compile / warm every path once
        restore = _select(variant)
        model.learn(args.warmup, reset_num_timesteps=False, callback=clock)
        restore()
    records: list[dict[str, Any]] = []
    load_before = _load()
    for round_index in range(args.rounds):
        for variant in args.variants:
            restore = _select(variant)
            clock.seconds = 0.0
            start = time.perf_counter()
            cpu = time.process_time()
            model.learn(args.segment, reset_num_timesteps=False, callback=clock)
            cpu = time.process_time() - cpu
            wall = time.perf_counter() - start
            restore()
            record = {"round": round_index, "variant": variant, "cpu_s": cpu, "wall_s": wall, "collect_cpu_s": clock.seconds}
            record["label"] = args.label
            record["gae_envs"] = gae_envs.__file__
            record["load"] = _load()
            records.append(record)
            print(json.dumps(record), flush=True)
    if args.append:
        with open(args.append, "a") as handle:
            for record in records:
                handle.write(json.dumps(record) + "\n")
        return
    summary = summarize(records, args.variants)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=False).stdout.strip()
    result = {
        "command": f'PPO("MlpPolicy", DummyVecEnv([gym.make("{args.env}")]), device="cpu"), torch 1 thread',
        "args": vars(args),
        "commit": commit,
        "machine": platform.platform(),
        "cpus": os.cpu_count(),
        "load_before": load_before,
        "load_after": _load(),
        "records": records,
        "summary": summary,
    }
    print(json.dumps(summary, indent=1))
    if args.json:
        os.makedirs(os.path.dirname(args.json), exist_ok=True)
        with open(args.json, "w") as handle:
            json.dump(result, handle, indent=1)


if __name__ == "__main__":
    main()
