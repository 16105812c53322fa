"""
Would ``torch.compile`` pay for GAETRPO's update at the tuned small batches? The three pieces it could speed up,
eager against compiled, side by side in one run, and what that could gain end to end at most.

The pieces are those of the documented command's profile (``benchmarks/profile_update.py``, committed under
``benchmarks/results/profiles/update_<env>/double_backward.json``), on the model ``make_model(ENV)`` builds (the
command's zoo entry, one rollout collected so that the observations are the VecNormalize-d ones of training):

- ``fisher``: one Fisher-vector product of the policy step on its curvature states (the package's double backward,
  ``fisher_vector_product_fn``), against ``torch.compile`` of the same product written with ``torch.func``
  (``jvp`` of ``grad`` of the mean KL through ``functional_call``), which is the form the compiler can trace;
- ``gauss_newton``: one Gauss-Newton product of the value step on the same states (``gauss_newton_product_fn``),
  against the compiled ``torch.func`` form (``jvp`` then ``vjp`` of the values);
- ``rollout_forward``: one forward pass of the collector (``policy(obs)`` on ``n_envs`` observations, no grad),
  against ``torch.compile(policy)``.

Each compiled product is checked against the eager one first (float tolerance). The projection then takes the
profile's calls per step, scaled to the entry's budget, times each piece's saving per call, less the compile
times paid once per run, against the profile's wall time scaled the same way: the end-to-end gain that compiling
all three could give at most (the rest of the run is unchanged). The 15 % rule asks for 1.15.

    python benchmarks/update_compile.py --env Hopper-v5 --out benchmarks/results/speed/update_compile_hopper_v5.json

Pause other work on the machine while it runs. Torch runs on the threads it is given (the command's default on this
2-core machine: 2, as in the profile).
"""

from __future__ import annotations

import argparse
import copy
import json
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch as th
from torch.func import functional_call, grad, jvp, vjp

from sb3_gae.common.policies import actor_critic_parameters, every_kth, per_state_kl
from sb3_gae.common.trust_region import fisher_vector_product_fn, gauss_newton_product_fn
from sb3_gae.zoo import make_model

HERE = Path(__file__).resolve().parent
#: the profile's categories that each piece replaces
CATEGORIES = {
    "fisher": "policy_cg_fisher_products",
    "gauss_newton": "critic_gauss_newton_products",
    "rollout_forward": "rollout_policy_forward",
}


class _MeanKL(th.nn.Module):
    """The mean KL of the policy's diagonal Gaussian on ``observations`` from a fixed old one, summed over the action
    dimensions (``per_state_kl``'s, in closed form: SB3's distribution objects do not compile under ``torch.func``).
    A module, so that ``functional_call`` can swap the policy's parameters."""

    def __init__(self, policy: Any, observations: th.Tensor) -> None:
        super().__init__()
        self.policy = policy
        with th.no_grad():
            self.old_mean, self.old_log_std = self._mean(observations), policy.log_std.detach().clone()

    def _mean(self, observations: th.Tensor) -> th.Tensor:
        features = self.policy.pi_features_extractor(observations)  # a Box space: no preprocessing
        return self.policy.action_net(self.policy.mlp_extractor.forward_actor(features))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        mean, log_std = self._mean(observations), self.policy.log_std
        old_variance = th.exp(2 * self.old_log_std)
        per_dim = log_std - self.old_log_std + (old_variance + (self.old_mean - mean) ** 2) / (2 * th.exp(2 * log_std)) - 0.5
        return per_dim.sum(-1).mean()


class _Values(th.nn.Module):
    """The policy's values on ``observations``, shape (N,)."""

    def __init__(self, policy: Any) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.policy.predict_values(observations).flatten()


def _flat_function(
    module: th.nn.Module, parameters: list[th.nn.Parameter], observations: th.Tensor
) -> tuple[Callable[[th.Tensor], th.Tensor], th.Tensor]:
    """``flat -> module(observations)`` with ``parameters`` replaced by the pieces of ``flat``, and their flat value."""
    names = {id(p): name for name, p in module.named_parameters()}
    keys = [names[id(p)] for p in parameters]
    shapes = [p.shape for p in parameters]
    sizes = [p.numel() for p in parameters]

    def function(flat: th.Tensor) -> th.Tensor:
        pieces = [piece.view(shape) for piece, shape in zip(th.split(flat, sizes), shapes, strict=True)]
        return functional_call(module, dict(zip(keys, pieces, strict=True)), (observations,))

    return function, th.cat([p.detach().reshape(-1) for p in parameters])


def _per_call_ms(function: Callable[[], Any], seconds: float) -> float:
    """Milliseconds per call of ``function``, timed for about ``seconds`` after a warm-up."""
    for _ in range(20):
        function()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            function()
        calls += 50
    return 1e3 * (time.perf_counter() - start) / calls


def _compiled(function: Callable[..., th.Tensor], *args: Any) -> tuple[Callable[..., th.Tensor], float]:
    """``torch.compile(function)`` and the seconds its first call took (tracing and code generation)."""
    compiled = th.compile(function)
    start = time.perf_counter()
    compiled(*args)
    return compiled, time.perf_counter() - start


def _pieces(model: Any) -> dict[str, tuple[Callable[[], Any], Callable[..., Any], tuple[Any, ...], th.Tensor | None]]:
    """For each piece: its eager call, the function to compile, its arguments and the eager answer to match."""
    policy = model.policy
    actor, critic = actor_critic_parameters(policy)
    observations = th.as_tensor(model.rollout_buffer.observations, dtype=th.float32).reshape(
        -1, *policy.observation_space.shape
    )
    curvature = every_kth(observations, model.curvature_sub_sampling_factor)
    assert isinstance(curvature, th.Tensor)  # a Box observation space
    vector_actor = th.randn(sum(p.numel() for p in actor), generator=th.Generator().manual_seed(0))
    vector_critic = th.randn(sum(p.numel() for p in critic), generator=th.Generator().manual_seed(1))

    with th.no_grad():
        old = copy.copy(policy.get_distribution(curvature))
    eager_fisher = fisher_vector_product_fn(
        per_state_kl(old, policy.get_distribution(curvature)).mean(), actor, model.cg_damping
    )
    kl_of, actor_flat = _flat_function(_MeanKL(policy, curvature), actor, curvature)
    damping = model.cg_damping

    def fisher(vector: th.Tensor) -> th.Tensor:
        return jvp(grad(kl_of), (actor_flat,), (vector,))[1] + damping * vector

    values_of, critic_flat = _flat_function(_Values(policy), critic, curvature)
    sigma2, vf_damping = 1.0, model.vf_cg_damping
    eager_gauss_newton = gauss_newton_product_fn(policy.predict_values(curvature).flatten(), critic, sigma2, vf_damping)

    def gauss_newton(vector: th.Tensor) -> th.Tensor:
        j_v = jvp(values_of, (critic_flat,), (vector,))[1]
        pull = vjp(values_of, critic_flat)[1]
        return (pull(j_v)[0] / curvature.shape[0] + vf_damping * vector) / sigma2

    rollout = observations[: model.n_envs]

    def forward(batch: th.Tensor) -> Any:
        with th.no_grad():
            return policy(batch)

    return {
        "fisher": (lambda: eager_fisher(vector_actor), fisher, (vector_actor,), eager_fisher(vector_actor)),
        "gauss_newton": (
            lambda: eager_gauss_newton(vector_critic),
            gauss_newton,
            (vector_critic,),
            eager_gauss_newton(vector_critic),
        ),
        "rollout_forward": (lambda: forward(rollout), forward, (rollout,), None),
    }


def _bound(function: Callable[..., Any], args: tuple[Any, ...]) -> Callable[[], Any]:
    return lambda: function(*args)


def measure(env_id: str, seconds: float) -> dict[str, Any]:
    """Per-call times eager and compiled, the compile times and the largest difference of each product."""
    model = make_model(env_id, seed=0, physics_helper="off")
    model.learn(model.n_steps * model.n_envs)  # one rollout: the training's own (normalised) observations
    out: dict[str, Any] = {}
    for name, (eager, function, args, answer) in _pieces(model).items():
        compiled, compile_s = _compiled(function, *args)
        difference = None if answer is None else float((compiled(*args) - answer).abs().max() / answer.abs().max())
        eager_ms = _per_call_ms(eager, seconds)
        compiled_ms = _per_call_ms(_bound(compiled, args), seconds)
        out[name] = {
            "eager_ms": eager_ms,
            "compiled_ms": compiled_ms,
            "compile_s": compile_s,
            "relative_difference": difference,
        }
        print(
            f"{name}: eager {eager_ms:.3f} ms, compiled {compiled_ms:.3f} ms ({eager_ms / compiled_ms:.2f}x), "
            f"compile {compile_s:.1f} s, relative difference {difference}",
            flush=True,
        )
    model.env.close()
    return out


def project(pieces: dict[str, Any], profile: dict[str, Any], steps: int) -> dict[str, Any]:
    """The end-to-end gain of compiling every piece at once, on the profile's run scaled to ``steps``."""
    scale = steps / (profile["steps_per_s"] * profile["wall_s"])
    wall = profile["wall_s"] * scale
    saved = sum(profile["calls"][CATEGORIES[n]] * scale * (p["eager_ms"] - p["compiled_ms"]) / 1e3 for n, p in pieces.items())
    compile_s = sum(p["compile_s"] for p in pieces.values())
    return {
        "steps": steps,
        "wall_s": wall,
        "saved_s": saved,
        "compile_s": compile_s,
        "ratio": wall / (wall - saved + compile_s),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--steps", type=int, default=1_000_000, help="the budget the projection is for")
    parser.add_argument("--seconds", type=float, default=3.0, help="timing per piece and variant (s)")
    parser.add_argument("--profile", type=Path, help="default: the committed profile of --env")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if args.steps < 1 or args.seconds <= 0:
        parser.error("--steps must be >= 1 and --seconds > 0")
    profile_path = (
        args.profile or HERE / "results" / "profiles" / f"update_{args.env.split('-')[0].lower()}_v5" / "double_backward.json"
    )
    profile = json.loads(profile_path.read_text())
    pieces = measure(args.env, args.seconds)
    projection = project(pieces, profile, args.steps)
    print(
        f"{args.env}, {args.steps} steps: {projection['wall_s']:.0f} s, compiled saves {projection['saved_s']:.0f} s "
        f"and costs {projection['compile_s']:.0f} s to compile: at most {projection['ratio']:.3f}x end to end"
    )
    if args.out:
        record = {
            "command": "python benchmarks/update_compile.py " + " ".join(argv if argv is not None else sys.argv[1:]),
            "env": args.env,
            "profile": str(profile_path.relative_to(HERE.parent)),
            "pieces": pieces,
            "projection": projection,
            "torch": th.__version__,
            "torch_threads": th.get_num_threads(),
            "python": platform.python_version(),
            "machine": platform.machine(),
            "processor": platform.processor(),
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
