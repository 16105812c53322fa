"""
The Python line's studies of the results page: the documented snippet of the gait recipe against
``sb3-gae train`` (``benchmarks/python_line.py``), what GAETRPO's defaults miss against the recipe
(``benchmarks/grids/python_line_gait.yml``), and the paragraph the README and ``docs/gae_trpo.md`` show beside the
snippet. Every number is read from a committed result file.
"""

from __future__ import annotations

import itertools
import json
import re
import textwrap
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np
from results_learning import GAIT_TARGETS
from results_tables import RESULTS, Row, Study, grid, provenance, read_json, rel, sci, span, table

HUMANOID = "GaeHumanoid-v0"
#: the humanoid's gait target, as the page words it
TARGET = f"≥ {GAIT_TARGETS[HUMANOID][0]:.0f} steps at ≥ {GAIT_TARGETS[HUMANOID][1]:g} m/s"


def python_line_runs(folder: Path) -> dict[tuple[str, int], dict[str, Any]]:
    return {(data["kind"], data["seed"]): data for data in map(read_json, sorted(folder.glob("*_seed*.json")))}


def _provenance(runs: Any, folder: Path) -> list[str]:
    """The versions and hardware the runs recorded, one line per set (runs before the script recorded them: said)."""
    seen: dict[str, int] = {}
    for run in runs:
        versions = ", ".join(f"{k} {v}" for k, v in sorted(run.get("versions", {}).items()))
        hardware = run.get("hardware")
        line = f"{versions}; {hardware['cpus']} CPUs, {hardware['machine']}" if hardware else "not recorded"
        seen[line] = seen.get(line, 0) + 1
    return [f"- {n} run{'s' * (n > 1)} of `{rel(folder)}`: versions and hardware {line}." for line, n in seen.items()]


def python_line_study() -> Study:
    folder = RESULTS / "python_line"
    runs = python_line_runs(folder)
    seeds = sorted({seed for _, seed in runs if ("snippet", seed) in runs and ("train", seed) in runs})
    body = []
    for seed in seeds:
        row = [str(seed)]
        for kind in ("snippet", "train"):
            run = runs[kind, seed]
            row += [f"{run['wall_s']:.0f}", f"{run['mean']['length']:.0f}", f"{run['mean']['forward_speed']:.2f}"]
            row.append("met" if run["meets_target"] else "missed")
        body.append(row)
    met = {kind: sum(runs[kind, s]["meets_target"] for s in seeds) for kind in ("snippet", "train")}
    walls = np.array([runs["snippet", s]["wall_s"] / runs["train", s]["wall_s"] for s in seeds])
    steps = {runs[key]["steps"] for key in runs}
    assert len(steps) == 1, steps
    snippet = runs["snippet", seeds[0]]["program"].replace(f"seed={seeds[0]}", "seed=0")
    # the run's folder as recorded is absolute, where the runs were made: shown from the repository's root
    command = re.sub(r"-f \S*?(benchmarks/results/)", r"-f \1", runs["train", seeds[0]]["command"])
    rows = [
        Row(
            f"The Python line (`make_model`), GaeHumanoid-v0, {len(seeds)} seeds",
            f"{TARGET}: met on {met['snippet']} of {len(seeds)} seeds ({met['train']} of {len(seeds)} for `sb3-gae train`)",
            f"wall time {walls.min():.2f}–{walls.max():.2f}× the command's",
        )
    ]
    return Study(
        title="The Python line learns the gait",
        compared=(
            "The documented Python snippet, run byte for byte from `docs/gae_trpo.md` with only its seed changed, "
            "against the README's robot command (its evaluations every 500 000 steps in its wall time), "
            f"{sci(steps.pop())} steps each, two runs at a time on the 2 cores (each seed's pair side by side, the "
            "physics helper off for both); each final model played 10 deterministic episodes "
            "(`benchmarks/gait_report.py`), the snippet's from its zip alone."
        ),
        files=sorted(rel(path) for path in folder.glob("*_seed*.json")),
        commands=["MUJOCO_GL=egl python benchmarks/python_line.py --jobs 2"],
        table=table(
            ["seed", "snippet: wall s", "length", "m/s", "target", "command: wall s", "length", "m/s", "target"], body
        ),
        extra=["The snippet:", "", "```python", *snippet.rstrip("\n").splitlines(), "```", "", f"The command: `{command}`"],
        verdict=[f"- **{row.what}**: {row.result}; {row.verdict}." for row in rows],
        provenance=_provenance(runs.values(), folder),
        rows=rows,
    )


def minutes(seconds: list[float]) -> str:
    low, high = min(seconds) / 60, max(seconds) / 60
    return f"{low:.0f}" if round(low) == round(high) else f"{low:.0f}–{high:.0f}"


def gait_span(runs: list[dict[str, Any]]) -> str:
    lengths = [run["mean"]["length"] for run in runs]
    speeds = [run["mean"]["forward_speed"] for run in runs]
    return f"{span(lengths, 0)} of 1000 steps at {span(speeds)} m/s"


def _tars_text() -> str:
    """TARS through the command, from the committed gait runs (the snippet with its id builds the same model)."""
    from results_learning import gait_runs

    robot = "GaeTARS-v0"
    runs = [data for (r, _), data in sorted(gait_runs().items()) if r == robot]
    walls = [float(read_json_lines(run["folder"] / "curve.jsonl")[-1]["wall_s"]) for run in runs]
    means = [
        {"mean": {k: float(np.mean([e[k] for e in run["episodes"]])) for k in ("length", "forward_speed")}} for run in runs
    ]
    budget = {run["n_timesteps"] for run in runs}
    assert len(budget) == 1, budget
    target = GAIT_TARGETS[robot]
    met = sum(m["mean"]["length"] >= target[0] and m["mean"]["forward_speed"] >= target[1] for m in means)
    return (
        f'TARS is the same with its own id and budget, `make_model("{robot}", seed=0)` and '
        f"`model.learn({int(budget.pop()):_})`; `sb3-gae train --algo gae_trpo --env {robot}`'s {len(runs)} seeds "
        f"ended at {gait_span(means)} (its target: ≥ {target[0]:.0f} steps at ≥ {target[1]:g} m/s), met on {met} of "
        f"{len(runs)}, in {minutes(walls)} minutes each with two to four runs sharing the 2 cores."
    )


def read_json_lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def python_line_text() -> list[str]:
    """What the docs say to expect of the snippet, next to it (README and ``docs/gae_trpo.md``)."""
    runs = python_line_runs(RESULTS / "python_line")
    seeds = sorted({seed for _, seed in runs})
    snippet = [runs["snippet", s] for s in seeds]
    command = [runs["train", s] for s in seeds]
    met = {name: sum(run["meets_target"] for run in group) for name, group in (("snippet", snippet), ("command", command))}
    text = (
        f"Measured here (`benchmarks/python_line.py`: this block run byte for byte, seeds {seeds[0]}–{seeds[-1]}, "
        "beside the README's robot command, two runs at a time on the 2 cores): "
        f"{sci(snippet[0]['steps'])} steps took {minutes([r['wall_s'] for r in snippet])} minutes (the command: "
        f"{minutes([r['wall_s'] for r in command])}), and 10 deterministic episodes of each final model lasted "
        f"{gait_span(snippet)}: the gait target ({TARGET}) met on {met['snippet']} of {len(seeds)} "
        f"seeds (the command: {met['command']} of {len(seeds)}). "
    )
    return textwrap.wrap(text + _tars_text(), 115, break_on_hyphens=False)


def _ablation_rows(
    settings: dict[str, Any], evals: dict[tuple[str, int], dict[str, Any]], trained: Collection[tuple[str, int]] = ()
) -> list[list[str]]:
    """Per variant and seed: the evaluation's length and speed and the verdict, or what is missing."""
    body = []
    for variant in settings["variants"]:
        for seed in variant.get("seeds", settings["seeds"]):
            found = evals.get((variant["label"], seed))
            if found is None:
                missing = "trained, not evaluated yet" if (variant["label"], seed) in trained else "not finished yet"
                body.append([variant["label"], str(seed), "–", "–", missing])
                continue
            mean = found["mean"]
            length, speed = GAIT_TARGETS[HUMANOID]
            met = mean["length"] >= length and mean["forward_speed"] >= speed
            body.append(
                [
                    variant["label"],
                    str(seed),
                    f"{mean['length']:.0f}",
                    f"{mean['forward_speed']:.2f}",
                    "met" if met else "missed",
                ]
            )
    return body


def python_line_gait_study() -> Study:
    """Each of the recipe's differences added to GAETRPO's defaults in turn, on the gait metric."""
    folder, settings = RESULTS / "python_line_gait", grid("python_line_gait")
    evals = {(e["label"], e["seed"]): e for e in map(read_json, sorted((folder / "evals").glob("*.json")))}
    trained = {(run["label"], run["seed"]) for run in map(read_json, (folder / "runs").glob("*.json"))}
    body = _ablation_rows(settings, evals, trained)
    speeds: dict[str, float] = {}
    for variant in settings["variants"]:
        found = [evals[key]["mean"]["forward_speed"] for key in evals if key[0] == variant["label"]]
        if found:
            speeds[variant["label"]] = float(np.mean(found))
    chain = [label for label in speeds if label[0].isdigit()]
    steps = {after: speeds[after] - speeds[before] for before, after in itertools.pairwise(chain)}
    verdict = [f"- {len(evals)} of {len(body)} runs evaluated, {len(trained)} trained."]
    if steps:
        largest = max(steps, key=lambda label: steps[label])
        verdict.append(
            f"- The largest gain in mean forward speed: **{largest}** ({steps[largest]:+.2f} m/s over the variant before)."
        )
    met = {label: sum(r[4] == "met" for r in body if r[0] == label) for label in speeds}
    first = next((label for label in chain if met[label]), None)
    done = len(evals) == len(body)
    nobody = f"none at {sci(settings['n_timesteps'])} steps" if done else "none yet"
    verdict.append(f"- The first variant of the chain to meet the target on a seed: {first or nobody}.")
    return Study(
        title="What the Python line is missing",
        compared=(
            f"GaeHumanoid-v0, {sci(settings['n_timesteps'])} steps: GAETRPO's defaults (what "
            '`GAETRPO("MlpPolicy", "GaeHumanoid-v0")` builds), then the recipe\'s differences added one at a time (each '
            "variant keeps the ones before it; the last numbered one is the zoo recipe), and the env route (the env's "
            "unbounded root position left out of the observation instead of VecNormalize). Each final model played "
            f"10 deterministic episodes (`evals/`) against the gait target ({TARGET})."
        ),
        files=[f"{rel(folder)}/evals/", f"{rel(folder)}/runs/"],
        commands=[
            "sb3-gae sweep run benchmarks/grids/python_line_gait.yml --out benchmarks/results/python_line_gait --workers 2",
            "MUJOCO_GL=egl python benchmarks/gait_grid.py benchmarks/grids/python_line_gait.yml"
            " --out benchmarks/results/python_line_gait",
        ],
        table=table(["variant", "seed", "episode length", "forward speed, m/s", "target"], body),
        verdict=verdict,
        provenance=provenance(folder),
        rows=[],
    )
