"""
What every section of the generated results page (``benchmarks/results_page.py``) is made of: a :class:`Study`
(its files, the commands that reproduce it, what was compared, its table, its verdict computed from the numbers,
its plots, and the README rows it contributes), and the readers and number formats the sections share.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_gae.sweeps.report import label_order, run_scores
from sb3_gae.sweeps.results import results_from_csv

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
GRIDS = ROOT / "benchmarks" / "grids"


@dataclass
class Row:
    """One row of the README's results table: what, the result, the verdict (each a Markdown cell)."""

    what: str
    result: str
    verdict: str


@dataclass
class Study:
    """One section of the results page."""

    title: str  # letters, digits and spaces only: its anchor is the title in lower case, spaces as hyphens
    compared: str
    files: list[str]
    commands: list[str]
    table: list[str]
    verdict: list[str]
    plots: list[str] = field(default_factory=list)
    provenance: list[str] = field(default_factory=list)
    extra: list[str] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)

    @property
    def anchor(self) -> str:
        assert re.fullmatch(r"[A-Za-z0-9 ]+", self.title), self.title
        return self.title.lower().replace(" ", "-")


# ----------------------------------------------------------------------------------------- number formats


def pm(mean: float, spread: float, digits: int = 0) -> str:
    """``3405 ± 65``."""
    return f"{mean:.{digits}f} ± {spread:.{digits}f}"


def spaced(rate: float) -> str:
    """``17 945``: a rate in steps/s, thousands apart."""
    return f"{rate:,.0f}".replace(",", " ")


def span(values: list[float] | np.ndarray, digits: int = 2, fmt: str = "f") -> str:
    """``0.54–0.74`` (one number when both ends print the same)."""
    low, high = f"{min(values):.{digits}{fmt}}", f"{max(values):.{digits}{fmt}}"
    return low if low == high else f"{low}–{high}"


def sci(n: float) -> str:
    """``1.5e7``."""
    mantissa, exponent = f"{n:e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


def seeds_text(seeds: int | list[int]) -> str:
    """``3`` or ``3–7`` (a list of consecutive seeds) or ``0, 2, 5``."""
    if isinstance(seeds, int):
        return str(seeds)
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}–{seeds[-1]}"
    return ", ".join(map(str, seeds))


def lam(label: str) -> str:
    """``lambda=0.96`` -> ``λ = 0.96`` (other labels as they are)."""
    return "λ = " + label.removeprefix("lambda=") if label.startswith("lambda=") else label


def lambda_of(label: str) -> float | None:
    match = re.fullmatch(r"lambda=([\d.]+)", label)
    return float(match.group(1)) if match else None


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


# ----------------------------------------------------------------------------------------- sweeps


def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def grid(name: str) -> dict[str, Any]:
    return yaml.safe_load((GRIDS / f"{name}.yml").read_text(encoding="utf-8"))


def summary(folder: Path) -> dict[tuple[str, str], dict[str, Any]]:
    """(env, label) -> the row of ``sb3-gae sweep report``'s ``summary.json``."""
    return {(row["env"], row["label"]): row for row in read_json(folder / "summary.json")}


def runs(folder: Path) -> list[dict[str, Any]]:
    """Every committed run of a sweep, from its ``curves.csv`` (what ``sb3-gae sweep report`` reads without ``runs/``)."""
    return results_from_csv(folder / "curves.csv")


def per_seed(folder: Path, key: str) -> dict[tuple[str, str], dict[int, tuple[float, float]]]:
    """(env, label) -> seed -> (final, area under the curve) of ``key``, as ``sb3-gae sweep report`` defines them."""
    out: dict[tuple[str, str], dict[int, tuple[float, float]]] = {}
    for run in runs(folder):
        scores = run_scores(run, key=key)
        if scores is not None:
            out.setdefault((run["env"], run["label"]), {})[int(run["seed"])] = scores
    return out


def per_run(folder: Path, key: str, reduce: Any) -> dict[tuple[str, str], list[float]]:
    """(env, label) -> ``reduce(curve of key)`` of each seed."""
    out: dict[tuple[str, str], list[float]] = {}
    for run in runs(folder):
        values = np.array([row[key] for row in run["curve"] if key in row], dtype=float)
        out.setdefault((run["env"], run["label"]), []).append(float(reduce(values)))
    return out


def paired(a: dict[int, float], b: dict[int, float]) -> tuple[float, float, int, int]:
    """a − b on the seeds both ran: mean, standard error, seeds where a is above, seeds."""
    seeds = sorted(set(a) & set(b))
    diff = np.array([a[s] - b[s] for s in seeds])
    return float(diff.mean()), float(diff.std(ddof=1) / np.sqrt(diff.size)), int((diff > 0).sum()), int(diff.size)


def report_commands(folder: Path) -> list[str]:
    """The Makefile's ``bench-report`` lines for this folder (``$(BIN)/sb3-gae`` as ``sb3-gae``), or the default."""
    name, out = folder.name, rel(folder)
    lines = [f"sb3-gae sweep run benchmarks/grids/{name}.yml --out {out} --workers 2"]
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    found = re.findall(rf"^\t\$\(BIN\)/(sb3-gae sweep report \S+ --out {re.escape(out)}(?: .*)?)$", makefile, re.M)
    default = f"sb3-gae sweep report benchmarks/grids/{name}.yml --out {out}"
    return lines + (found or [default])


def provenance(folder: Path) -> list[str]:
    """The versions and hardware each committed run of a sweep recorded (``runs/*.json``), one line per set."""
    seen: dict[str, int] = {}
    for path in sorted((folder / "runs").glob("*.json")):
        record = read_json(path)
        versions = ", ".join(f"{k} {v}" for k, v in sorted(record.get("versions", {}).items()))
        hardware = record.get("hardware", {})
        machine = f"{hardware.get('cpus', '?')} CPUs, {hardware.get('machine', '?')}" if hardware else "not recorded"
        line = f"{versions or 'versions not recorded'}; {machine}"
        seen[line] = seen.get(line, 0) + 1
    if not seen:
        return [f"- `{rel(folder)}`: versions and hardware not recorded with its runs."]
    return [f"- Recorded with {n} run{'s' * (n > 1)} of `{rel(folder)}`: {line}." for line, n in seen.items()]


def recorded(path: Path) -> list[str]:
    """The versions and machine a ``throughput.py`` JSON recorded."""
    data = read_json(path)
    versions = ", ".join(f"{k} {v}" for k, v in sorted(data.get("versions", {}).items()))
    machine = data.get("machine", {})
    where = f"{machine.get('cpus', '?')} CPUs, Python {machine.get('python', '?')}" if machine else "machine not recorded"
    label = f" (label: {data['label']})" if data.get("label") else ""
    return [f"- `{rel(path)}` recorded {versions or 'no versions'}; {where}{label}."]


def reproduce(path: Path) -> str:
    """The command a ``throughput.py`` JSON recorded, its ``--json`` pointed at where the file is now."""
    command = read_json(path)["command"]
    return re.sub(r"--json \S+", f"--json {rel(path)}", command)


def sweep_table(rows: dict[tuple[str, str], dict[str, Any]], digits: int) -> list[str]:
    """``summary.json`` as a table: seeds, final (mean ± s.e.), area under the curve (mean ± s.e.), wall s."""
    order = sorted(rows, key=lambda key: (key[0], *label_order(key[1])))
    body = [
        [
            env,
            lam(label),
            str(rows[env, label]["seeds"]),
            pm(rows[env, label]["final_return_mean"], rows[env, label]["final_return_se"], digits),
            pm(rows[env, label]["auc_mean"], rows[env, label]["auc_se"], digits),
            f"{rows[env, label]['wall_s_mean']:.0f}",
        ]
        for env, label in order
    ]
    return table(["env", "variant", "seeds", "final, mean ± s.e.", "area under the curve ± s.e.", "wall s per run"], body)


def curves(folder: Path) -> list[str]:
    return [rel(path) for path in sorted(folder.glob("curves_*.png"))]
