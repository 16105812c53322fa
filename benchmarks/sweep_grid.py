"""
The grid of a sweep and its cells: reading a grid file (data only), the whole definition of a cell and its id,
and running one cell as an ``sb3-gae train --resume`` run of a generated zoo configuration.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import os
import platform
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_gae.zoo import ZooConfigError, algo_class

GRID_KEYS = {
    "name",
    "envs",
    "env_kwargs",
    "n_timesteps",
    "seeds",
    "variants",
    "n_envs",
    "torch_threads",
    "eval",
    "summary_metric",
    "checkpoint_freq",
    "baseline",
}
VARIANT_KEYS = {"label", "algo", "params", "env_params", "seeds"}
#: zoo keys whose value would name code to import (wrappers, callbacks) or a string rl-zoo3 evaluates
CODE_KEYS = {"env_wrapper", "vec_env_wrapper", "callback", "replay_buffer_class"}
EVALUATED_KEYS = {"policy_kwargs", "replay_buffer_kwargs", "monitor_kwargs", "normalize"}
#: default steps between checkpoints of a cell
CHECKPOINT_FREQ = 100_000


def _check_data(where: str, value: Any) -> None:
    """Plain YAML data only: numbers, strings, booleans, None, lists and mappings with identifier keys."""
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str) or not key.isidentifier():
                raise ValueError(f"{where}: key {key!r} must be a Python identifier (letters, digits, _)")
            _check_data(f"{where}.{key}", item)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_data(f"{where}[{i}]", item)
    elif not (value is None or isinstance(value, (bool, int, float, str))):
        raise ValueError(f"{where}: {value!r} is not plain data")


def _check_params(where: str, params: Any) -> None:
    if not isinstance(params, dict):
        raise ValueError(f"{where}: params must be a mapping, got {params!r}")
    _check_data(where, params)
    for key, value in params.items():
        if key in CODE_KEYS:
            raise ValueError(f"{where}.{key}: names Python code to import; a grid holds data only")
        if key in EVALUATED_KEYS and isinstance(value, str):
            raise ValueError(f"{where}.{key}: rl-zoo3 would evaluate this string as Python; give a mapping or a boolean")
        if key == "policy" and (not isinstance(value, str) or "." in value):
            raise ValueError(f"{where}.policy: a policy alias such as 'MlpPolicy', got {value!r}")


def _check_env_params(where: str, env_params: Any, envs: list[str]) -> None:
    """``env_params``: for some of the grid's envs, parameters on top of ``params`` (checked as ``params``)."""
    if not isinstance(env_params, dict):
        raise ValueError(f"{where}: a mapping from env ids to params, got {env_params!r}")
    for env, params in env_params.items():
        if env not in envs:
            raise ValueError(f"{where}: {env!r} is not one of the grid's envs {envs}")
        _check_params(f"{where}.{env}", params)


def load_grid(path: str | os.PathLike[str]) -> dict[str, Any]:
    """
    Read a grid file with ``yaml.safe_load`` and check it is data only.

    :raises ValueError: naming the file and the offending key
    """
    with open(path, encoding="utf-8") as handle:
        grid = yaml.safe_load(handle)
    if not isinstance(grid, dict):
        raise ValueError(f"{path}: a grid file is a YAML mapping")
    unknown = set(grid) - GRID_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; allowed: {sorted(GRID_KEYS)}")
    for key in ("n_timesteps", "envs", "variants"):
        if key not in grid:
            raise ValueError(f"{path}: missing the key {key!r}")
    if isinstance(grid["n_timesteps"], bool) or not isinstance(grid["n_timesteps"], (int, float)) or grid["n_timesteps"] <= 0:
        raise ValueError(f"{path}: n_timesteps must be a positive number, got {grid['n_timesteps']!r}")
    for i, variant in enumerate(grid["variants"]):
        bad = set(variant) - VARIANT_KEYS
        if bad or "algo" not in variant or "label" not in variant:
            raise ValueError(
                f"{path}: variants[{i}] needs 'label' and 'algo' (and optional 'params', 'env_params', 'seeds'), "
                f"got {sorted(variant)}"
            )
        if not re.fullmatch(r"(zoo:)?[A-Za-z_][A-Za-z0-9_]*", str(variant["algo"])):
            raise ValueError(f"{path}: variants[{i}].algo must be an algorithm name, got {variant['algo']!r}")
        if variant["algo"] != "random":  # the uniform-random baseline is the one name outside the registry
            try:
                algo_class(str(variant["algo"]).removeprefix("zoo:"))
            except ZooConfigError as err:
                raise ValueError(f"{path}: variants[{i}].algo: {err}") from None
        _check_params(f"{path}: variants[{i}].params", variant.get("params") or {})
        if "seeds" in variant:
            _seed_list(f"{path}: variants[{i}].seeds", variant["seeds"])
        _check_env_params(f"{path}: variants[{i}].env_params", variant.get("env_params") or {}, grid["envs"])
    labels = [str(variant["label"]) for variant in grid["variants"]]
    if len(set(labels)) != len(labels):
        raise ValueError(f"{path}: variant labels must be unique, got {labels}")
    if "baseline" in grid and grid["baseline"] not in labels:
        raise ValueError(f"{path}: baseline must be one of the variant labels {labels}, got {grid['baseline']!r}")
    _check_data(f"{path}: env_kwargs", grid.get("env_kwargs") or {})
    _check_data(f"{path}: eval", grid.get("eval") or {})
    return grid


@dataclass(frozen=True)
class Cell:
    """One training run of the grid: everything that decides its result is in :attr:`definition`."""

    env: str
    label: str
    algo: str
    params: dict[str, Any] = field(hash=False)
    seed: int
    n_timesteps: int
    n_envs: int | None
    env_kwargs: dict[str, Any] = field(hash=False)
    eval: dict[str, Any] = field(hash=False)

    @property
    def definition(self) -> dict[str, Any]:
        return {
            "env": self.env,
            "algo": self.algo,
            "params": self.params,
            "seed": self.seed,
            "n_timesteps": self.n_timesteps,
            "n_envs": self.n_envs,
            "env_kwargs": self.env_kwargs,
            "eval": self.eval,
        }

    @property
    def cell_id(self) -> str:
        slug = re.sub(r"[^A-Za-z0-9_.=-]+", "_", f"{self.env}__{self.label}__seed{self.seed}")
        digest = hashlib.sha1(json.dumps(self.definition, sort_keys=True).encode()).hexdigest()
        return f"{slug}__{digest[:12]}"


def _seed_list(where: str, seeds: Any) -> list[int]:
    """A grid's or a variant's ``seeds``: a count ``n`` (seeds ``0 .. n-1``) or a list of integers."""
    if isinstance(seeds, int) and not isinstance(seeds, bool) and seeds > 0:
        return list(range(seeds))
    if isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        return [int(s) for s in seeds]
    raise ValueError(f"{where}: a positive count or a non-empty list of integer seeds, got {seeds!r}")


def cells(grid: dict[str, Any]) -> list[Cell]:
    """
    The grid's cells, seed-major: a sweep stopped half-way has every variant at (nearly) the same number of seeds.
    A variant's own ``seeds`` replaces the grid's for that variant (e.g. fewer seeds for a slow baseline).
    """
    grid_seeds = _seed_list("seeds", grid.get("seeds", 1))
    variant_seeds = [_seed_list("seeds", v["seeds"]) if "seeds" in v else grid_seeds for v in grid["variants"]]
    extra = sorted({seed for seeds in variant_seeds for seed in seeds} - set(grid_seeds))
    seed_list = grid_seeds + extra
    n_envs = grid.get("n_envs")
    return [
        Cell(
            env=env,
            label=v["label"],
            algo=v["algo"],
            params={**(v.get("params") or {}), **((v.get("env_params") or {}).get(env) or {})},
            seed=seed,
            n_timesteps=int(grid["n_timesteps"]),
            n_envs=None if n_envs is None else int(n_envs),
            env_kwargs=dict(grid.get("env_kwargs") or {}),
            eval=dict(grid.get("eval") or {}),
        )
        for seed in seed_list
        for env in grid["envs"]
        for v, seeds in zip(grid["variants"], variant_seeds, strict=True)
        if seed in seeds
    ]


# --------------------------------------------------------------------------------------------------- results


def result_path(out: Path, cell_id: str) -> Path:
    return out / "runs" / f"{cell_id}.json"


def finished(out: Path) -> set[str]:
    runs = out / "runs"
    return {p.stem for p in runs.glob("*.json")} if runs.exists() else set()


def write_result(out: Path, result: dict[str, Any]) -> bool:
    """
    Write a result file whole (temporary file, then a hard link that fails if the result exists).

    :return: False when the cell already had a result (that one is kept: a duplicate never overwrites it)
    """
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    tmp = runs / f".{result['cell_id']}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(result, indent=1))
    try:
        os.link(tmp, result_path(out, result["cell_id"]))
        return True
    except FileExistsError:
        return False
    finally:
        tmp.unlink()


# ---------------------------------------------------------------------------------------------- one cell


def zoo_entry(cell: Cell) -> dict[str, Any]:
    """
    The zoo configuration entry of a cell, as data: for ``zoo:<algo>`` the zoo's own entry for the env (sb3-gae's
    YAML, else rl-zoo3's), otherwise only ``policy: MlpPolicy`` (the algorithm's defaults); then the grid's budget,
    ``n_envs``, ``env_kwargs`` and the variant's parameters on top.
    """
    algo = cell.algo.removeprefix("zoo:")
    entry: dict[str, Any] = {"policy": "MlpPolicy"}
    if cell.algo.startswith("zoo:"):
        entry = _zoo_base_entry(algo, cell.env)
    entry["n_timesteps"] = cell.n_timesteps
    if cell.n_envs is not None:
        entry["n_envs"] = cell.n_envs
    if cell.env_kwargs:
        entry["env_kwargs"] = {**(entry.get("env_kwargs") or {}), **cell.env_kwargs}
    entry.update(cell.params)
    return entry


def _zoo_base_entry(algo: str, env: str) -> dict[str, Any]:
    import rl_zoo3

    from sb3_gae.zoo import default_config, load_hyperparams_file

    path = default_config(algo, env) or Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml"
    entries = load_hyperparams_file(path)
    if env not in entries and "default" not in entries:
        raise ValueError(f"{path} has no entry for {env}")
    return dict(entries.get(env, entries.get("default")))  # type: ignore[arg-type]


def _die_with_parent() -> None:
    """In a child, before exec: get SIGKILL when the parent dies (Linux), so no training outlives its worker."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def child_preexec() -> Any:
    return _die_with_parent if sys.platform.startswith("linux") else None


class CellFailed(RuntimeError):
    """A cell's training exited with an error; the message holds the end of its output."""


_MISSING = object()


def changed_keys(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The keys whose values differ between two zoo entries (or that only one of them has)."""
    return sorted(k for k in old.keys() | new.keys() if old.get(k, _MISSING) != new.get(k, _MISSING))


def stale_results(grid: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, list[str]]:
    """
    The finished cells whose recorded zoo entry is not the one the cell would run with today, each with the keys
    that changed. A ``zoo:<algo>`` cell's id hashes the grid's definition, not the zoo file it reads, so a changed
    zoo entry keeps the id: this is how the change is seen. Results recorded without an entry are not judged.
    """
    by_id = {c.cell_id: c for c in cells(grid)}
    stale = {}
    for result in results:
        cell = by_id.get(result["cell_id"])
        if cell is not None and "zoo_entry" in result:
            keys = changed_keys(result["zoo_entry"], zoo_entry(cell))
            if keys:
                stale[cell.cell_id] = keys
    return stale


def warn_stale(grid: dict[str, Any], results: list[dict[str, Any]]) -> None:
    """Print one warning per finished cell of :func:`stale_results` (what ``report`` and ``gait_grid`` say)."""
    for cell_id, keys in stale_results(grid, results).items():
        print(f"warning: {cell_id} ran with another zoo entry than today's (changed: {', '.join(keys)})")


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
    from sb3_gae.checkpoints import last_checkpoint, run_dirs

    # a checkpoint that `sb3-gae train --resume` would continue from
    if conf.exists() and any(last_checkpoint(d) for d in run_dirs(str(folder), algo, cell.env)):
        before = (yaml.safe_load(conf.read_text()) or {}).get(cell.env, {})
        keys = changed_keys(before, entry)
        if keys:
            raise CellFailed(
                f"{folder} has a checkpoint made with another zoo entry for {cell.env} (changed: {', '.join(keys)}); "
                "remove the folder to run the cell again from the start"
            )
    conf.write_text(yaml.safe_dump({cell.env: entry}, sort_keys=True))
    command = [
        sys.executable, "-m", "sb3_gae", "train", "--algo", algo, "--env", cell.env, "--seed", str(cell.seed),
        "-f", str(folder), "-conf", str(conf), "--num-threads", str(int(grid.get("torch_threads", 1))),
        "--device", "cpu", "--save-freq", str(int(grid.get("checkpoint_freq", CHECKPOINT_FREQ))), "--resume",
        "--eval-freq", str(int(cell.eval.get("freq", 25000))) if cell.eval else "-1",
    ]  # fmt: skip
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
    from sb3_gae.checkpoints import run_dirs

    found = run_dirs(str(folder), cell.algo.removeprefix("zoo:"), cell.env)
    if not found:
        raise CellFailed(f"sb3-gae train wrote no run folder under {folder}")
    return Path(found[-1])


def zoo_curve(cell: Cell, run_dir: Path) -> list[dict[str, Any]]:
    """Per-iteration rows (``curve.jsonl``); with evaluations, one row per evaluation as the peer sweeps plot."""
    from sb3_gae.checkpoints import CURVE_FILE, read_curve

    rows = read_curve(run_dir / CURVE_FILE)
    evaluations = run_dir / "evaluations.npz"
    if not cell.eval or not evaluations.exists():
        return rows
    with np.load(evaluations) as data:
        steps, results = data["timesteps"], data["results"]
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
    from sb3_gae.checkpoints import CurveCallback, read_curve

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

        self.env, self.n_steps, self.num_timesteps = env, n_steps, 0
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
        "versions": _versions(),
        "hardware": {"machine": platform.machine(), "platform": platform.platform(), "cpus": os.cpu_count()},
        "command": " ".join(sys.argv),
    }
    write_result(out, result)
    for checkpoint in run_dir.glob("rl_model_*") if run_dir is not None else []:
        checkpoint.unlink()  # the cell is done: its checkpoints are not needed any more (the final model stays)
    return result


def _versions() -> dict[str, str]:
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
