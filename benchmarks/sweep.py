"""
A resumable grid of training runs: (env, variant, seed) cells, where a variant is an algorithm with its
hyperparameters (for example GAETRPO at one λ). Every finished run is written to ``OUT/runs/<cell>.json``
at once (learning curve per iteration, wall time, versions, hardware, command), so a killed sweep,
restarted, loses no finished run and repeats none.

    python benchmarks/sweep.py run benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3 --workers 2
    python benchmarks/sweep.py report benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3

Past one machine, give every machine the same command with a shared Optuna storage: the grid becomes an
Optuna study (a ``GridSampler`` over the cell ids, every cell enqueued once by the machine that creates
the study) and each worker pops the next waiting cell atomically from the storage, so no cell runs twice:

    python benchmarks/sweep.py run GRID --out /shared/disk/fig3 --storage journal:/shared/disk/fig3.journal
    python benchmarks/sweep.py run GRID --out /shared/disk/fig3 --storage postgresql://user@host/db

Grid files are YAML (read with ``yaml.safe_load``)::

    name: fig3_cartpole
    envs: [CartPole-v1]
    env_kwargs: {max_episode_steps: 1000}
    n_timesteps: 50000
    seeds: 21                    # or a list
    variants:
      - {label: "lambda=0.96", algo: gae_trpo, params: {gae_lambda: 0.96, n_steps: 1000}}
      - {label: "no value function", algo: gae_trpo, params: {advantage_estimator: no_value_function}}
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import os
import platform
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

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
}
VARIANT_KEYS = {"label", "algo", "params"}


@dataclass(frozen=True)
class Cell:
    env: str
    label: str
    algo: str
    params: dict[str, Any] = field(hash=False)
    seed: int

    @property
    def cell_id(self) -> str:
        slug = re.sub(r"[^A-Za-z0-9_.=-]+", "_", f"{self.env}__{self.label}__seed{self.seed}")
        digest = hashlib.sha1(json.dumps([self.env, self.algo, self.params, self.seed], sort_keys=True).encode()).hexdigest()
        return f"{slug}__{digest[:8]}"


def load_grid(path: str | os.PathLike) -> dict[str, Any]:
    with open(path, encoding="utf-8") as handle:
        grid = yaml.safe_load(handle)
    if not isinstance(grid, dict):
        raise ValueError(f"{path}: a grid file is a YAML mapping")
    unknown = set(grid) - GRID_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; allowed: {sorted(GRID_KEYS)}")
    for i, variant in enumerate(grid.get("variants", [])):
        bad = set(variant) - VARIANT_KEYS
        if bad or "algo" not in variant or "label" not in variant:
            raise ValueError(f"{path}: variants[{i}] needs 'label' and 'algo' (and optional 'params'), got {sorted(variant)}")
    return grid


def cells(grid: dict[str, Any]) -> list[Cell]:
    seeds = grid.get("seeds", 1)
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    # seed-major order: a sweep stopped half-way has every variant at (nearly) the same number of seeds
    return [
        Cell(env=env, label=v["label"], algo=v["algo"], params=dict(v.get("params") or {}), seed=seed)
        for seed in seed_list
        for env in grid["envs"]
        for v in grid["variants"]
    ]


class RandomPolicy:
    """Uniform random actions with the learners' per-iteration bookkeeping: the reference level of a task."""

    def __init__(self, env: Any, n_steps: int = 2048, seed: int = 0):
        import types

        self.env, self.n_steps, self.num_timesteps = env, n_steps, 0
        self.logger = types.SimpleNamespace(name_to_value={})
        env.action_space.seed(seed)

    def get_env(self) -> Any:
        return self.env

    def learn(self, total_timesteps: int, callback: Any) -> RandomPolicy:
        callback.init_callback(self)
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
        return self


def make_model(algo: str, env: Any, params: dict[str, Any], seed: int) -> Any:
    if algo == "random":
        return RandomPolicy(env, n_steps=int(params.get("n_steps", 2048)), seed=seed)
    from sb3_contrib import TRPO
    from stable_baselines3 import PPO

    from sb3_gae import GAETRPO

    classes = {"gae_trpo": GAETRPO, "trpo": TRPO, "ppo": PPO}
    if algo not in classes:
        raise ValueError(f"unknown algo {algo!r}; known: {sorted([*classes, 'random'])} and zoo:<any rl-zoo3 algo>")
    params = dict(params)
    policy_kwargs = params.pop("policy_kwargs", None)
    if isinstance(policy_kwargs, dict) and isinstance(policy_kwargs.get("activation_fn"), str):
        import torch.nn as nn

        policy_kwargs = {**policy_kwargs, "activation_fn": getattr(nn, policy_kwargs["activation_fn"])}
    if policy_kwargs is not None:
        params["policy_kwargs"] = policy_kwargs
    return classes[algo]("MlpPolicy", env, seed=seed, device="cpu", **params)


def run_zoo_cell(cell: Cell, grid: dict[str, Any], out: Path) -> list[dict[str, float]]:
    """
    Train one cell through rl-zoo3's own machinery (``sb3-gae train --algo ALGO``, the zoo settings of
    ``zoo_hyperparams/`` or rl-zoo3's), and read back its periodic evaluations (``evaluations.npz``) and
    its training episodes (``*.monitor.csv``): one curve row per evaluation.
    """
    import subprocess

    algo = cell.algo.split(":", 1)[1]
    folder = out / "zoo" / cell.cell_id
    if folder.exists():  # a half-finished earlier attempt of this cell: start it again from scratch
        import shutil

        shutil.rmtree(folder)
    eval_cfg = grid.get("eval") or {}
    command = [
        sys.executable, "-m", "sb3_gae", "train", "--algo", algo, "--env", cell.env, "--seed", str(cell.seed),
        "-f", str(folder), "-n", str(int(grid["n_timesteps"])), "--num-threads", str(int(grid.get("torch_threads", 1))),
        "--eval-freq", str(int(eval_cfg.get("freq", 25000))), "--eval-episodes", str(int(eval_cfg.get("episodes", 5))),
        "--device", "cpu",
    ]  # fmt: skip
    for key, value in cell.params.items():
        command += ["-params", f"{key}:{value!r}"]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    run_dirs = sorted((folder / algo).glob(f"{cell.env}_*"))
    if not run_dirs:
        raise RuntimeError(f"sb3-gae train wrote no run folder under {folder / algo}")
    run_dir = run_dirs[-1]
    evaluations = np.load(run_dir / "evaluations.npz")
    # training episodes, all envs: (cumulative steps, wall time) to place each evaluation in wall time
    steps, walls, returns = [], [], []
    for monitor in sorted(run_dir.glob("*.monitor.csv")):
        data = np.genfromtxt(monitor, delimiter=",", skip_header=2, names=["r", "l", "t"], ndmin=1)
        walls.extend(np.atleast_1d(data["t"]).tolist())
        steps.extend(np.atleast_1d(data["l"]).tolist())
        returns.extend(np.atleast_1d(data["r"]).tolist())
    order = np.argsort(walls)
    wall_sorted = np.asarray(walls)[order]
    cum_steps = np.cumsum(np.asarray(steps)[order])
    train_returns = np.asarray(returns)[order]
    curve = []
    for i, (timestep, results) in enumerate(zip(evaluations["timesteps"], evaluations["results"], strict=True)):
        done = cum_steps <= timestep
        recent = train_returns[done][-10:]
        curve.append(
            {
                "iteration": i + 1,
                "timesteps": int(timestep),
                "wall_s": float(np.interp(timestep, cum_steps, wall_sorted)) if cum_steps.size else float("nan"),
                "eval_return_mean": float(np.mean(results)),
                "eval_return_std": float(np.std(results)),
                "return_mean": float(np.mean(recent)) if recent.size else float("nan"),
                "episodes": int(done.sum()),
            }
        )
    return curve


def run_cell(cell: Cell, grid: dict[str, Any], out: Path) -> dict[str, Any]:
    """Train one cell and write its result file atomically; returns the result."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_gae  # noqa: F401  (registers the paper's robots)

    th.set_num_threads(int(grid.get("torch_threads", 1)))
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "started.log", "a", encoding="utf-8") as log:  # audit trail: one line per run started
        log.write(f"{cell.cell_id} pid={os.getpid()} host={platform.node()} t={time.time():.3f}\n")
    env_kwargs = dict(grid.get("env_kwargs") or {})
    max_steps = env_kwargs.pop("max_episode_steps", None)

    def make_env() -> gym.Env:
        return gym.make(cell.env, max_episode_steps=max_steps, **env_kwargs)

    start = time.perf_counter()
    curve: list[dict[str, float]] = []
    if cell.algo.startswith("zoo:"):
        curve = run_zoo_cell(cell, grid, out)
        return _finish(cell, grid, out, curve, start)
    venv = make_vec_env(make_env, n_envs=int(grid.get("n_envs", 1)), seed=cell.seed)
    model = make_model(cell.algo, venv, cell.params, cell.seed)

    class Curve(BaseCallback):
        """One row per iteration: the episodes that ended in its batch."""

        def _on_rollout_start(self) -> None:
            self.returns: list[float] = []
            self.lengths: list[int] = []
            self.terms: dict[str, list[float]] = {}

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
                    self.lengths.append(int(info["episode"]["l"]))
                for key in ("x_velocity", "cost"):
                    if key in info:
                        self.terms.setdefault(key, []).append(float(info[key]))
            return True

        def _on_rollout_end(self) -> None:
            # train() of the previous iteration ran after its rollout: attach its statistics to that row
            if curve:
                curve[-1].update(train_stats(self.model))
            row = {
                "iteration": len(curve) + 1,
                "timesteps": int(self.num_timesteps),
                "wall_s": time.perf_counter() - start,
                "episodes": len(self.returns),
                "return_mean": float(np.mean(self.returns)) if self.returns else float("nan"),
                "length_mean": float(np.mean(self.lengths)) if self.lengths else float("nan"),
            }
            row.update({f"{key}_mean": float(np.mean(values)) for key, values in self.terms.items()})
            curve.append(row)

    model.learn(int(grid["n_timesteps"]), callback=Curve())
    if curve:
        curve[-1].update(train_stats(model))
    venv.close()
    return _finish(cell, grid, out, curve, start)


def _finish(cell: Cell, grid: dict[str, Any], out: Path, curve: list[dict[str, float]], start: float) -> dict[str, Any]:
    import sb3_contrib
    import stable_baselines3
    import torch as th

    import sb3_gae

    result = {
        "cell_id": cell.cell_id,
        "env": cell.env,
        "label": cell.label,
        "algo": cell.algo,
        "params": cell.params,
        "seed": cell.seed,
        "n_timesteps": int(grid["n_timesteps"]),
        "wall_s": time.perf_counter() - start,
        "curve": curve,
        "versions": {
            "sb3_gae": sb3_gae.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "sb3_contrib": sb3_contrib.__version__,
            "torch": th.__version__,
            "python": platform.python_version(),
        },
        "hardware": {"machine": platform.machine(), "platform": platform.platform(), "cpus": os.cpu_count()},
        "command": " ".join(sys.argv),
    }
    write_result(out, result)
    return result


TRAIN_KEYS = (
    "explained_variance",
    "explained_variance_after",
    "value_loss",
    "value_loss_after",
    "vf_constraint",
    "kl_divergence_loss",
    "is_line_search_success",
)


def train_stats(model: Any) -> dict[str, float]:
    values = model.logger.name_to_value
    return {key: float(values[f"train/{key}"]) for key in TRAIN_KEYS if f"train/{key}" in values}


def write_result(out: Path, result: dict[str, Any]) -> None:
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    tmp = runs / f".{result['cell_id']}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, runs / f"{result['cell_id']}.json")  # atomic: a result file is whole or absent


def finished(out: Path) -> set[str]:
    runs = out / "runs"
    return {p.stem for p in runs.glob("*.json")} if runs.exists() else set()


def _worker(args: tuple[Cell, dict[str, Any], str]) -> str:
    cell, grid, out = args
    run_cell(cell, grid, Path(out))
    return cell.cell_id


def run_local(grid: dict[str, Any], out: Path, workers: int) -> int:
    todo = [c for c in cells(grid) if c.cell_id not in finished(out)]
    total = len(cells(grid))
    done = total - len(todo)
    print(f"sweep {grid.get('name', '')}: {total} runs, {done} already finished, {len(todo)} to go, {workers} worker(s)")
    start = time.perf_counter()
    jobs = [(c, grid, str(out)) for c in todo]
    if workers <= 1:
        iterator: Any = map(_worker, jobs)
        pool = None
    else:
        pool = mp.get_context("spawn").Pool(workers)
        iterator = pool.imap_unordered(_worker, jobs)
    try:
        for n, cell_id in enumerate(iterator, start=1):
            elapsed = time.perf_counter() - start
            eta = elapsed / n * (len(todo) - n)
            print(f"[{done + n}/{total}] {cell_id}  elapsed {elapsed:.0f} s, ETA {eta:.0f} s", flush=True)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    return 0


def _storage(url: str) -> Any:
    import optuna

    if url.startswith("journal:"):
        path = url[len("journal:") :]
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(path))
    return optuna.storages.RDBStorage(url)


def run_distributed(grid: dict[str, Any], out: Path, storage_url: str, study_name: str | None = None) -> int:
    """One worker of a multi-machine sweep: pop waiting cells from the shared study until none is left."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    all_cells = {c.cell_id: c for c in cells(grid)}
    name = study_name or f"sweep-{grid.get('name', 'grid')}"
    storage = _storage(storage_url)
    sampler = optuna.samplers.GridSampler({"cell": sorted(all_cells)})
    try:
        study = optuna.create_study(study_name=name, storage=storage, sampler=sampler)
        for cell_id in sorted(all_cells):  # the creator enqueues every cell exactly once
            if cell_id not in finished(out):
                study.enqueue_trial({"cell": cell_id})
        study.set_user_attr("enqueued", True)
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=name, storage=storage, sampler=sampler)
        while not study.user_attrs.get("enqueued"):
            time.sleep(0.2)
    total = len(all_cells)
    while True:
        waiting = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,))
        if not waiting:
            break
        trial = study.ask()  # pops one WAITING trial atomically (or samples a fresh one if another worker won the race)
        if trial.number not in {t.number for t in waiting}:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)  # not an enqueued cell: give it back unused
            continue
        cell_id = str(trial.suggest_categorical("cell", sorted(all_cells)))  # the enqueued (fixed) value
        result = run_cell(all_cells[cell_id], grid, out)
        final = result["curve"][-1]["return_mean"] if result["curve"] else float("nan")
        study.tell(trial, float(final) if np.isfinite(final) else 0.0)
        n_done = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))
        print(f"[{n_done}/{total}] {cell_id} (worker {os.getpid()})", flush=True)
    return 0


# --------------------------------------------------------------------------------------------- report


def load_results(out: Path) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]


def summarise(results: list[dict[str, Any]], last_fraction: float = 0.1, key: str = "return_mean") -> list[dict[str, Any]]:
    """Per (env, label): final ``key`` (mean of the last 10 % of curve rows) and area under the curve, over seeds."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["env"], r["label"]), []).append(r)
    rows = []
    for (env, label), runs in sorted(groups.items()):
        finals, aucs = [], []
        for r in runs:
            returns = np.array([row.get(key, np.nan) for row in r["curve"]], dtype=float)
            returns = returns[np.isfinite(returns)]
            if returns.size == 0:
                continue
            tail = max(1, round(last_fraction * returns.size))
            finals.append(returns[-tail:].mean())
            aucs.append(returns.mean())
        n = len(finals)
        rows.append(
            {
                "env": env,
                "label": label,
                "seeds": n,
                "final_return_mean": float(np.mean(finals)) if n else float("nan"),
                "final_return_se": float(np.std(finals, ddof=1) / np.sqrt(n)) if n > 1 else float("nan"),
                "final_return_std": float(np.std(finals, ddof=1)) if n > 1 else float("nan"),
                "auc_mean": float(np.mean(aucs)) if n else float("nan"),
                "auc_se": float(np.std(aucs, ddof=1) / np.sqrt(n)) if n > 1 else float("nan"),
                "wall_s_mean": float(np.mean([r["wall_s"] for r in runs])),
            }
        )
    return rows


def _series(run: dict[str, Any], key: str) -> np.ndarray:
    if key == "cost":  # the paper's axis: cost = −return
        return -np.array([row["return_mean"] for row in run["curve"]], dtype=float)
    return np.array([row.get(key, np.nan) for row in run["curve"]], dtype=float)


def curves(
    results: list[dict[str, Any]], env: str, key: str = "return_mean", x: str = "iteration"
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per label: x (iteration, timesteps or wall time), mean and standard error over seeds of ``key``."""
    by_label: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        if r["env"] == env:
            by_label.setdefault(r["label"], []).append(r)
    out = {}
    for label, runs in by_label.items():
        length = min(len(r["curve"]) for r in runs)  # runs cut to the shortest
        stack = np.vstack([_series(r, key)[:length] for r in runs])
        with np.errstate(all="ignore"):
            mean = np.nanmean(stack, axis=0)
            se = np.nanstd(stack, axis=0, ddof=1) / np.sqrt(stack.shape[0]) if stack.shape[0] > 1 else np.zeros(length)
        xs = np.array([np.mean([r["curve"][i][x] for r in runs]) for i in range(length)], dtype=float)
        out[label] = (xs, mean, se)
    return out


def write_curves_csv(results: list[dict[str, Any]], path: Path) -> None:
    """Every per-iteration row of every run, flat: the raw material of every plot."""
    import csv

    keys = sorted({k for r in results for row in r["curve"] for k in row})
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["env", "label", "seed", *keys])
        for r in sorted(results, key=lambda r: (r["env"], r["label"], r["seed"])):
            for row in r["curve"]:
                writer.writerow([r["env"], r["label"], r["seed"], *[row.get(k, "") for k in keys]])


def lambda_verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """One line per env of a λ sweep: is the λ that learns fastest (largest area under the curve) in [0.92, 0.98]?"""
    verdicts = []
    for env in sorted({r["env"] for r in rows}):
        lams = [
            (float(m.group(1)), r) for r in rows if r["env"] == env and (m := re.fullmatch(r"lambda=([0-9.]+)", r["label"]))
        ]
        if len(lams) < 2:
            continue
        best_lam, best = max(lams, key=lambda item: item[1]["auc_mean"])
        final_lam, _ = max(lams, key=lambda item: item[1]["final_return_mean"])
        inside = 0.92 <= best_lam <= 0.98
        verdicts.append(
            f"**{env}**: fastest learning (largest area under the curve) at λ = {best_lam:g} "
            f"({best['auc_mean']:.1f} ± {best['auc_se']:.1f}), {'inside' if inside else 'outside'} the paper's "
            f"[0.92, 0.98]; best final return at λ = {final_lam:g}."
        )
    return verdicts


METRIC_LABELS = {
    "return_mean": "return",
    "cost": "cost = −return (the paper's axis)",
    "x_velocity_mean": "forward velocity (m/s)",
    "explained_variance": "explained variance of V_old",
    "eval_return_mean": "evaluation return (deterministic)",
}


def _lambda_of(label: str) -> float | None:
    match = re.fullmatch(r"lambda=([0-9.]+)", label)
    return float(match.group(1)) if match else None


def _label_order(label: str) -> tuple[int, float, str]:
    lam = _lambda_of(label)
    return (0, lam, label) if lam is not None else (1, 0.0, label)


def _styles(labels: list[str]) -> dict[str, tuple[Any, str]]:
    """λ variants on one colour scale (ordered by λ), everything else in dashed distinct colours."""
    import matplotlib.pyplot as plt

    lams = sorted(lam for label in labels if (lam := _lambda_of(label)) is not None)
    scale = plt.get_cmap("viridis")
    others = iter(["black", "tab:red", "tab:orange", "tab:gray", "tab:purple", "tab:brown"])
    styles: dict[str, tuple[Any, str]] = {}
    for label in labels:
        lam = _lambda_of(label)
        if lam is not None:
            styles[label] = (scale(lams.index(lam) / max(1, len(lams) - 1) * 0.9), "-")
        else:
            styles[label] = (next(others, "tab:gray"), "--" if len(lams) else "-")
    return styles


def report(grid: dict[str, Any], out: Path, metrics: list[str], x: str = "iteration", suffix: str = "") -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = load_results(out)
    if not results:
        print(f"no results in {out / 'runs'}")
        return 1
    key = grid.get("summary_metric", "return_mean")
    rows = summarise(results, key=key)
    what = METRIC_LABELS.get(key, key)
    lines = [
        f"Metric: {what} (`{key}`); final = mean of the last 10 % of each run's curve; spread over seeds.",
        "",
        "| env | variant | seeds | final (mean ± s.e.) | final (mean ± std) | area under curve (mean ± s.e.) "
        "| wall s per run |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['env']} | {r['label']} | {r['seeds']} | {r['final_return_mean']:.1f} ± {r['final_return_se']:.1f} "
            f"| {r['final_return_mean']:.1f} ± {r['final_return_std']:.1f} | {r['auc_mean']:.1f} ± {r['auc_se']:.1f} "
            f"| {r['wall_s_mean']:.0f} |"
        )
    lines += ["", *lambda_verdicts(rows)]
    table = "\n".join(lines)
    (out / "summary.md").write_text(table + "\n")
    (out / "summary.json").write_text(json.dumps(rows, indent=1))
    write_curves_csv(results, out / "curves.csv")
    print(table)
    for env in sorted({r["env"] for r in results}):
        fig, axes = plt.subplots(1, len(metrics), figsize=(6 * len(metrics), 4.5), squeeze=False)
        for ax, metric in zip(axes[0], metrics, strict=True):
            series = curves(results, env, metric, x)
            styles = _styles(sorted(series))
            for label, (xs, mean, se) in sorted(series.items(), key=lambda item: _label_order(item[0])):
                if np.all(np.isnan(mean)):
                    continue
                color, linestyle = styles[label]
                ax.plot(xs, mean, label=label, color=color, linestyle=linestyle)
                ax.fill_between(xs, mean - se, mean + se, alpha=0.15, color=color)
            ax.set_ylabel(f"{METRIC_LABELS.get(metric, metric)} (mean ± s.e.)")
            ax.set_xlabel({"iteration": "policy iteration", "timesteps": "timesteps", "wall_s": "wall time (s)"}[x])
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{grid.get('name', '')}: {env}")
        fig.tight_layout()
        fig.savefig(out / f"curves_{re.sub(r'[^A-Za-z0-9]+', '_', env)}{suffix}.png", dpi=90)
        plt.close(fig)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_p = sub.add_parser("run", help="run the grid's unfinished cells")
    run_p.add_argument("grid")
    run_p.add_argument("--out", required=True)
    run_p.add_argument("--workers", type=int, default=1, help="worker processes on this machine")
    run_p.add_argument("--storage", default=None, help="shared Optuna storage: journal:PATH or an RDB URL")
    run_p.add_argument("--study-name", default=None)
    rep_p = sub.add_parser("report", help="tables and plots from the finished runs")
    rep_p.add_argument("grid")
    rep_p.add_argument("--out", required=True)
    rep_p.add_argument("--metrics", nargs="+", default=["return_mean", "cost"], help="curve keys (cost = −return)")
    rep_p.add_argument("--x", choices=["iteration", "timesteps", "wall_s"], default="iteration")
    rep_p.add_argument("--suffix", default="", help="appended to the PNG names (e.g. _wall for a second x axis)")
    args = parser.parse_args(argv)
    grid = load_grid(args.grid)
    out = Path(args.out)
    if args.command == "report":
        return report(grid, out, args.metrics, args.x, args.suffix)
    out.mkdir(parents=True, exist_ok=True)
    if args.storage:
        return run_distributed(grid, out, args.storage, args.study_name)
    return run_local(grid, out, args.workers)


if __name__ == "__main__":
    raise SystemExit(main())
