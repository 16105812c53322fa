"""
SB3's ``VecNormalize`` against :class:`sb3_gae.common.vec_normalize.CompiledVecNormalize`, side by side in one
process, on the stack ``sb3-gae train`` runs for the robots (``GaeSB3VecEnv`` → ``VecMonitor`` → normalization).

1. **The layer itself**: µs per ``step_wait`` of the normalization wrapper alone (its time minus the time of the
   env below it), random actions, the two classes alternating block by block (``--blocks`` blocks of
   ``--steps`` steps each).
2. **Training**: GAETRPO's zoo recipe (``zoo_hyperparams/gae_trpo.yml``: 32 worlds × 512 steps, curvature
   sub-sampling, the paper's 50 × 50 net) from scratch, the wrapper's class swapped between iterations (the
   same object and statistics; the two step the same arithmetic), ``--pairs`` pairs, time per iteration.

This machine's speed drifts within minutes, so only the pairs compare. Run it with nothing else running::

    OMP_NUM_THREADS=2 python benchmarks/vec_normalize.py --json benchmarks/results/vec_normalize.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from training_rate import NETWORK, zoo_recipe

from sb3_gae.callbacks import DashboardCallback
from sb3_gae.common.vec_env import GaeSB3VecEnv
from sb3_gae.common.vec_normalize import CompiledVecNormalize
from sb3_gae.zoo import algo_class

CLASSES: dict[str, type[VecNormalize]] = {"VecNormalize": VecNormalize, "CompiledVecNormalize": CompiledVecNormalize}


def _stack(env_id: str, n_envs: int, seed: int) -> tuple[VecNormalize, VecEnv]:
    monitor = VecMonitor(GaeSB3VecEnv(env_id, n_envs=n_envs, seed=seed))
    return VecNormalize(monitor, norm_obs=True, norm_reward=False), monitor


def layer_cost(env_id: str, n_envs: int, blocks: int, steps: int, seed: int) -> dict[str, Any]:
    """µs per step_wait of the normalization layer alone, the two classes alternating block by block."""
    env, inner = _stack(env_id, n_envs, seed)
    inner_time = [0.0]
    inner_step_wait = inner.step_wait

    def timed_inner() -> Any:
        start = time.perf_counter()
        result = inner_step_wait()
        inner_time[0] += time.perf_counter() - start
        return result

    inner.step_wait = timed_inner  # type: ignore[method-assign]
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]
    env.reset()
    costs: dict[str, list[float]] = {name: [] for name in CLASSES}
    for block in range(2 * blocks + 1):
        name = list(CLASSES)[block % 2]
        env.__class__ = CLASSES[name]  # the same object and statistics, the other class's step_wait
        actions = rng.uniform(low, high, size=(steps, n_envs, len(low)))
        inner_time[0] = 0.0
        start = time.perf_counter()
        for action in actions:
            env.step_async(action)
            env.step_wait()
        if block > 0:  # the first block warms up (Numba's cache, allocations)
            costs[name].append((time.perf_counter() - start - inner_time[0]) / steps * 1e6)
    env.close()
    ratios = [a / b for a, b in zip(costs["VecNormalize"], costs["CompiledVecNormalize"], strict=True)]
    return {"us_per_step": costs, "ratio_sb3_over_compiled": ratios, "median_ratio": float(np.median(ratios))}


def training_ab(env_id: str, pairs: int, seed: int) -> dict[str, Any]:
    """The zoo recipe from scratch, the wrapper's class swapped iteration by iteration; seconds per iteration."""
    n_envs, n_steps, k = zoo_recipe(env_id)
    env, _ = _stack(env_id, n_envs, seed)
    kwargs: dict[str, Any] = {"n_steps": n_steps, "seed": seed, "device": "cpu", "policy_kwargs": dict(NETWORK)}
    kwargs["curvature_sub_sampling_factor"] = k
    model = algo_class("gae_trpo")("MlpPolicy", env, **kwargs)
    callback = DashboardCallback()
    model.learn(n_envs * n_steps, callback=callback)  # warm-up iteration (not timed)
    times: dict[str, list[float]] = {name: [] for name in CLASSES}
    for iteration in range(2 * pairs):
        name = list(CLASSES)[iteration % 2]
        env.__class__ = CLASSES[name]
        start = time.perf_counter()
        model.learn(n_envs * n_steps, reset_num_timesteps=False, callback=callback)
        times[name].append(time.perf_counter() - start)
    env.close()
    ratios = [a / b for a, b in zip(times["VecNormalize"], times["CompiledVecNormalize"], strict=True)]
    return {
        "batch": n_envs * n_steps,
        "steps_per_s": {name: [n_envs * n_steps / t for t in ts] for name, ts in times.items()},
        "time_ratio_sb3_over_compiled": ratios,
        "median_time_ratio": float(np.median(ratios)),
        "pairs_faster_compiled": int(sum(r > 1 for r in ratios)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="GaeHumanoid-v0")
    parser.add_argument("--n-envs", type=int, default=32, help="worlds of the layer timing (the recipe's own for training)")
    parser.add_argument("--blocks", type=int, default=5, help="blocks per class of the layer timing")
    parser.add_argument("--steps", type=int, default=300, help="steps per block")
    parser.add_argument("--pairs", type=int, default=8, help="training iterations per class, alternating")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--label", default="")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)
    label = f" [{args.label}]" if args.label else ""

    layer = layer_cost(args.env, args.n_envs, args.blocks, args.steps, args.seed)
    print(f"{args.env}, {args.n_envs} batched worlds: the normalization layer alone, µs per step{label}")
    for name, costs in layer["us_per_step"].items():
        print(f"  {name:22s} {' '.join(f'{c:7.1f}' for c in costs)}   median {np.median(costs):7.1f}")
    print(f"  VecNormalize / CompiledVecNormalize: median {layer['median_ratio']:.1f}x (block pairs)")

    training = training_ab(args.env, args.pairs, args.seed)
    print(f"\n{args.env}, zoo recipe (batch {training['batch']}) from scratch, {args.pairs} pairs of iterations{label}")
    for name, rates in training["steps_per_s"].items():
        print(f"  {name:22s} steps/s {[round(r) for r in rates]} median {np.median(rates):.0f}")
    print(
        f"  time per iteration, VecNormalize / CompiledVecNormalize: median {training['median_time_ratio']:.3f}, "
        f"{training['pairs_faster_compiled']} of {args.pairs} pairs faster compiled"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"env": args.env, "label": args.label, "layer": layer, "training": training}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
