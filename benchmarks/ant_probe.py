"""
Why Ant episodes end after a few dozen steps: the healthy range, the contact forces in the observation and the
action scale, probed with Gaussian actions of a given standard deviation (what a policy with that initial log-std
plays before it has learnt anything).

For each setting, ``--episodes`` episodes of actions ``clip(N(0, sigma^2), -1, 1)`` (SB3 clips a Box action the
same way before the env sees it): the mean and shortest episode length, how each episode ended (torso above the
healthy range, below it, non-finite state, the 1000-step limit) and the mean reward terms per step. A per-step
reward below zero while alive means that a policy gains by ending its episodes sooner.

    OMP_NUM_THREADS=1 python benchmarks/ant_probe.py --out benchmarks/results/baseline_checks/ant_probe.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

TERMS = ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive")


def _end(env: gym.Env, truncated: bool) -> str:
    unwrapped: Any = env.unwrapped
    if truncated:
        return "time_limit"
    if not np.isfinite(unwrapped.state_vector()).all():
        return "non_finite"
    low, high = unwrapped._healthy_z_range
    z = float(unwrapped.data.qpos[2])
    return "torso_above_range" if z > high else "torso_below_range" if z < low else "other"


def probe(env_id: str, sigma: float, episodes: int, seed: int, **env_kwargs: Any) -> dict[str, Any]:
    """Play ``episodes`` episodes of clipped Gaussian actions; return their lengths, endings and mean reward terms."""
    env = gym.make(env_id, **env_kwargs)
    rng = np.random.default_rng(seed)
    lengths, ends, per_step = [], [], {key: 0.0 for key in TERMS}
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        length = 0
        while True:
            action = np.clip(rng.normal(0.0, sigma, env.action_space.shape), -1.0, 1.0)
            _, _, terminated, truncated, info = env.step(action)
            length += 1
            for key in TERMS:
                per_step[key] += float(info.get(key, 0.0))
            if terminated or truncated:
                ends.append(_end(env, truncated))
                break
        lengths.append(length)
    env.close()
    total = sum(lengths)
    return {
        "env": env_id,
        "env_kwargs": {key: (list(value) if isinstance(value, tuple) else value) for key, value in env_kwargs.items()},
        "sigma": sigma,
        "observation_dims": int(np.prod(env.observation_space.shape or ())),
        "mean_length": float(np.mean(lengths)),
        "min_length": int(np.min(lengths)),
        "ends": {end: ends.count(end) for end in sorted(set(ends))},
        "per_step": {key: value / total for key, value in per_step.items()},
        "reward_per_step": sum(per_step.values()) / total,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    settings: list[tuple[str, float, dict[str, Any]]] = [
        (env_id, sigma, {}) for env_id in ("Ant-v5", "Ant-v4") for sigma in (1.0, math.exp(-0.5), math.exp(-1.0))
    ]
    settings += [
        ("Ant-v5", 1.0, {"include_cfrc_ext_in_observation": False}),
        ("Ant-v5", 1.0, {"healthy_z_range": (0.2, float("inf"))}),
        ("Ant-v5", math.exp(-1.0), {"healthy_z_range": (0.2, float("inf"))}),
    ]
    rows = []
    for env_id, sigma, kwargs in settings:
        row = probe(env_id, sigma, args.episodes, args.seed, **kwargs)
        rows.append(row)
        print(
            f"{env_id} {kwargs or ''} sigma={sigma:.3f}: length {row['mean_length']:.0f} (min {row['min_length']}),"
            f" ends {row['ends']}, reward per step {row['reward_per_step']:+.3f}"
            f" (ctrl {row['per_step']['reward_ctrl']:+.3f}, survive {row['per_step']['reward_survive']:+.3f})",
            flush=True,
        )
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        command = "python benchmarks/ant_probe.py " + " ".join(argv if argv is not None else sys.argv[1:])
        args.out.write_text(json.dumps({"command": command.strip(), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
