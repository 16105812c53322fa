"""
Training throughput of GAETRPO against sb3-contrib's TRPO (and SB3's PPO), side by side in one run: same
env, batch, network, seed and torch threads, beside the raw vectorised environment step rate (random
actions through the same VecEnv: the floor no algorithm can beat). Prints steps/s of each, the ratios,
the split of wall time between rollout collection and train(), and the peak RSS.

    python benchmarks/throughput.py --envs Hopper-v5 GaeHumanoid-v0 --n-envs 1 8 --iterations 5 \
        --json benchmarks/results/throughput.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from typing import Any

import numpy as np
import torch as th
from sb3_contrib import TRPO
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
from torch import nn

import sb3_gae
from sb3_gae import GAETRPO

NETWORK = {"net_arch": {"pi": [50, 50], "vf": [50, 50]}, "activation_fn": nn.ReLU}
# GAETRPO-autograd: GAETRPO with autograd's Fisher / Gauss-Newton products instead of the hand-written ones
ALGOS = {"TRPO": TRPO, "GAETRPO": GAETRPO, "PPO": PPO, "GAETRPO-autograd": GAETRPO}


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def timed(model: Any) -> dict[str, float]:
    """Wrap the model's collect_rollouts, train and its VecEnv's step with wall-clock timers."""
    totals = {"collect_s": 0.0, "train_s": 0.0, "train_calls": 0, "env_s": 0.0}
    collect, train = model.collect_rollouts, model.train

    def collect_timed(*args: Any, **kwargs: Any) -> bool:
        start = time.perf_counter()
        out = collect(*args, **kwargs)
        totals["collect_s"] += time.perf_counter() - start
        return out

    def train_timed() -> None:
        start = time.perf_counter()
        train()
        totals["train_s"] += time.perf_counter() - start
        totals["train_calls"] += 1

    model.collect_rollouts, model.train = collect_timed, train_timed

    env = model.get_env()
    env_step = env.step

    def step_timed(actions: Any) -> Any:
        start = time.perf_counter()
        out = env_step(actions)
        totals["env_s"] += time.perf_counter() - start
        return out

    env.step = step_timed
    return totals


def make_env(env_id: str, n_envs: int, seed: int, vec_env: str) -> Any:
    cls = SubprocVecEnv if vec_env == "subproc" else None
    kwargs: dict[str, Any] = {"vec_env_cls": cls} if cls else {}
    if cls:
        kwargs["vec_env_kwargs"] = {"start_method": "fork"}
    return make_vec_env(env_id, n_envs=n_envs, seed=seed, **kwargs)


def raw_env_rate(env_id: str, n_envs: int, seed: int, vec_env: str, steps: int) -> float:
    """Transitions per second of the VecEnv alone, stepping pre-sampled random actions."""
    env = make_env(env_id, n_envs, seed, vec_env)
    env.reset()
    env.action_space.seed(seed)
    actions = [np.stack([env.action_space.sample() for _ in range(n_envs)]) for _ in range(256)]
    n_calls = max(1, steps // n_envs)
    start = time.perf_counter()
    for i in range(n_calls):
        env.step(actions[i % 256])
    rate = n_calls * n_envs / (time.perf_counter() - start)
    env.close()
    return rate


def run(algo: str, env_id: str, n_envs: int, args: argparse.Namespace) -> dict[str, Any]:
    env = make_env(env_id, n_envs, args.seed, args.vec_env)
    n_steps = args.n_steps // n_envs
    kwargs: dict[str, Any] = {"n_steps": n_steps, "seed": args.seed, "device": "cpu", "policy_kwargs": dict(NETWORK)}
    if algo.startswith("GAETRPO") and args.slow_collector:
        kwargs["fast_rollouts"] = False
    if algo.startswith("GAETRPO") and args.curvature_sub_sampling > 1:
        kwargs["curvature_sub_sampling_factor"] = args.curvature_sub_sampling
    if algo == "GAETRPO-autograd":
        kwargs["hand_curvature"] = False
    model = ALGOS[algo]("MlpPolicy", env, **kwargs)
    model.learn(n_steps * n_envs)  # warm-up iteration (not timed)
    totals = timed(model)
    total = n_steps * n_envs * args.iterations
    profiler = None
    if args.profile:
        from pyinstrument import Profiler

        profiler = Profiler(interval=0.001)
        profiler.start()
    start = time.perf_counter()
    model.learn(total, reset_num_timesteps=False)
    wall = time.perf_counter() - start
    if profiler is not None:
        profiler.stop()
        os.makedirs(args.profile, exist_ok=True)
        with open(os.path.join(args.profile, f"{algo}_{env_id}_{n_envs}env.txt"), "w") as handle:
            handle.write(profiler.output_text(unicode=False, color=False))
    env.close()
    return {
        "algo": algo,
        "env": env_id,
        "n_envs": n_envs,
        "steps": total,
        "wall_s": wall,
        "steps_per_s": total / wall,
        "collect_s": totals["collect_s"],
        "train_s": totals["train_s"],
        "train_s_per_batch": totals["train_s"] / max(1, totals["train_calls"]),
        "collect_fraction": totals["collect_s"] / wall,
        "env_step_s": totals["env_s"],
        "env_fraction": totals["env_s"] / wall,
        "peak_rss_mb": peak_rss_mb(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", nargs="+", default=["Hopper-v5"])
    parser.add_argument("--n-envs", nargs="+", type=int, default=[1])
    parser.add_argument("--algos", nargs="+", default=["TRPO", "GAETRPO"], choices=sorted(ALGOS))
    parser.add_argument("--n-steps", type=int, default=2048, help="batch size (transitions per iteration, all envs)")
    parser.add_argument("--iterations", type=int, default=5, help="timed iterations per algorithm")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--vec-env", choices=["dummy", "subproc"], default="dummy")
    parser.add_argument("--slow-collector", action="store_true", help="GAETRPO with SB3's own collect_rollouts")
    parser.add_argument(
        "--curvature-sub-sampling", type=int, default=1, help="GAETRPO's curvature_sub_sampling_factor (1: full batch)"
    )
    parser.add_argument("--profile", default=None, help="write a pyinstrument profile per run into this folder")
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)

    rows: list[dict[str, Any]] = []
    for env_id in args.envs:
        for n_envs in args.n_envs:
            raw = raw_env_rate(env_id, n_envs, args.seed, args.vec_env, steps=args.n_steps * args.iterations)
            results = {algo: run(algo, env_id, n_envs, args) for algo in args.algos}
            print(
                f"\n{env_id}, batch {args.n_steps}, {n_envs} env(s) ({args.vec_env}), {args.iterations} iterations, "
                f"{args.threads} torch thread(s); raw env: {raw:.0f} steps/s"
            )
            print(
                f"{'algo':<16} {'steps/s':>9} {'of raw':>7} {'collect s':>10} {'train s/batch':>14} "
                f"{'collect %':>10} {'env.step %':>11} {'RSS MB':>8}"
            )
            for r in results.values():
                r["raw_env_steps_per_s"] = raw
                r["fraction_of_raw"] = r["steps_per_s"] / raw
                print(
                    f"{r['algo']:<16} {r['steps_per_s']:9.0f} {r['fraction_of_raw']:7.2f} {r['collect_s']:10.2f} "
                    f"{r['train_s_per_batch']:14.3f} {100 * r['collect_fraction']:9.0f}% {100 * r['env_fraction']:10.0f}% "
                    f"{r['peak_rss_mb']:8.0f}"
                )
                rows.append(r)
            if "TRPO" in results and "GAETRPO" in results:
                ratio = results["GAETRPO"]["steps_per_s"] / results["TRPO"]["steps_per_s"]
                train_ratio = results["GAETRPO"]["train_s_per_batch"] / results["TRPO"]["train_s_per_batch"]
                print(f"GAETRPO / TRPO throughput: {ratio:.2f}x; train() time per batch GAETRPO / TRPO: {train_ratio:.2f}")
            if "GAETRPO-autograd" in results and "GAETRPO" in results:
                hand, autograd = results["GAETRPO"], results["GAETRPO-autograd"]
                print(
                    f"train() per batch, hand / autograd curvature products: "
                    f"{hand['train_s_per_batch'] / autograd['train_s_per_batch']:.2f}"
                )
            if "PPO" in results and "GAETRPO" in results:
                print(f"GAETRPO / PPO throughput: {results['GAETRPO']['steps_per_s'] / results['PPO']['steps_per_s']:.2f}x")
    if args.json:
        os.makedirs(os.path.dirname(args.json) or ".", exist_ok=True)
        with open(args.json, "w") as handle:
            json.dump(
                {
                    "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
                    "config": vars(args),
                    "results": rows,
                    "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
                    "versions": {"sb3_gae": sb3_gae.__version__, "torch": th.__version__},
                },
                handle,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
