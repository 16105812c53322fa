"""benchmarks/gait_grid.py: the gait verdicts of a Figure 4/5 grid, from deterministic evaluations of its cells."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
from sweep_helpers import ROOT, sweep_args

from sb3_gae.sweeps.grid import cells, load_grid
from sb3_gae.sweeps.results import write_result

sys.path.insert(0, str(ROOT / "benchmarks"))  # the benchmark scripts are not a package
import gait_grid

GRID = """name: gaits
envs: [GaeTARS-v0]
n_timesteps: {steps}
seeds: 2
variants:
  - {{label: "lambda=0", algo: gae_trpo, params: {{gae_lambda: 0.0{params}}}}}
  - {{label: "lambda=0.98", algo: gae_trpo, params: {{gae_lambda: 0.98{params}}}}}
"""


def grid_file(tmp_path, steps=1000, params=""):
    path = tmp_path / "grid.yml"
    path.write_text(GRID.format(steps=steps, params=params))
    return path


def record(cell, lengths, speeds):
    episodes = [{"length": n, "return": 0.0, "forward_speed": v} for n, v in zip(lengths, speeds, strict=True)]
    mean = {"length": float(np.mean(lengths)), "return": 0.0, "forward_speed": float(np.mean(speeds))}
    where = {"cell_id": cell.cell_id, "env": cell.env, "label": cell.label, "seed": cell.seed}
    return {**where, "episodes": episodes, "mean": mean}


def test_table_marks_the_target_per_seed_and_names_the_best_lambda(tmp_path):
    grid = load_grid(grid_file(tmp_path))
    by = {(c.label, c.seed): c for c in cells(grid)}
    evaluations = {
        # λ = 0: seed 0 too slow, seed 1 exactly on the target (≥ 800 steps at ≥ 0.8 m/s meets it)
        by["lambda=0", 0].cell_id: record(by["lambda=0", 0], [1000, 1000], [0.5, 0.6]),
        by["lambda=0", 1].cell_id: record(by["lambda=0", 1], [700, 900], [0.7, 0.9]),
        # λ = 0.98: seed 0 meets it, seed 1 not evaluated yet
        by["lambda=0.98", 0].cell_id: record(by["lambda=0.98", 0], [1000, 1000], [1.2, 1.4]),
    }
    text = gait_grid.table(grid, evaluations)
    assert "target ≥ 800 steps at ≥ 0.8 m/s" in text and "2 episodes" in text
    assert "| lambda=0 | 1000, 0.55 | 800, 0.80 ✓ | 1 of 2 |" in text
    assert "| lambda=0.98 | 1000, 1.30 ✓ | — | 1 of 1 |" in text
    assert "met by the most seeds at lambda=0 (1 of 2 seeds), lambda=0.98 (1 of 1 seeds)." in text


def test_meets_needs_both_length_and_speed():
    target = gait_grid.TARGETS["GaeHumanoid-v0"]
    assert target == (800.0, 1.0) and gait_grid.TARGETS["GaeTARS-v0"] == (800.0, 0.8)  # issue 13
    assert gait_grid.meets(800, 1.0, target)
    assert not gait_grid.meets(799.9, 2.0, target)
    assert not gait_grid.meets(1000, 0.99, target)


def test_saved_evaluations_are_used_without_the_cells(tmp_path, capsys):
    """A clone has evals/ and runs/ but no cells/: every saved evaluation is read, nothing is evaluated, and a
    finished cell without its folder is named and skipped."""
    grid = load_grid(grid_file(tmp_path))
    out = tmp_path / "out"
    first, second, *_ = cells(grid)
    (out / "evals").mkdir(parents=True)
    saved = record(first, [1000], [1.0])
    (out / "evals" / f"{first.cell_id}.json").write_text(json.dumps(saved))
    write_result(out, {"cell_id": second.cell_id, "curve": []})
    evaluations = gait_grid.evaluate_cells(grid, out, episodes=1)
    assert evaluations == {first.cell_id: saved}
    assert f"{second.cell_id}: finished, but its run folder is not here" in capsys.readouterr().out


@pytest.mark.slow
def test_a_real_cell_is_evaluated_as_an_independent_rollout(tmp_path):
    """End to end: a 256-step TARS cell through the sweep, then gait_grid; its record equals a rollout written
    here with SB3's own load and predict (deterministic, seeds 1000 and 1001), and a later call reuses it."""
    import gymnasium as gym

    import gae_envs  # noqa: F401
    from sb3_gae import GAETRPO
    from sb3_gae.zoo.runs import run_folders

    path = tmp_path / "one.yml"
    one_cell = GRID.format(steps=256, params=", n_steps: 128").replace("seeds: 2", "seeds: 1")
    path.write_text(one_cell.split('  - {label: "lambda=0.98"')[0])
    out = tmp_path / "out"
    (cell,) = cells(load_grid(path))
    subprocess.run(sweep_args(path, out), check=True, capture_output=True)
    assert gait_grid.main([str(path), "--out", str(out), "--episodes", "2"]) == 0
    saved = json.loads((out / "evals" / f"{cell.cell_id}.json").read_text())

    (run_dir,) = run_folders(str(out / "cells" / cell.cell_id), "gae_trpo", "GaeTARS-v0")
    model = GAETRPO.load(f"{run_dir}/GaeTARS-v0.zip", device="cpu")
    env = gym.make("GaeTARS-v0")
    for episode, seed in zip(saved["episodes"], (1000, 1001), strict=True):
        obs, _ = env.reset(seed=seed)
        speeds, done = [], False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            speeds.append(info["x_velocity"])
            done = terminated or truncated
        assert episode["length"] == len(speeds)
        assert episode["forward_speed"] == pytest.approx(np.mean(speeds), rel=1e-6, abs=1e-9)
    mean = saved["mean"]
    assert f"| lambda=0 | {mean['length']:.0f}, {mean['forward_speed']:.2f}" in (out / "gait_eval.md").read_text()
    (out / "cells").rename(tmp_path / "moved")  # the saved evaluation stands in for the cell folder
    assert gait_grid.evaluate_cells(load_grid(path), out, episodes=2) == {cell.cell_id: saved}


def test_python_line_grid_ends_at_the_recipe():
    """benchmarks/grids/python_line_gait.yml: the first variant is GAETRPO's defaults (what the Python line builds),
    the last is the zoo's GaeHumanoid-v0 recipe, key for key, and each variant keeps the ones before it."""
    import ast
    from pathlib import Path

    import yaml

    from sb3_gae.sweeps.grid import zoo_entry
    from sb3_gae.zoo.registry import hyperparams_dir

    grid = load_grid(Path(__file__).resolve().parents[1] / "benchmarks" / "grids" / "python_line_gait.yml")
    # the numbered variants are the chain; "env route: ..." tries the env's own scaling instead of VecNormalize
    entries = [zoo_entry(c) for c in cells(grid) if c.seed == 0 and c.label[0].isdigit()]
    (route,) = [zoo_entry(c) for c in cells(grid) if c.seed == 0 and c.label.startswith("env route")]
    assert route["env_kwargs"] == {"exclude_current_positions_from_observation": True} and "normalize" not in route
    assert entries[0] == {"policy": "MlpPolicy", "n_timesteps": 5_000_000}
    for before, after in itertools.pairwise(entries):
        kept = {k: v for k, v in before.items() if k != "n_steps"}
        assert kept.items() <= after.items()
    recipe = yaml.safe_load((hyperparams_dir() / "gae_trpo.yml").read_text())["GaeHumanoid-v0"]
    recipe = {k: v for k, v in recipe.items() if k not in ("callback", "n_timesteps")}
    recipe["normalize"] = ast.literal_eval(recipe["normalize"])
    call = ast.parse(recipe["policy_kwargs"], mode="eval").body
    recipe["policy_kwargs"] = {kw.arg: ast.literal_eval(kw.value) for kw in call.keywords}
    defaults = {"gamma": 0.99, "vf_lambda": 1.0, "target_kl": 0.01, "vf_target_kl": 0.05}  # GAETRPO's own defaults
    last = {k: v for k, v in entries[-1].items() if k != "n_timesteps"}
    assert {**defaults, **last} == recipe
