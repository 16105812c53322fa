"""
Single-env step cost of the GAE robots against their physics, side by side in one run (issue 14 item 1).

For each robot and action policy (zero, random) it runs ``env.step`` on the raw env and through
``gym.make``'s wrappers, recording the MuJoCo state before every step, then replays the recorded states
through ``mj_step × frame_skip`` alone on a scratch ``MjData``: the physics of exactly the same steps.
It prints µs per step of each and the ratios env/physics, and the physics time of the same states with
the solver's warm start enabled and disabled (whatever the MJCF says). ``--profile DIR`` writes a
pyinstrument text profile of the raw env's steps per robot.

    OMP_NUM_THREADS=1 python benchmarks/env_step.py --steps 20000 --json benchmarks/results/env_step/after.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import gae_envs

STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # includes qacc_warmstart, so a replay integrates the same way


def run_env(env: gym.Env, raw: Any, actions: np.ndarray, seed: int) -> tuple[float, np.ndarray, int]:
    """Step ``env`` through ``actions`` (resetting at episode ends); µs/step of ``env.step`` and the states before each."""
    model, data = raw.model, raw.data
    states = np.zeros((len(actions), mujoco.mj_stateSize(model, STATE)))
    env.reset(seed=seed)
    elapsed, episodes = 0.0, 0
    for t, action in enumerate(actions):
        mujoco.mj_getState(model, data, states[t], STATE)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
            episodes += 1
    return 1e6 * elapsed / len(actions), states, episodes


def replay_physics(model: mujoco.MjModel, states: np.ndarray, actions: np.ndarray, frame_skip: int, warmstart: bool) -> float:
    """µs per env step of ``mj_step × frame_skip`` alone from each recorded state."""
    saved = model.opt.disableflags
    if warmstart:
        model.opt.disableflags = saved & ~int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    else:
        model.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    data = mujoco.MjData(model)
    elapsed = 0.0
    try:
        for state, action in zip(states, actions, strict=True):
            mujoco.mj_setState(model, data, state, STATE)
            data.ctrl[:] = action
            start = time.perf_counter()
            for _ in range(frame_skip):
                mujoco.mj_step(model, data)
            elapsed += time.perf_counter() - start
    finally:
        model.opt.disableflags = saved
    return 1e6 * elapsed / len(states)


def measure(env_id: str, policy: str, steps: int, seed: int) -> dict[str, Any]:
    wrapped = gym.make(env_id)
    raw_env = gym.make(env_id).unwrapped
    nu = raw_env.action_space.shape[0]
    rng = np.random.default_rng(seed)
    if policy == "zero":
        actions = np.zeros((steps, nu), dtype=np.float32)
    else:
        actions = rng.uniform(-1.0, 1.0, size=(steps, nu)).astype(np.float32)
    frame_skip = raw_env.frame_skip
    warm_in_model = not (raw_env.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_WARMSTART))
    # interleave: raw env, physics, wrapped env, physics with the other warm-start setting
    raw_us, states, episodes = run_env(raw_env, raw_env, actions, seed)
    physics_us = replay_physics(raw_env.model, states, actions, frame_skip, warmstart=warm_in_model)
    wrapped_us, _, _ = run_env(wrapped, wrapped.unwrapped, actions, seed)
    physics_ws_on = replay_physics(raw_env.model, states, actions, frame_skip, warmstart=True)
    physics_ws_off = replay_physics(raw_env.model, states, actions, frame_skip, warmstart=False)
    return {
        "env": env_id,
        "policy": policy,
        "steps": steps,
        "episodes": episodes,
        "frame_skip": frame_skip,
        "warmstart_in_model": warm_in_model,
        "physics_us": physics_us,
        "raw_env_us": raw_us,
        "gym_make_env_us": wrapped_us,
        "raw_ratio": raw_us / physics_us,
        "gym_make_ratio": wrapped_us / physics_us,
        "physics_warmstart_on_us": physics_ws_on,
        "physics_warmstart_off_us": physics_ws_off,
    }


def profile(env_id: str, steps: int, out_dir: str) -> None:
    from pyinstrument import Profiler

    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, size=(steps, env.action_space.shape[0])).astype(np.float32)
    profiler = Profiler(interval=0.0001)
    profiler.start()
    for action in actions:
        if env.step(action)[2]:
            env.reset()
    profiler.stop()
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, f"{env_id}.txt"), "w") as f:
        f.write(profiler.output_text(unicode=True, color=False, show_all=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=list(gae_envs.ENV_IDS))
    parser.add_argument("--policies", nargs="+", default=["zero", "random"], choices=["zero", "random"])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--profile", default=None, help="folder for pyinstrument text profiles of the raw env")
    args = parser.parse_args()

    rows = [measure(env_id, policy, args.steps, args.seed) for env_id in args.envs for policy in args.policies]
    header = "| env | actions | physics µs/step | env.step raw µs | ratio | env.step gym.make µs | ratio "
    header += "| physics warmstart on / off µs |"
    print(header)
    print("|" + "---|" * 8)
    for r in rows:
        print(
            f"| {r['env']} | {r['policy']} | {r['physics_us']:.1f} | {r['raw_env_us']:.1f} | {r['raw_ratio']:.2f}× "
            f"| {r['gym_make_env_us']:.1f} | {r['gym_make_ratio']:.2f}× "
            f"| {r['physics_warmstart_on_us']:.1f} / {r['physics_warmstart_off_us']:.1f} |"
        )
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        meta = {"machine": platform.processor() or platform.machine(), "mujoco": mujoco.__version__, "cpus": os.cpu_count()}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=2)
    if args.profile:
        for env_id in args.envs:
            profile(env_id, args.steps, args.profile)


if __name__ == "__main__":
    main()
