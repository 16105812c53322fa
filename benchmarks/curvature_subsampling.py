"""
train() time and step quality with full-batch curvature (the paper, default) against curvature products on
every k-th sample (``curvature_sub_sampling_factor``, as rllab/baselines' TRPO), on the same batches, in one
run: both models start from the same parameters and see the same rollouts, alternately timed.

    python benchmarks/curvature_subsampling.py --env Hopper-v5 --factor 5 --batches 5
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_gae import GAETRPO


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--factor", type=int, default=5)
    parser.add_argument("--batches", type=int, default=5)
    parser.add_argument("--n-steps", type=int, default=2048)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    base = GAETRPO("MlpPolicy", make_vec_env(args.env, n_envs=1, seed=0), n_steps=args.n_steps, seed=0, device="cpu")
    base.learn(args.n_steps * 3)  # a few iterations in, so the value function has something to fit
    rows = []
    for batch in range(args.batches):
        base.learn(args.n_steps, reset_num_timesteps=False)  # a fresh batch (and one update of `base`)
        data = next(base.rollout_buffer.get(batch_size=None))
        adv = (data.advantages - data.advantages.mean()) / (data.advantages.std() + 1e-8)
        row: dict[str, float] = {"batch": batch}
        for k in (1, args.factor):
            model = copy.deepcopy(base)
            model.curvature_sub_sampling_factor = k
            start = time.perf_counter()
            policy = model._policy_step(data.observations, data.actions, data.old_log_prob, adv)
            value, _ = model._value_step(data.observations, data.returns, data.old_values.flatten())
            row[f"train_s_k{k}"] = time.perf_counter() - start
            row[f"surrogate_gain_k{k}"] = policy.objective_after - policy.objective_before
            row[f"kl_k{k}"] = policy.constraint
            row[f"vf_loss_ratio_k{k}"] = value.objective_after / value.objective_before  # loss after / before
            row[f"vf_accepted_k{k}"] = float(value.accepted)
            row[f"policy_accepted_k{k}"] = float(policy.accepted)
        rows.append(row)
    keys = [k for k in rows[0] if k != "batch"]
    means = {k: float(np.mean([r[k] for r in rows])) for k in keys}
    print(
        f"{args.env}, batch {args.n_steps}, {args.batches} batches; curvature on every sample (k=1) vs every {args.factor}th"
    )
    for name in ("train_s", "surrogate_gain", "kl", "vf_loss_ratio", "policy_accepted", "vf_accepted"):
        print(f"  {name:<16} k=1: {means[f'{name}_k1']:.4g}   k={args.factor}: {means[f'{name}_k{args.factor}']:.4g}")
    print(f"  train() time ratio k={args.factor} / k=1: {means[f'train_s_k{args.factor}'] / means['train_s_k1']:.2f}")
    if args.json:
        os.makedirs(os.path.dirname(args.json) or ".", exist_ok=True)
        with open(args.json, "w") as handle:
            json.dump({"config": vars(args), "rows": rows, "means": means}, handle, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
