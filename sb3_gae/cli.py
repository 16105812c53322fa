"""
The ``sb3-gae`` command line (also ``python -m sb3_gae``).

``train`` is rl-zoo3's own train script (every zoo option works) with ``gae_trpo`` registered as an algorithm
and sb3-gae's YAML files as the configuration; ``enjoy``, ``record-video`` and ``plot`` read the runs it writes;
``gradient-diagnostics`` parses its options here and calls :func:`sb3_gae.diagnostics.run_gradient_diagnostics`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from sb3_gae.sweeps import main as sweep

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

USAGE = """usage: sb3-gae COMMAND [options]

commands:
  quickstart     a short GAETRPO training run on the paper's cart-pole (the README's main job)
  train          rl-zoo3's train with gae_trpo registered (every zoo option: -n, -params, --vec-env,
                 --eval-freq, --save-freq, --seed, --tensorboard-log, --progress, -conf, -optimize with
                 --storage ...), plus --n-envs N (= -params n_envs:N), --resume (continue the
                 latest run of -f from its last checkpoint) and --physics-helper auto|on|off (the
                 batched robots step half their worlds in a second process; auto: on for gae_trpo
                 when 2 cores are free for it); default --algo gae_trpo
  enjoy          run a trained agent and print its episode returns
  record-video   record a trained agent to MP4 (headless: MUJOCO_GL=egl)
  plot           learning curves of run folders to a PNG
  gradient-diagnostics  bias and variance of the policy gradient against λ and γ (docs/diagnostics.md)
  sweep          run|report GRID: a resumable grid of training runs, and its tables and plots

`sb3-gae COMMAND --help` lists a command's options. Guide: docs/zoo.md.
"""


def _parse_kv(values: Sequence[str], option: str) -> dict[str, Any]:
    """``key:value`` pairs with Python-literal values (parsed, never evaluated)."""
    from sb3_gae.runs import literal_value

    result: dict[str, Any] = {}
    for item in values:
        key, sep, text = item.partition(":")
        if not sep or not key:
            raise SystemExit(f"sb3-gae: {option} expects key:value pairs, got {item!r}")
        try:
            result[key] = literal_value(text)
        except ValueError as e:
            hint = "values are Python literals: 1, 0.5, 'text', [1, 2], dict(a=1)"
            raise SystemExit(f"sb3-gae: {option} {key}: {e} ({hint})") from None
    return result


# --------------------------------------------------------------------------------------------------------------
# train
# --------------------------------------------------------------------------------------------------------------


def _train_preparser() -> argparse.ArgumentParser:
    """The few zoo options sb3-gae looks at before handing the command line to rl-zoo3's train."""
    parser = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    parser.add_argument("--algo", default=None)
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("-conf", "--conf-file", default=None)
    parser.add_argument("-params", "--hyperparams", nargs="+", default=None)
    parser.add_argument("--vec-env", default="dummy")
    parser.add_argument("-h", "--help", action="store_true")
    return parser


def train(argv: Sequence[str]) -> int:
    """
    ``sb3-gae train``: rl-zoo3's ``train`` with ``gae_trpo`` registered. Without ``-conf``, sb3-gae's YAML for
    the algorithm is used when it has an entry for the env (or a ``default:`` entry); otherwise rl-zoo3's own.
    The YAML file (ours or the ``-conf`` one) and the ``-params`` keys are validated first.

    :param argv: the command line after ``train``
    :return: exit status
    """
    from sb3_gae.zoo import ALGO_NAME, ZooConfigError, default_config, register, validate_hyperparams_file
    from sb3_gae.zoo import validate_override_keys as check_overrides

    register()
    argv = list(argv)
    resume = "--resume" in argv
    argv = [token for token in argv if token != "--resume"]
    try:
        argv = _n_envs_to_params(argv)
        helper, argv = _physics_helper_option(argv)
    except ValueError as e:
        print(f"sb3-gae train: {e}", file=sys.stderr)
        return 2
    known, _ = _train_preparser().parse_known_args(argv)
    if known.algo is None:
        argv = ["--algo", ALGO_NAME, *argv]
        known.algo = ALGO_NAME
    if not known.help:
        try:
            conf = known.conf_file
            if conf is None:
                path = default_config(known.algo, known.env)
                if path is not None:
                    conf = str(path)
                    argv += ["-conf", conf]
            if conf is not None and conf.endswith((".yml", ".yaml")):
                validate_hyperparams_file(conf, known.algo)
            if known.hyperparams:
                check_overrides(known.algo, [item.partition(":")[0] for item in known.hyperparams])
        except ZooConfigError as e:
            print(f"sb3-gae train: {e}", file=sys.stderr)
            return 2
    from sb3_gae.physics_helper_option import physics_helper

    batched = known.vec_env == "dummy"
    with physics_helper(helper, known.algo, known.env, batched) as helper_process:  # holds its CPU slots
        return _zoo_train(argv, resume, batched=batched, helper_process=helper_process)


def _physics_helper_option(argv: list[str]) -> tuple[str, list[str]]:
    """
    ``--physics-helper {auto,on,off}`` (sb3-gae's; taken out of the command line rl-zoo3 sees): whether the
    batched robots' training env steps half of its worlds in a helper process
    (:class:`sb3_gae.common.vec_env.GaeSB3VecEnv`'s ``helper_process``). ``auto`` (the default): on for
    ``gae_trpo`` when two cores are free for it (:mod:`sb3_gae.physics_helper_option`).
    """
    value, rest = _pop_option(argv, "--physics-helper", "auto, on or off")
    value = "auto" if value is None else value
    if value not in ("auto", "on", "off"):
        raise ValueError(f"--physics-helper must be auto, on or off, got {value!r}")
    return value, rest


def _zoo_train(argv: list[str], resume: bool, batched: bool, helper_process: bool = False) -> int:
    """
    rl-zoo3's train script with :class:`sb3_gae.checkpoints.ResumableExperimentManager` as its manager; with
    ``batched`` (``--vec-env dummy``, the default) the GAE robots with ``n_envs > 1`` run batched
    (:func:`sb3_gae.common.vec_env.batched_zoo_envs`, mujoco.rollout), the rest on DummyVecEnv; with
    ``helper_process`` the batched training env steps half of its worlds in a helper process.
    """
    import functools

    import rl_zoo3.train

    from sb3_gae.checkpoints import ResumableExperimentManager, RunFinished
    from sb3_gae.common.vec_env import batched_zoo_envs

    saved = rl_zoo3.train.ExperimentManager
    rl_zoo3.train.ExperimentManager = functools.partial(ResumableExperimentManager, resume=resume)  # type: ignore[misc,assignment]
    try:
        with batched_zoo_envs(enabled=batched, helper_process=helper_process):
            _run_with_argv(rl_zoo3.train.train, "sb3-gae train", argv)
    except RunFinished as e:
        print(e)
    finally:
        rl_zoo3.train.ExperimentManager = saved  # type: ignore[misc]
    return 0


def _pop_option(argv: list[str], option: str, allowed: str) -> tuple[str | None, list[str]]:
    """
    The value of sb3-gae's own ``option`` (``--opt V`` or ``--opt=V``; the last one wins; None when absent) and
    ``argv`` without it, for the command line rl-zoo3 sees.
    """
    value: str | None = None
    rest: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token == option:
            if i + 1 >= len(argv):
                raise ValueError(f"{option} needs a value: {allowed}")
            value, i = argv[i + 1], i + 2
            continue
        if token.startswith(f"{option}="):
            value = token.split("=", 1)[1]
        else:
            rest.append(token)
        i += 1
    return value, rest


def _n_envs_to_params(argv: list[str]) -> list[str]:
    """
    ``--n-envs N`` (sb3-gae's shorthand; rl-zoo3's train has no such option) becomes ``n_envs:N`` in ``-params``,
    merged into a ``-params`` already given.
    """
    n_envs, rest = _pop_option(argv, "--n-envs", "a positive integer")
    if n_envs is None:
        return rest
    if not n_envs.isdigit() or int(n_envs) < 1:
        raise ValueError(f"--n-envs must be a positive integer, got {n_envs!r}")
    for j, token in enumerate(rest):
        if token in ("-params", "--hyperparams"):
            return [*rest[: j + 1], f"n_envs:{int(n_envs)}", *rest[j + 1 :]]
    return [*rest, "-params", f"n_envs:{int(n_envs)}"]


def _run_with_argv(function: Callable[[], Any], prog: str, argv: list[str]) -> None:
    """Call a zoo script that parses ``sys.argv`` itself, with ``argv`` as its command line."""
    saved = sys.argv
    sys.argv = [prog, *argv]
    try:
        function()
    finally:
        sys.argv = saved


# --------------------------------------------------------------------------------------------------------------
# enjoy and record-video
# --------------------------------------------------------------------------------------------------------------


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    """Options that pick a trained run, as in rl-zoo3's enjoy and record_video."""
    from sb3_gae.zoo import ALGO_NAME

    parser.add_argument("--env", help="environment ID", type=str, default="CartPole-v1")
    parser.add_argument("-f", "--folder", help="log folder (the one given to train -f)", type=str, default="logs")
    parser.add_argument("--algo", help="RL algorithm", type=str, default=ALGO_NAME)
    parser.add_argument("--exp-id", help="experiment ID (default: 0: latest, -1: no exp folder)", default=0, type=int)
    parser.add_argument("--n-envs", help="number of environments", default=1, type=int)
    parser.add_argument("--seed", help="random generator seed", type=int, default=0)
    parser.add_argument("--deterministic", action="store_true", default=False, help="use deterministic actions")
    parser.add_argument("--stochastic", action="store_true", default=False, help="use stochastic actions")
    parser.add_argument("--load-best", action="store_true", default=False, help="load the best model (evaluation)")
    parser.add_argument("--load-checkpoint", type=int, help="load the checkpoint of this many timesteps")
    parser.add_argument("--load-last-checkpoint", action="store_true", default=False, help="load the last checkpoint")
    parser.add_argument(
        "--env-kwargs",
        type=str,
        nargs="+",
        default=[],
        help="keyword arguments of the env constructor, key:value with Python-literal values (not evaluated)",
    )
    parser.add_argument("--device", help="PyTorch device (cpu, cuda, auto)", default="auto", type=str)
    parser.add_argument(
        "--trust-config",
        action="store_true",
        default=False,
        help="let the run's config.yml name env wrappers (env_wrapper, vec_env_wrapper), which are imported and run",
    )


def _no_display() -> str | None:
    """Why no window can be opened here (Linux without X11 or Wayland), or None."""
    if not sys.platform.startswith("linux") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return (
        "no display to open a window on (DISPLAY and WAYLAND_DISPLAY are unset); pass --no-render to run the agent "
        "headless, or record it with `sb3-gae record-video` (MUJOCO_GL=egl)"
    )


def _deterministic(args: argparse.Namespace) -> bool:
    from rl_zoo3.exp_manager import ExperimentManager

    # rl-zoo3's rule: deterministic by default except on Atari and MiniGrid
    stochastic_by_default = ExperimentManager.is_atari(args.env) or ExperimentManager.is_minigrid(args.env)
    return not (args.stochastic or (stochastic_by_default and not args.deterministic))


def _enjoy_parser() -> argparse.ArgumentParser:
    """The options of ``sb3-gae enjoy``: those of rl-zoo3's enjoy that apply here."""
    parser = argparse.ArgumentParser(prog="sb3-gae enjoy", description="Run a trained agent and print its episode returns.")
    _add_run_options(parser)
    parser.add_argument("-n", "--n-timesteps", help="number of timesteps", default=1000, type=int)
    parser.add_argument("--no-render", action="store_true", default=False, help="do not render (headless, tests)")
    parser.add_argument("--norm-reward", action="store_true", default=False, help="keep VecNormalize's reward scaling")
    parser.add_argument("--reward-log", help="where a Monitor logs the episodes", default="", type=str)
    parser.add_argument("--num-threads", help="PyTorch threads (-1: default)", default=-1, type=int)
    parser.add_argument("--verbose", help="verbose mode (0: no output, 1: INFO)", default=1, type=int)
    parser.add_argument("-P", "--progress", action="store_true", default=False, help="show a progress bar")
    return parser


def _play(model: BaseAlgorithm, env: VecEnv, args: argparse.Namespace) -> None:
    """rl-zoo3's enjoy loop: ``args.n_timesteps`` steps, episode returns and lengths printed, the env closed."""
    import numpy as np

    deterministic = _deterministic(args)
    obs = env.reset()
    state = None
    episode_start = np.ones((env.num_envs,), dtype=bool)
    returns, lengths = [], []
    episode_return, episode_length = 0.0, 0
    steps: Any = range(args.n_timesteps)
    if args.progress:
        from tqdm.rich import tqdm

        steps = tqdm(steps)
    try:
        for _ in steps:
            action, state = model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)  # type: ignore[arg-type]
            obs, reward, done, _ = env.step(action)
            episode_start = done
            if not args.no_render:
                env.render("human")
            episode_return += float(reward[0])
            episode_length += 1
            if done[0]:
                if args.verbose > 0:
                    print(f"Episode Reward: {episode_return:.2f}\nEpisode Length {episode_length}")
                returns.append(episode_return)
                lengths.append(episode_length)
                episode_return, episode_length = 0.0, 0
    except KeyboardInterrupt:
        pass
    finally:
        env.close()
    if args.verbose > 0 and returns:
        print(f"{len(returns)} Episodes")
        print(f"Mean reward: {np.mean(returns):.2f} +/- {np.std(returns):.2f}")
        print(f"Mean episode length: {np.mean(lengths):.2f} +/- {np.std(lengths):.2f}")


def enjoy(argv: Sequence[str]) -> int:
    """
    ``sb3-gae enjoy``: rl-zoo3's enjoy, reading the run's saved configuration safely (see
    :func:`sb3_gae.runs.load_trained_agent`).

    :param argv: the command line after ``enjoy``
    :return: exit status
    """
    args = _enjoy_parser().parse_args(argv)
    problem = None if args.no_render else _no_display()
    if problem is not None:  # before any window is made: GLFW aborts the process (SIGABRT) without a display
        print(f"sb3-gae enjoy: {problem}", file=sys.stderr)
        return 2

    import torch as th
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(args.seed)
    if args.num_threads > 0:
        th.set_num_threads(args.num_threads)
    loaded = _load_run(
        args,
        "enjoy",
        norm_reward=args.norm_reward,
        render_mode=None if args.no_render else "human",
        log_dir=args.reward_log or None,
    )
    if loaded is None:
        return 2
    model, env, _, _ = loaded
    _play(model, env, args)
    return 0


def _load_run(args: argparse.Namespace, command: str, **kwargs: Any) -> tuple[Any, Any, str, str] | None:
    """
    The trained agent of ``enjoy`` / ``record-video`` (:func:`sb3_gae.runs.load_trained_agent` with the run
    options of :func:`_add_run_options` and ``kwargs``); None after printing why it cannot be loaded.
    """
    from sb3_gae.runs import load_trained_agent
    from sb3_gae.zoo import ZooConfigError

    try:
        return load_trained_agent(
            args.algo,
            args.env,
            args.folder,
            exp_id=args.exp_id,
            load_best=args.load_best,
            load_checkpoint=args.load_checkpoint,
            load_last_checkpoint=args.load_last_checkpoint,
            n_envs=args.n_envs,
            seed=args.seed,
            env_kwargs=_parse_kv(args.env_kwargs, "--env-kwargs"),
            device=args.device,
            trust_config=args.trust_config,
            **kwargs,
        )
    except (ZooConfigError, ValueError, AssertionError) as e:
        print(f"sb3-gae {command}: {e}", file=sys.stderr)
        return None


def record_video(argv: Sequence[str]) -> int:
    """
    ``sb3-gae record-video``: rl-zoo3's record_video (SB3's ``VecVideoRecorder``, MP4 through moviepy), headless:
    ``MUJOCO_GL`` defaults to ``egl`` when there is no display.

    :param argv: the command line after ``record-video``
    :return: exit status
    """
    parser = argparse.ArgumentParser(prog="sb3-gae record-video", description="Record a trained agent to MP4.")
    _add_run_options(parser)
    parser.add_argument("-n", "--n-timesteps", help="video length in steps", default=1000, type=int)
    parser.add_argument("-o", "--output-folder", help="video folder (default: <run>/videos)", type=str)
    args = parser.parse_args(argv)
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"  # read by Gymnasium when the first render context is made

    import numpy as np
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecVideoRecorder

    set_random_seed(args.seed)
    loaded = _load_run(args, "record-video", render_mode="rgb_array")
    if loaded is None:
        return 2
    model, env, name_prefix, log_path = loaded
    video_folder = args.output_folder or os.path.join(log_path, "videos")
    recorder = VecVideoRecorder(
        env, video_folder, record_video_trigger=lambda step: step == 0, video_length=args.n_timesteps, name_prefix=name_prefix
    )
    deterministic = _deterministic(args)
    obs = recorder.reset()
    state = None
    episode_start = np.ones((recorder.num_envs,), dtype=bool)
    try:
        for _ in range(args.n_timesteps):
            action, state = model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)  # type: ignore[arg-type]
            obs, _, episode_start, _ = recorder.step(action)
    except KeyboardInterrupt:
        pass
    finally:
        recorder.close()
    print(f"Saved {recorder.video_path}")
    return 0


# --------------------------------------------------------------------------------------------------------------
# plot
# --------------------------------------------------------------------------------------------------------------


def plot(argv: Sequence[str]) -> int:
    """
    ``sb3-gae plot``: learning curves of zoo run folders to a PNG (see :func:`sb3_gae.runs.plot_runs`).

    :param argv: the command line after ``plot``
    :return: exit status
    """
    from sb3_gae.zoo import ALGO_NAME

    parser = argparse.ArgumentParser(
        prog="sb3-gae plot", description="Learning curves (training episodes and evaluations) of run folders to a PNG."
    )
    parser.add_argument("-a", "--algo", "--algos", dest="algos", nargs="+", default=[ALGO_NAME], help="algorithms")
    parser.add_argument("-e", "--env", nargs="+", required=True, help="environment(s)")
    parser.add_argument("-f", "--exp-folder", "--folder", dest="folder", default="logs", help="log folder of train -f")
    parser.add_argument("-o", "--output", default="learning_curves.png", help="output image (PNG)")
    parser.add_argument("-x", "--x-axis", choices=["steps", "episodes", "time"], default="steps")
    parser.add_argument("-y", "--y-axis", choices=["success", "reward", "length"], default="reward")
    parser.add_argument("-w", "--episode-window", type=int, default=100, help="rolling window, in episodes")
    parser.add_argument("-max", "--max-timesteps", type=int, default=None, help="cut the curves there")
    parser.add_argument("--figsize", nargs=2, type=float, default=[6.4, 4.8], help="size of one panel, inches")
    parser.add_argument("--fontsize", type=int, default=12)
    args = parser.parse_args(argv)

    from sb3_gae.runs import plot_runs

    try:
        runs = plot_runs(
            args.folder,
            args.algos,
            args.env,
            args.output,
            x_axis=args.x_axis,
            y_axis=args.y_axis,
            episode_window=args.episode_window,
            max_timesteps=args.max_timesteps,
            figsize=(args.figsize[0], args.figsize[1]),
            fontsize=args.fontsize,
        )
    except FileNotFoundError as e:
        print(f"sb3-gae plot: {e}", file=sys.stderr)
        return 2
    print(f"Saved {args.output} ({len(runs)} runs)")
    return 0


# --------------------------------------------------------------------------------------------------------------


def _quickstart(argv: Sequence[str]) -> int:
    from sb3_gae.quickstart import main as quickstart

    return quickstart(list(argv))


# --------------------------------------------------------------------------------------------------------------
# gradient-diagnostics
# --------------------------------------------------------------------------------------------------------------


def _float_list(values: Sequence[str]) -> list[float]:
    """Numbers given comma- and/or space-separated (``0,0.9 1`` is three)."""
    out: list[float] = []
    for value in values:
        out += [float(v) for v in value.split(",") if v.strip()]
    return out


def gradient_diagnostics_parser() -> argparse.ArgumentParser:
    """The parser of ``sb3-gae gradient-diagnostics`` (its options, with their defaults)."""
    from sb3_gae.diagnostics import DEFAULT_LAMBDAS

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


def gradient_diagnostics(argv: Sequence[str]) -> int:
    """
    ``sb3-gae gradient-diagnostics``: parse, then :func:`sb3_gae.diagnostics.run_gradient_diagnostics`.

    :param argv: the command line after ``gradient-diagnostics``
    :return: exit status
    """
    args = gradient_diagnostics_parser().parse_args(argv)
    from sb3_gae.diagnostics import format_table, run_gradient_diagnostics

    result, paths = run_gradient_diagnostics(
        args.env,
        None if args.algo_free else args.model,
        algo=args.algo,
        max_episode_steps=args.max_episode_steps,
        vecnormalize=args.vecnormalize,
        n_envs=args.n_envs,
        lambdas=_float_list(args.lambdas),
        gammas=_float_list(args.gammas) if args.gammas else None,
        n_batches=args.batches,
        n_steps=args.n_steps,
        reference_steps=args.reference_steps,
        reference_chunks=args.reference_chunks,
        no_value_function=not args.no_baseline_estimator,
        out=args.out,
        seed=args.seed,
        device=args.device,
        threads=args.threads,
        verbose=0 if args.quiet else 1,
    )
    if not args.quiet:
        print(format_table(result))
        print(f"wrote {', '.join(paths.values())}")
    return 0


COMMANDS: dict[str, Callable[[Sequence[str]], int]] = {
    "quickstart": _quickstart,
    "train": train,
    "enjoy": enjoy,
    "record-video": record_video,
    "plot": plot,
    "gradient-diagnostics": gradient_diagnostics,
    "sweep": sweep,
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"sb3-gae: unknown command {command!r}\n\n{USAGE}", file=sys.stderr)
        return 2
    return COMMANDS[command](rest)
