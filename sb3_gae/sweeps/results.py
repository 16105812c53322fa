"""
The result files of a sweep: ``OUT/runs/<cell id>.json``, one per finished cell, written once and never
overwritten; and, where the runs were not kept, the flat ``curves.csv`` a report writes beside them.

A result's ``curve`` holds at most :data:`MAX_CURVE_POINTS` rows: a longer run is thinned when its result is written
(the first and the last row always kept, the rest evenly spaced), and the result then says how many rows the run
had (``curve_rows``). Results written before that rule are read as they are.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

#: the most rows a result's learning curve keeps
MAX_CURVE_POINTS = 2000


def result_path(out: Path, cell_id: str) -> Path:
    return out / "runs" / f"{cell_id}.json"


def finished(out: Path) -> set[str]:
    """The ids of the cells of ``out`` that have a result."""
    runs = out / "runs"
    return {p.stem for p in runs.glob("*.json")} if runs.exists() else set()


def thin_curve(curve: list[Any], max_points: int = MAX_CURVE_POINTS) -> list[Any]:
    """
    At most ``max_points`` rows of a curve, in order: the first and the last row, and evenly spaced ones between.

    :param curve: the rows, one per iteration (or evaluation)
    :param max_points: the most rows to keep (at least 2)
    :return: the curve itself when it is short enough, else the kept rows
    """
    if len(curve) <= max_points:
        return curve
    keep = np.unique(np.linspace(0, len(curve) - 1, max_points).round().astype(int))
    return [curve[i] for i in keep]


def write_result(out: Path, result: dict[str, Any]) -> bool:
    """
    Write a result file whole (temporary file, then a hard link that fails if the result exists), its curve thinned
    to :data:`MAX_CURVE_POINTS` rows (:func:`thin_curve`; ``curve_rows`` then records the run's own count).

    :return: False when the cell already had a result (that one is kept: a duplicate never overwrites it)
    """
    curve = result.get("curve")
    if isinstance(curve, list) and len(curve) > MAX_CURVE_POINTS:
        result = {**result, "curve": thin_curve(curve), "curve_rows": len(curve)}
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


def load_results(out: Path, cell_ids: set[str] | None = None) -> list[dict[str, Any]]:
    """
    The result files of ``out``; with ``cell_ids``, only those of the grid's current cells (a result of an older
    cell definition is left out; results written before cells carried a ``definition`` are all read). A folder
    with no ``runs/`` but a ``curves.csv`` (what the repository keeps of a finished sweep) is read from that.
    """
    results = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
    if not results and (out / "curves.csv").exists():
        return results_from_csv(out / "curves.csv")
    if cell_ids is None:
        return results
    return [r for r in results if "definition" not in r or r["cell_id"] in cell_ids]


def _value(text: str) -> int | float:
    return int(text) if text.lstrip("-").isdigit() else float(text)


def results_from_csv(path: Path) -> list[dict[str, Any]]:
    """
    The runs of a ``curves.csv`` written by :func:`write_curves_csv`: one result per (env, label, seed), its wall
    time that of its last row.
    """
    runs: dict[tuple[str, str, int], list[dict[str, Any]]] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            key = (row.pop("env"), row.pop("label"), int(row.pop("seed")))
            runs.setdefault(key, []).append({k: _value(v) for k, v in row.items() if v != ""})
    found = []
    for (env, label, seed), curve in runs.items():
        found.append(
            {
                "cell_id": f"{env}__{label}__seed{seed}",
                "env": env,
                "label": label,
                "seed": seed,
                "curve": curve,
                "wall_s": float(curve[-1].get("wall_s", float("nan"))),
            }
        )
    return found


def write_curves_csv(results: list[dict[str, Any]], path: Path) -> None:
    """Every curve row of every run, flat: the raw material of every plot."""
    keys = sorted({k for r in results for row in r["curve"] for k in row})
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["env", "label", "seed", *keys])
        for r in sorted(results, key=lambda r: (r["env"], r["label"], r["seed"])):
            for row in r["curve"]:
                writer.writerow([r["env"], r["label"], r["seed"], *[row.get(k, "") for k in keys]])
