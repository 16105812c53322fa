"""The documented Python snippet against ``sb3-gae train``, on the gait metric, 3 seeds each, on one machine.

    MUJOCO_GL=egl python benchmarks/python_line.py --jobs 2                 # the recipe's budget, seeds 0 1 2
    MUJOCO_GL=egl python benchmarks/python_line.py --jobs 2 --env GaeTARS-v0  # TARS: its id and its budget
    MUJOCO_GL=egl python benchmarks/python_line.py --steps 20000 --seeds 0  # a quick check of the script
    MUJOCO_GL=egl python benchmarks/python_line.py --kinds train --seeds 0 --out benchmarks/results/python_line_alone
                                                                            # the command alone on the machine

The snippet is read byte for byte from ``docs/gae_trpo.md``, between its ``python-line snippet`` markers, and run
with ``python -c`` in its own folder, with only its seed (``seed=0`` -> ``seed=S``), for ``--env GaeTARS-v0`` its
env id, and, when ``--steps`` is not the budget the snippet names, that budget (by default the env's zoo budget)
substituted. Beside it runs the robot's command of the README, ``sb3-gae train --algo gae_trpo --env ENV --seed S
--eval-freq 500000 --n-eval-envs 5`` (``-f`` its folder, ``-n`` when ``--steps`` is not the env's zoo budget;
``--train-args`` replaces the evaluation options), its evaluations in its wall time (the snippet evaluates nothing
while it trains; at rl-zoo3's default of every 25 000 steps, 5 episodes, the evaluations would cost the command
more than its training).

Each final model then plays ``--episodes`` deterministic episodes through ``gait_report.evaluate`` (the path of
``gait_grid.py``: seeds 1000, 1001, ..., the episode length and the mean forward speed), the snippet's from its zip
alone (its VecNormalize statistics are inside), the command's with its run's ``vecnormalize.pkl``. Against the
target of ``gait_grid.TARGETS`` (≥ 800 steps at ≥ 1.0 m/s).

``--jobs 2`` trains two runs at once, in the order snippet 0, command 0, snippet 1, ...: each seed's pair then shares
the machine alike, and both are told that two trainers share it (``SB3_GAE_TRAINERS=2``, as ``sb3-gae sweep run
--workers 2`` does), so that ``--physics-helper auto`` is off for both rather than on for whichever started first.

One result file per run, ``--out``/``<snippet|train>_seed<S>.json``, written when its evaluation is done; a run
with a result is skipped, a trained run (``runs/<name>/trained.json``) is only evaluated again, an unfinished one
starts again from scratch. The wall times and metrics are printed side by side and written to ``summary.md``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from gait_grid import TARGETS, meets  # noqa: E402

from sb3_gae.sweeps.cell import package_versions  # noqa: E402
from sb3_gae.zoo import recipe_timesteps  # noqa: E402
from sb3_gae.zoo.physics_helper_option import TRAINERS_ENV  # noqa: E402

ENV_ID = "GaeHumanoid-v0"
DOC = ROOT / "docs" / "gae_trpo.md"
START = "<!-- python-line snippet: start -->"
END = "<!-- python-line snippet: end -->"
SEED = re.compile(r"\bseed=0\b")
LEARN = re.compile(r"\.learn\((\d[\d_]*)\)")
#: the README's options of the robot's command (its evaluations)
TRAIN_ARGS = "--eval-freq 500000 --n-eval-envs 5"
#: the two lines: the documented snippet and the README's command
KINDS = ("snippet", "train")
#: the snippet's model file in its folder (``model.save("humanoid")``)
SNIPPET_MODEL = "humanoid.zip"


def snippet(doc: Path = DOC) -> str:
    """The Python code between the page's markers, byte for byte (the body of its one fenced block)."""
    text = doc.read_text(encoding="utf-8")
    if text.count(START) != 1 or text.count(END) != 1:
        raise ValueError(f"{doc}: expected one {START!r} and one {END!r}")
    block = text.split(START, 1)[1].split(END, 1)[0]
    match = re.fullmatch(r"\s*```python\n(.*?)```\s*", block, re.S)
    if match is None:
        raise ValueError(f"{doc}: the snippet markers must hold one ```python block")
    return match.group(1)


def budget(code: str) -> int:
    """The steps the snippet's ``model.learn(N)`` names."""
    found = LEARN.findall(code)
    if len(found) != 1:
        raise ValueError(f"the snippet must call .learn(<integer>) once, found {len(found)}")
    return int(found[0].replace("_", ""))


def program(code: str, seed: int, steps: int, env_id: str = ENV_ID) -> str:
    """The snippet with ``seed=0`` made ``seed=<seed>``, its env id made ``env_id`` and, when ``steps`` differs from
    its budget, that budget."""
    if len(SEED.findall(code)) != 1:
        raise ValueError("the snippet must name seed=0 once (the seed this benchmark substitutes)")
    if code.count(f'"{ENV_ID}"') != 1:
        raise ValueError(f'the snippet must name "{ENV_ID}" once (the env id this benchmark substitutes)')
    code = SEED.sub(f"seed={seed}", code).replace(f'"{ENV_ID}"', f'"{env_id}"')
    if steps != budget(code):
        code = LEARN.sub(f".learn({steps})", code)
    return code


def train_command(seed: int, folder: Path, steps: int | None, extra: list[str], env_id: str = ENV_ID) -> list[str]:
    """``sb3-gae train --algo gae_trpo --env ENV_ID --seed S -f FOLDER`` (``-n``, ``extra``)."""
    command = ["sb3-gae", "train", "--algo", "gae_trpo", "--env", env_id, "--seed", str(seed), "-f", str(folder)]
    if steps is not None:
        command += ["-n", str(steps)]
    return command + extra


def timed(argv: list[str], cwd: Path, log: Path) -> float:
    """Run ``argv`` in ``cwd`` (output in ``log``); its wall time in seconds."""
    start = time.perf_counter()
    with open(log, "w", encoding="utf-8") as out:
        done = subprocess.run(argv, cwd=cwd, stdout=out, stderr=subprocess.STDOUT, check=False)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{shlex.join(argv)} exited with {done.returncode}; its output: {log}")
    return wall


def train(kind: str, seed: int, args: argparse.Namespace, code: str) -> tuple[Path, dict[str, Any]]:
    """Train one run (or find it trained): its folder and ``trained.json`` (wall time, command)."""
    folder = args.out / "runs" / f"{kind}_seed{seed}"
    marker = folder / "trained.json"
    if marker.exists():
        return folder, json.loads(marker.read_text())
    if folder.exists():
        shutil.rmtree(folder)  # an unfinished run of this script: from scratch
    folder.mkdir(parents=True)
    if kind == "snippet":
        source = program(code, seed, args.steps, args.env)
        argv = [sys.executable, "-c", source]
        record: dict[str, Any] = {"program": source}
    else:
        steps = None if args.steps == recipe_timesteps(args.env) else args.steps
        command = train_command(seed, folder / "logs", steps, shlex.split(args.train_args), args.env)
        argv = [sys.executable, "-m", "sb3_gae", *command[1:]]
        record = {"command": shlex.join(command)}
    print(f"{kind} seed {seed}: training ({record.get('command') or 'the snippet'})", flush=True)
    record["wall_s"] = timed(argv, folder, folder / "output.log")
    marker.write_text(json.dumps(record, indent=1) + "\n")
    return folder, record


def model_files(kind: str, folder: Path, env_id: str = ENV_ID) -> dict[str, Any]:
    """What ``gait_report.evaluate`` needs: the snippet's zip alone, or the command's run folder's model and statistics."""
    from gait_report import find_files

    from sb3_gae.zoo.runs import run_folders

    if kind == "snippet":
        return {"env": env_id, "env_kwargs": {}, "model": folder / SNIPPET_MODEL, "vecnormalize": None}
    found = run_folders(str(folder / "logs"), "gae_trpo", env_id)
    if not found:
        raise FileNotFoundError(f"no run folder of gae_trpo/{env_id} in {folder / 'logs'}")
    return find_files(Path(found[-1]))


def run(kind: str, seed: int, args: argparse.Namespace, code: str) -> dict[str, Any]:
    """One run's result (``--out``/``<kind>_seed<seed>.json``): read back, or trained and evaluated now."""
    from gait_report import evaluate

    path = args.out / f"{kind}_seed{seed}.json"
    if path.exists():
        done = json.loads(path.read_text())
        if done["steps"] != args.steps:
            raise SystemExit(f"{path} is a run of {done['steps']} steps, not --steps {args.steps}: use another --out")
        return done
    folder, trained = train(kind, seed, args, code)
    evaluation, _ = evaluate(model_files(kind, folder, args.env), args.episodes, every=0, width=64, height=48)
    mean = evaluation["mean"]
    result = {"kind": kind, "env": args.env, "seed": seed, "steps": args.steps, **trained}
    result["episodes"] = evaluation["episodes"]
    result["mean"] = mean
    result["meets_target"] = meets(mean["length"], mean["forward_speed"], TARGETS[args.env])
    result["versions"] = package_versions()
    result["hardware"] = {"machine": platform.machine(), "platform": platform.platform(), "cpus": os.cpu_count()}
    path.write_text(json.dumps(result, indent=1) + "\n")
    return result


def table(
    results: dict[tuple[str, int], dict[str, Any]], seeds: list[int], env_id: str = ENV_ID, kinds: tuple[str, ...] = KINDS
) -> str:
    """Wall time, episode length and forward speed of the snippet and the command (those run), per seed."""
    length, speed = TARGETS[env_id]
    names = {"snippet": "snippet", "train": "`sb3-gae train`"}
    header = ["seed"] + [f"{names[kind]}: {column}" for kind in kinds for column in ("wall s", "length", "m/s")]
    lines = [
        f"{env_id}, deterministic episodes of each final model; target ≥ {length:.0f} steps at ≥ {speed:g} m/s (✓)",
        "",
        "| " + " | ".join(header) + " |",
        "|" + " --- |" * len(header),
    ]
    for seed in seeds:
        row = [str(seed)]
        for kind in kinds:
            result = results[(kind, seed)]
            tick = " ✓" if result["meets_target"] else ""
            mean = result["mean"]
            row += [f"{result['wall_s']:.0f}", f"{mean['length']:.0f}", f"{mean['forward_speed']:.2f}{tick}"]
        lines.append("| " + " | ".join(row) + " |")
    for kind in kinds:
        met = sum(results[(kind, seed)]["meets_target"] for seed in seeds)
        lines.append(f"\n{kind}: the target met on {met} of {len(seeds)} seeds")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    code = snippet()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default=ENV_ID, choices=sorted(TARGETS), help=f"the robot (default: {ENV_ID})")
    parser.add_argument("--steps", type=int, help="training steps (default: the env's zoo budget, the snippet's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=10, help="deterministic evaluation episodes per run")
    parser.add_argument("--out", type=Path, help="default: results/python_line (results/python_line_tars for TARS)")
    parser.add_argument(
        "--train-args", default=TRAIN_ARGS, help=f"options appended to the sb3-gae train command (default: {TRAIN_ARGS})"
    )
    parser.add_argument("--jobs", type=int, default=1, help="runs trained at once, in separate processes (1 or 2)")
    parser.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS), help="which lines to run (default: both)")
    args = parser.parse_args(argv)
    if args.steps is None:
        args.steps = recipe_timesteps(args.env)
    if args.out is None:
        args.out = HERE / "results" / ("python_line" if args.env == ENV_ID else "python_line_tars")
    args.out = args.out.resolve()  # each run starts in its own folder: -f and the logs must not be relative
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if len(set(args.seeds)) != len(args.seeds) or min(args.seeds) < 0:
        parser.error(f"--seeds must be distinct non-negative integers, got {args.seeds}")
    if args.jobs not in (1, 2):
        parser.error(f"--jobs must be 1 or 2, got {args.jobs}")
    args.out.mkdir(parents=True, exist_ok=True)
    keys = [(kind, seed) for seed in args.seeds for kind in KINDS if kind in args.kinds]
    if args.jobs == 1:
        results = {key: run(*key, args, code) for key in keys}
    else:
        os.environ[TRAINERS_ENV] = str(args.jobs)
        with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {key: pool.submit(run, *key, args, code) for key in keys}
            results = {key: future.result() for key, future in futures.items()}
    text = table(results, args.seeds, args.env, tuple(k for k in KINDS if k in args.kinds))
    (args.out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
