"""
Whether ``sb3-gae train`` trains a baseline exactly as rl-zoo3's own ``python -m rl_zoo3.train`` does.

Both commands run the same zoo entry (``zoo_hyperparams/<algo>.yml``) with the same seed, budget and evaluation
schedule, each in its own process on one torch thread; the script then compares the two runs' ``evaluations.npz``
(every evaluation's returns and episode lengths) for exact equality. Equal arrays mean the runner adds nothing of its
own to the baseline's training: a gap to a published number lies elsewhere (the env version, the config, the seeds).

    OMP_NUM_THREADS=1 python benchmarks/runner_check.py --algo ppo --env Hopper-v5 --seed 3 --steps 20000 \
        --out benchmarks/results/baseline_checks/runner_ppo_hopper.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _commands(args: argparse.Namespace, folder: Path) -> dict[str, list[str]]:
    common = ["--algo", args.algo, "--env", args.env, "--seed", str(args.seed), "-n", str(args.steps)]
    common += ["--eval-freq", str(args.eval_freq), "--eval-episodes", str(args.eval_episodes), "--n-eval-envs", "1"]
    conf = str(ROOT / "zoo_hyperparams" / f"{args.algo}.yml")
    return {
        "rl_zoo3.train": [sys.executable, "-m", "rl_zoo3.train", *common, "-conf", conf, "-f", str(folder / "plain")],
        "sb3-gae train": [sys.executable, "-m", "sb3_gae", "train", *common, "-f", str(folder / "ours")],
    }


def _evaluations(folder: Path) -> dict[str, np.ndarray]:
    (path,) = folder.glob("*/*_1/evaluations.npz")
    with np.load(path) as data:
        return {key: data[key] for key in ("timesteps", "results", "ep_lengths")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--eval-freq", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, command in _commands(args, folder).items():
            print(f"running {name}: {' '.join(command[1:])}", flush=True)
            subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL, cwd=ROOT)
        plain, ours = _evaluations(folder / "plain"), _evaluations(folder / "ours")
    equal = {key: bool(np.array_equal(plain[key], ours[key])) for key in plain}
    result = {
        "algo": args.algo,
        "env": args.env,
        "seed": args.seed,
        "steps": args.steps,
        "eval_freq": args.eval_freq,
        "eval_episodes": args.eval_episodes,
        "equal": equal,
        "mean_return": {
            "rl_zoo3.train": plain["results"].mean(axis=1).tolist(),
            "sb3-gae train": ours["results"].mean(axis=1).tolist(),
        },
        "mean_length": {
            "rl_zoo3.train": plain["ep_lengths"].mean(axis=1).tolist(),
            "sb3-gae train": ours["ep_lengths"].mean(axis=1).tolist(),
        },
        "timesteps": plain["timesteps"].tolist(),
        "command": " ".join(["python", "benchmarks/runner_check.py", *(argv if argv is not None else sys.argv[1:])]),
    }
    print(json.dumps(result, indent=1))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0 if all(equal.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
