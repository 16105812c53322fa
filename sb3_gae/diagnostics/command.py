"""
``sb3-gae gradient-diagnostics`` / ``python -m sb3_gae.diagnostics``: the argument parser and the run.

The parser stays here rather than in :mod:`sb3_gae.cli`: ``python -m sb3_gae.diagnostics`` needs it, and nothing in
the package imports the CLI (the layering test). The CLI calls :func:`main`. The saved model's class comes from
the one registry, :func:`sb3_gae.zoo.algo_class`.
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_gae.diagnostics.estimate import DEFAULT_LAMBDAS, gradient_diagnostics
from sb3_gae.diagnostics.report import format_table, write_diagnostics

__all__ = ["build_parser", "main"]


def _float_list(values: list[str]) -> list[float]:
    out: list[float] = []
    for value in values:
        out += [float(v) for v in value.split(",") if v.strip()]
    return out


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``sb3-gae gradient-diagnostics`` (its options, with their defaults)."""
    parser = argparse.ArgumentParser(
        prog="sb3-gae gradient-diagnostics",
        description="Bias and variance of the policy-gradient estimator as a function of λ and γ "
        "(K batches of the current policy, every estimator on the same batches, against a large-batch reference).",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--model", metavar="PATH", help="a saved model (.zip)")
    source.add_argument("--algo-free", action="store_true", help="an untrained policy and value function (fresh GAETRPO)")
    parser.add_argument("--algo", default="gae_trpo", help="the saved model's class, a zoo algorithm name (default gae_trpo)")
    parser.add_argument("--env", required=True, help="environment id (gae_envs ids are registered)")
    parser.add_argument("--max-episode-steps", type=int, default=0, help="episode cap (0: the env's own)")
    parser.add_argument("--vecnormalize", metavar="PKL", help="VecNormalize statistics saved with the model")
    parser.add_argument("--n-envs", type=int, default=1, help="parallel environments (batch = n_steps * n_envs)")
    parser.add_argument(
        "--lambdas", nargs="+", default=[",".join(f"{v:g}" for v in DEFAULT_LAMBDAS)], help="λ grid, e.g. 0,0.9,0.99,1"
    )
    parser.add_argument("--gammas", nargs="+", default=None, help="γ grid (default: the model's γ)")
    parser.add_argument("--batches", type=int, default=16, help="K, the number of batches")
    parser.add_argument("--n-steps", type=int, default=None, help="steps per env of a batch (default: the model's n_steps)")
    parser.add_argument(
        "--reference-steps", type=int, default=None, help="steps per env of the reference batch (default 4 * K * n_steps)"
    )
    parser.add_argument("--reference-chunks", type=int, default=16, help="pieces of the reference for its standard error")
    parser.add_argument("--no-baseline-estimator", action="store_true", help='skip the "no value function" estimator')
    parser.add_argument("--out", default="gradient_diagnostics", help="output folder (CSV, JSON, PNG)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: the networks are small, more threads only contend)",
    )
    parser.add_argument("--quiet", action="store_true")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``sb3-gae gradient-diagnostics`` / ``python -m sb3_gae.diagnostics``; returns the exit status."""
    args = build_parser().parse_args(argv)
    import gae_envs  # noqa: F401  (registers the paper's environments)

    if args.threads > 0:
        th.set_num_threads(args.threads)

    env_kwargs = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps > 0 else {}
    vec_env: VecEnv = make_vec_env(lambda: gym.make(args.env, **env_kwargs), n_envs=args.n_envs, seed=args.seed)
    if args.vecnormalize:
        vec_env = VecNormalize.load(args.vecnormalize, vec_env)
        vec_env.training = False
    gammas = _float_list(args.gammas) if args.gammas else None
    model: OnPolicyAlgorithm
    if args.algo_free:
        from sb3_gae import GAETRPO

        model = GAETRPO("MlpPolicy", vec_env, gamma=max(gammas) if gammas else 0.99, seed=args.seed, device=args.device)
    else:
        from sb3_gae.zoo import algo_class

        cls = algo_class(args.algo)  # the zoo's registry; an unknown name is a ValueError listing the known ones
        if not issubclass(cls, OnPolicyAlgorithm):
            raise ValueError(f"--algo must name an on-policy algorithm (it needs a rollout buffer), got {args.algo!r}")
        model = cls.load(args.model, device=args.device)
    result = gradient_diagnostics(
        model,
        vec_env,
        lambdas=_float_list(args.lambdas),
        gammas=gammas,
        n_batches=args.batches,
        n_steps=args.n_steps,
        reference_steps=args.reference_steps,
        reference_chunks=args.reference_chunks,
        no_value_function=not args.no_baseline_estimator,
        seed=args.seed,
        verbose=0 if args.quiet else 1,
    )
    source = os.path.basename(args.model) if args.model else "untrained policy"
    result.metadata.update({"env": args.env, "model": args.model, "algo": args.algo if args.model else "gae_trpo (untrained)"})
    paths = write_diagnostics(result, args.out, title=f"{args.env}, {source}: K = {args.batches} batches")
    if not args.quiet:
        print(format_table(result))
        print(f"wrote {', '.join(paths.values())}")
    return 0
