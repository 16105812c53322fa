"""
One cell of a sweep, run: an ``sb3-gae train --resume`` run of its generated zoo configuration (or the uniform-random
baseline), its learning curve read back, and its result written once to ``OUT/runs/<cell id>.json``.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_gae.sweeps.grid import CHECKPOINT_FREQ, Cell, changed_keys, zoo_entry
from sb3_gae.sweeps.results import write_result


def _die_with_parent() -> None:
    """In a child, before exec: get SIGKILL when the parent dies (Linux), so no training outlives its worker."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def child_preexec() -> Any:
    return _die_with_parent if sys.platform.startswith("linux") else None


class CellFailed(RuntimeError):
    """A cell's training exited with an error; the message holds the end of its output."""


def train_command(cell: Cell, grid: dict[str, Any], folder: Path) -> list[str]:
    """
    The ``sb3-gae train`` command of a cell, after writing its ``conf.yml``.

    :raises CellFailed: when the folder holds a checkpoint made with another zoo entry (the zoo file changed
        since the cell started): resuming it would mix two configurations in one run
    """
    algo = cell.algo.removeprefix("zoo:")
    conf = folder / "conf.yml"
    folder.mkdir(parents=True, exist_ok=True)
    entry = zoo_entry(cell)
    from sb3_gae.zoo.checkpoint_files import last_checkpoint
    from sb3_gae.zoo.runs import run_folders

    # a checkpoint that `sb3-gae train --resume` would continue from
    if conf.exists() and any(last_checkpoint(d) for d in run_folders(str(folder), algo, cell.env)):
        before = (yaml.safe_load(conf.read_text()) or {}).get(cell.env, {})
        keys = changed_keys(before, entry)
        if keys:
            raise CellFailed(
                f"{folder} has a checkpoint made with another zoo entry for {cell.env} (changed: {', '.join(keys)}); "
                "remove the folder to run the cell again from the start"
            )
    conf.write_text(yaml.safe_dump({cell.env: entry}, sort_keys=True))
    command = [sys.executable, "-m", "sb3_gae", "train", "--algo", algo, "--env", cell.env]
    command += ["--seed", str(cell.seed), "-f", str(folder), "-conf", str(conf)]
    command += ["--num-threads", str(int(grid.get("torch_threads", 1))), "--device", "cpu"]
    command += ["--save-freq", str(int(grid.get("checkpoint_freq", CHECKPOINT_FREQ))), "--resume"]
    command += ["--eval-freq", str(int(cell.eval.get("freq", 25000))) if cell.eval else "-1"]
    if cell.eval:
        command += ["--eval-episodes", str(int(cell.eval.get("episodes", 5)))]
    return command


def run_train(cell: Cell, grid: dict[str, Any], folder: Path) -> Path:
    """Run (or resume) the cell's ``sb3-gae train``; :return: its run folder."""
    log = folder / "train.log"
    folder.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as handle:
        proc = subprocess.run(
            train_command(cell, grid, folder), stdout=handle, stderr=subprocess.STDOUT, preexec_fn=child_preexec()
        )
    if proc.returncode != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-8:]
        raise CellFailed(f"sb3-gae train exited with {proc.returncode}: " + " | ".join(tail))
    from sb3_gae.zoo.runs import run_folders

    found = run_folders(str(folder), cell.algo.removeprefix("zoo:"), cell.env)
    if not found:
        raise CellFailed(f"sb3-gae train wrote no run folder under {folder}")
    return Path(found[-1])


def zoo_curve(cell: Cell, run_dir: Path) -> list[dict[str, Any]]:
    """Per-iteration rows (``curve.jsonl``); with evaluations, one row per evaluation as the peer sweeps plot."""
    from sb3_gae.zoo.checkpoints import CURVE_FILE, read_curve

    rows = read_curve(run_dir / CURVE_FILE)
    evaluations = run_dir / "evaluations.npz"
    if not cell.eval or not evaluations.exists():
        return rows
    with np.load(evaluations) as data:
        steps = data["timesteps"]
        results = data["results"]
    steps_done = np.array([r["timesteps"] for r in rows], dtype=float)
    walls = np.array([r["wall_s"] for r in rows], dtype=float)
    curve = []
    for i, (timestep, result) in enumerate(zip(steps, results, strict=True)):
        before = [r for r in rows if r["timesteps"] <= timestep]
        curve.append(
            {
                "iteration": i + 1,
                "timesteps": int(timestep),
                "wall_s": float(np.interp(timestep, steps_done, walls)) if rows else float("nan"),
                "eval_return_mean": float(np.mean(result)),
                "eval_return_std": float(np.std(result)),
                "return_mean": before[-1]["return_mean"] if before else float("nan"),
                "episodes": int(sum(r["episodes"] for r in before)),
            }
        )
    return curve


def run_random(cell: Cell, folder: Path) -> list[dict[str, Any]]:
    """The reference level of a task: uniform random actions, with the learners' per-iteration rows."""
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_gae  # noqa: F401  (registers the paper's robots)
    from sb3_gae.zoo.checkpoints import CurveCallback, read_curve

    env_kwargs = dict(cell.env_kwargs)
    max_steps = env_kwargs.pop("max_episode_steps", None)
    venv = make_vec_env(
        lambda: gym.make(cell.env, max_episode_steps=max_steps, **env_kwargs), n_envs=cell.n_envs or 1, seed=cell.seed
    )
    path = folder / "curve.jsonl"
    folder.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)  # a random cell is cheap: it always starts over
    RandomPolicy(venv, n_steps=int(cell.params.get("n_steps", 2048)), seed=cell.seed).learn(
        cell.n_timesteps, CurveCallback(path)
    )
    venv.close()
    return read_curve(path)


class RandomPolicy:
    """Uniform random actions with the learners' per-iteration bookkeeping."""

    def __init__(self, env: Any, n_steps: int = 2048, seed: int = 0):
        import types

        self.env = env
        self.n_steps = n_steps
        self.num_timesteps = 0
        self.logger = types.SimpleNamespace(name_to_value={})
        env.action_space.seed(seed)

    def get_env(self) -> Any:
        return self.env

    def learn(self, total_timesteps: int, callback: Any) -> RandomPolicy:
        callback.init_callback(self)
        callback.on_training_start(locals(), globals())
        self.env.reset()
        n_envs = self.env.num_envs
        while self.num_timesteps < total_timesteps:
            callback.on_rollout_start()
            for _ in range(self.n_steps):
                actions = np.stack([self.env.action_space.sample() for _ in range(n_envs)])
                _, _, _, infos = self.env.step(actions)
                self.num_timesteps += n_envs
                callback.update_locals({"infos": infos})
                callback.on_step()
            callback.on_rollout_end()
        callback.on_training_end()
        return self


def configured_entry(cell: Cell, folder: Path) -> dict[str, Any]:
    """
    The zoo entry the cell's training read: its ``conf.yml``, written when the run (or its first attempt) started.
    The zoo file may have changed during a long run. Reading it again at the end would record an entry the run
    never used. Without a ``conf.yml`` (a random-policy cell), it is the entry as of now.
    """
    conf = folder / "conf.yml"
    if conf.exists():
        entry = (yaml.safe_load(conf.read_text()) or {}).get(cell.env)
        if isinstance(entry, dict):
            return entry
    return zoo_entry(cell)


def run_cell(cell: Cell, grid: dict[str, Any], out: Path) -> dict[str, Any]:
    """
    Train one cell (continuing its checkpoint when an earlier attempt was stopped) and write its result.

    :return: the result
    :raises CellFailed: when the training fails
    """
    start = time.perf_counter()
    folder = out / "cells" / cell.cell_id
    with open(out / "started.log", "a", encoding="utf-8") as log:  # audit trail: one line per attempt started
        log.write(f"{cell.cell_id} pid={os.getpid()} host={platform.node()} t={time.time():.3f}\n")
    run_dir = None
    if cell.algo == "random":
        curve = run_random(cell, folder)
    else:
        run_dir = run_train(cell, grid, folder)
        curve = zoo_curve(cell, run_dir)
    if not curve or (curve[-1]["timesteps"] < cell.n_timesteps and not cell.eval):
        raise CellFailed(f"the run ended at {curve[-1]['timesteps'] if curve else 0} of {cell.n_timesteps} steps")
    result = {
        "cell_id": cell.cell_id,
        "definition": cell.definition,
        "env": cell.env,
        "label": cell.label,
        "algo": cell.algo,
        "params": cell.params,
        "seed": cell.seed,
        "n_timesteps": cell.n_timesteps,
        "zoo_entry": configured_entry(cell, folder),  # what the run was configured with (see stale_results)
        "wall_s": float(curve[-1]["wall_s"]) if curve else time.perf_counter() - start,
        "curve": curve,
        "versions": package_versions(),
        "hardware": {"machine": platform.machine(), "platform": platform.platform(), "cpus": os.cpu_count()},
        "command": " ".join(sys.argv),
    }
    write_result(out, result)
    for checkpoint in run_dir.glob("rl_model_*") if run_dir is not None else []:
        checkpoint.unlink()  # the cell is done: its checkpoints are not needed any more (the final model stays)
    return result


def package_versions() -> dict[str, str]:
    """The packages a cell's numbers depend on (the physics and the numerics included), and Python."""
    from importlib.metadata import PackageNotFoundError, version

    import sb3_gae

    found = {"sb3_gae": sb3_gae.__version__}
    for name in ("stable_baselines3", "sb3_contrib", "torch", "gymnasium", "mujoco", "numpy", "numba"):
        try:
            found[name] = version(name.replace("_", "-"))
        except PackageNotFoundError:
            found[name] = "not installed"
    found["python"] = platform.python_version()
    return found
