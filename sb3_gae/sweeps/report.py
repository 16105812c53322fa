"""Tables and plots of a sweep from its result files (``OUT/runs/*.json``, else ``OUT/curves.csv``): no training."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from sb3_gae import plots
from sb3_gae.sweeps.grid import cells, warn_stale
from sb3_gae.sweeps.results import load_results, write_curves_csv


def run_scores(run: dict[str, Any], last_fraction: float = 0.1, key: str = "return_mean") -> tuple[float, float] | None:
    """One run's final ``key`` (the mean of the last 10 % of its finite curve values) and its area under the curve
    (the mean of them all); None when the curve has no finite value."""
    values = np.array([row.get(key, np.nan) for row in run["curve"]], dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    tail = max(1, round(last_fraction * values.size))
    return float(values[-tail:].mean()), float(values.mean())


def paired_differences(
    results: list[dict[str, Any]], baseline: str, last_fraction: float = 0.1, key: str = "return_mean"
) -> dict[tuple[str, str], dict[str, Any]]:
    """
    Per (env, variant): the variant's final ``key`` minus the baseline's *on the same seed*, over the seeds both ran
    (their runs share the seed's environment resets and, for the same network, the initial weights): the mean of
    the per-seed differences, its standard error (their std over seeds / √n), n, and on how many seeds the variant
    finished above the baseline.
    """
    finals: dict[tuple[str, str], dict[int, float]] = {}
    for r in results:
        scores = run_scores(r, last_fraction, key)
        if scores is not None:
            finals.setdefault((r["env"], r["label"]), {})[int(r["seed"])] = scores[0]
    out = {}
    for (env, label), by_seed in finals.items():
        base = finals.get((env, baseline))
        if label == baseline or base is None:
            continue
        seeds = sorted(set(by_seed) & set(base))
        diffs = np.array([by_seed[seed] - base[seed] for seed in seeds], dtype=float)
        n = len(seeds)
        out[(env, label)] = {
            "paired_seeds": n,
            "paired_final_diff": float(diffs.mean()) if n else float("nan"),
            "paired_final_diff_se": float(diffs.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan"),
            "paired_above": int((diffs > 0).sum()),
        }
    return out


def summarise(results: list[dict[str, Any]], last_fraction: float = 0.1, key: str = "return_mean") -> list[dict[str, Any]]:
    """Per (env, label): final ``key`` (mean of the last 10 % of curve rows) and area under the curve, over seeds."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["env"], r["label"]), []).append(r)
    rows = []
    for (env, label), runs in sorted(groups.items()):
        finals = []
        aucs = []
        for r in runs:
            scores = run_scores(r, last_fraction, key)
            if scores is not None:
                finals.append(scores[0])
                aucs.append(scores[1])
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


def baseline_differences(rows: list[dict[str, Any]], baseline: str) -> list[dict[str, Any]]:
    """
    Per env, every other variant's final return and area under the curve minus the baseline variant's, with the
    standard error of the difference (the two s.e. in quadrature: independent runs), sorted by the change in final
    return, most negative first; and its wall time per run as a multiple of the baseline's.
    """
    out = []
    for env in sorted({r["env"] for r in rows}):
        base = next((r for r in rows if r["env"] == env and r["label"] == baseline), None)
        if base is None:
            continue
        diffs = [
            {
                "env": env,
                "label": r["label"],
                "seeds": r["seeds"],
                "final_diff": r["final_return_mean"] - base["final_return_mean"],
                "final_diff_se": float(np.hypot(r["final_return_se"], base["final_return_se"])),
                "auc_diff": r["auc_mean"] - base["auc_mean"],
                "auc_diff_se": float(np.hypot(r["auc_se"], base["auc_se"])),
                "wall_ratio": r["wall_s_mean"] / base["wall_s_mean"],
            }
            for r in rows
            if r["env"] == env and r["label"] != baseline
        ]
        out += sorted(diffs, key=lambda d: (np.isnan(d["final_diff"]), d["final_diff"]))
    return out


def _baseline_lines(
    rows: list[dict[str, Any]], baseline: str, paired: dict[tuple[str, str], dict[str, Any]] | None = None
) -> list[str]:
    diffs = baseline_differences(rows, baseline)
    if not diffs:
        return []
    paired = paired or {}
    lines = [
        "",
        f"Each variant minus the baseline `{baseline}` (negative: the change costs return), most costly first; "
        "± is the standard error of the difference. Δ final is of the two means (independent runs); "
        "paired by seed, of each seed's two runs, over the seeds both ran (n), with the number of those seeds on "
        "which the variant finished above the baseline.",
        "",
        "| env | variant | seeds | Δ final (± s.e.) | Δ final paired by seed (± s.e.; above / n) "
        "| Δ area under curve (± s.e.) | wall time × baseline |",
        "|---|---|---|---|---|---|---|",
    ]
    for d in diffs:
        p = paired.get((d["env"], d["label"]))
        pair = "–"
        if p is not None:
            pair = f"{p['paired_final_diff']:+.1f} ± {p['paired_final_diff_se']:.1f}; "
            pair += f"{p['paired_above']} / {p['paired_seeds']}"
        lines.append(
            f"| {d['env']} | {d['label']} | {d['seeds']} | {d['final_diff']:+.1f} ± {d['final_diff_se']:.1f} "
            f"| {pair} | {d['auc_diff']:+.1f} ± {d['auc_diff_se']:.1f} | {d['wall_ratio']:.2f} |"
        )
    return lines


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


def label_order(label: str) -> tuple[int, float, str]:
    lam = _lambda_of(label)
    return (0, lam, label) if lam is not None else (1, 0.0, label)


def _styles(labels: list[str]) -> dict[str, tuple[Any, str]]:
    """λ variants on one colour scale (ordered by λ), everything else in dashed distinct colours."""
    lams = sorted(lam for label in labels if (lam := _lambda_of(label)) is not None)
    scale = plots.colormap("viridis")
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
    ids = {c.cell_id for c in cells(grid)}
    results = load_results(out, ids)
    if not results:
        print(f"no results in {out / 'runs'}")
        return 1
    warn_stale(grid, results)
    current = sum(r["cell_id"] in ids for r in results)
    if all("definition" in r for r in results) and current < len(ids):
        print(f"{current}/{len(ids)} done: the sweep is incomplete, the table covers the finished cells")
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
    if grid.get("baseline"):
        paired = paired_differences(results, str(grid["baseline"]), key=key)
        lines += _baseline_lines(rows, str(grid["baseline"]), paired)
    lines += ["", *lambda_verdicts(rows)]
    table = "\n".join(lines)
    (out / "summary.md").write_text(table + "\n")
    (out / "summary.json").write_text(json.dumps(rows, indent=1))
    write_curves_csv(results, out / "curves.csv")
    print(table)
    for env in sorted({r["env"] for r in results}):
        fig, axes = plots.figure(1, len(metrics), size=(6 * len(metrics), 4.5), layout="tight")
        for ax, metric in zip(axes[0], metrics, strict=True):
            series = curves(results, env, metric, x)
            styles = _styles(sorted(series))
            for label, (xs, mean, se) in sorted(series.items(), key=lambda item: label_order(item[0])):
                if np.all(np.isnan(mean)):
                    continue
                color, linestyle = styles[label]
                plots.curve(ax, xs, mean, se, alpha=0.15, label=label, color=color, linestyle=linestyle)
            ax.set_ylabel(f"{METRIC_LABELS.get(metric, metric)} (mean ± s.e.)")
            ax.set_xlabel({"iteration": "policy iteration", "timesteps": "timesteps", "wall_s": "wall time (s)"}[x])
            plots.finish_axes(ax)
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{grid.get('name', '')}: {env}")
        plots.save(fig, out / f"curves_{re.sub(r'[^A-Za-z0-9]+', '_', env)}{suffix}.png", dpi=90)
    return 0
