"""
Training throughput of GAETRPO against sb3-contrib's TRPO, side by side in one run: same env, batch,
network, seed and torch threads. Prints steps/s of each, their ratio, and the split of wall time between
rollout collection and train().

    python benchmarks/throughput.py --env Hopper-v5 --n-steps 2048 --iterations 5 \
        --json benchmarks/results/throughput_hopper.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from typing import Any

import torch as th
from sb3_contrib import TRPO
from stable_baselines3.common.env_util import make_vec_env
from torch import nn

import sb3_gae
from sb3_gae import GAETRPO

NETWORK = {"net_arch": {"pi": [50, 50], "vf": [50, 50]}, "activation_fn": nn.ReLU}


def timed(model: Any) -> dict[str, float]:
    """Wrap the model's collect_rollouts and train with wall-clock timers."""
    totals = {"collect_s": 0.0, "train_s": 0.0, "train_calls": 0}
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
    return totals


def run(algo: str, args: argparse.Namespace) -> dict[str, Any]:
    env = make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed)
    n_steps = args.n_steps // args.n_envs
    common = {"n_steps": n_steps, "seed": args.seed, "device": "cpu", "policy_kwargs": dict(NETWORK)}
    if algo == "GAETRPO":
        model: Any = GAETRPO("MlpPolicy", env, **common)
    else:
        model = TRPO("MlpPolicy", env, **common)
    model.learn(n_steps * args.n_envs)  # warm-up iteration (not timed)
    totals = timed(model)
    total = n_steps * args.n_envs * args.iterations
    start = time.perf_counter()
    model.learn(total, reset_num_timesteps=False)
    wall = time.perf_counter() - start
    env.close()
    return {
        "algo": algo,
        "steps": total,
        "wall_s": wall,
        "steps_per_s": total / wall,
        "collect_s": totals["collect_s"],
        "train_s": totals["train_s"],
        "train_s_per_batch": totals["train_s"] / max(1, totals["train_calls"]),
        "collect_fraction": totals["collect_s"] / wall,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--n-envs", type=int, default=1)
    parser.add_argument("--n-steps", type=int, default=2048, help="batch size (transitions per iteration, all envs)")
    parser.add_argument("--iterations", type=int, default=5, help="timed iterations per algorithm")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    th.set_num_threads(args.threads)

    results = [run(algo, args) for algo in ("TRPO", "GAETRPO")]
    trpo, gae = results
    print(
        f"{args.env}, batch {args.n_steps}, {args.n_envs} env(s), {args.iterations} iterations, {args.threads} torch thread(s)"
    )
    print(f"{'algo':<8} {'steps/s':>9} {'collect s':>10} {'train s':>9} {'train s/batch':>14} {'collect %':>10}")
    for r in results:
        print(
            f"{r['algo']:<8} {r['steps_per_s']:9.0f} {r['collect_s']:10.2f} {r['train_s']:9.2f} "
            f"{r['train_s_per_batch']:14.3f} {100 * r['collect_fraction']:9.0f}%"
        )
    ratio = gae["steps_per_s"] / trpo["steps_per_s"]
    train_ratio = gae["train_s_per_batch"] / trpo["train_s_per_batch"]
    print(f"GAETRPO / TRPO throughput: {ratio:.2f}x; train() time per batch GAETRPO / TRPO: {train_ratio:.2f}")
    if args.json:
        os.makedirs(os.path.dirname(args.json) or ".", exist_ok=True)
        with open(args.json, "w") as handle:
            json.dump(
                {
                    "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
                    "config": vars(args),
                    "results": results,
                    "throughput_ratio": ratio,
                    "train_time_ratio": train_ratio,
                    "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
                    "versions": {"sb3_gae": sb3_gae.__version__, "torch": th.__version__},
                },
                handle,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
