"""
Every number the README quotes from a benchmark is the one in its committed result file, to the printed rounding.

The numbers are read from the files (``benchmarks/results/...``, ``benchmarks/gradient_diagnostics/summary.csv``)
and formatted as the README prints them, then looked for in the README's table or bullet; a regenerated result
file in the same format needs only the README to follow it. Each sweep's ``summary.json`` is also checked to be
what its committed command (``benchmarks/sweep.py report``) computes from the committed ``curves.csv``. The map
number → file → command is in ``docs/benchmarks.md`` ("Where each README number comes from"). The README's numbers
that are the code's own (the parameter table's defaults, the env table) are checked against the code.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
RESULTS = ROOT / "benchmarks" / "results"
GRIDS = ROOT / "benchmarks" / "grids"
sys.path.insert(0, str(ROOT / "benchmarks"))
import sweep_grid  # noqa: E402
import sweep_report  # noqa: E402  (benchmarks/ is not a package)

SWEEPS = ["fig3_cartpole", "fig45_robots", "fig4_humanoid_1m", "fig5_tars_1m", "critic_ablation", "robots_learnable"]
SWEEPS += ["peers_mujoco", "fig5_tars_gait", "fig4_humanoid_gait", "peers_mujoco_tuned", "walker_recipe_seeds37"]


def section(heading: str) -> str:
    """The README's text under ``heading`` (a whole heading line), up to the next heading of any level."""
    start = README.index(f"\n{heading}\n") + len(heading) + 2
    end = re.compile(r"^#{1,6} ", re.M).search(README, start)
    return README[start : end.start() if end else len(README)]


def bullet(head: str) -> str:
    """The Benchmarks bullet that starts with ``- **head**``, its lines joined by single spaces."""
    text = section("## Benchmarks")
    start = text.index(f"- **{head}**")
    end = text.find("\n- ", start + 1)
    return " ".join(text[start : end if end >= 0 else len(text)].split())


ARCHIVED = {"fig45_robots", "fig4_humanoid_1m", "fig5_tars_1m", "robots_learnable", "peers_mujoco"}


def folder(name: str) -> Path:
    """A study's result folder: superseded studies are kept under ``archive/``."""
    return RESULTS / "archive" / name if name in ARCHIVED else RESULTS / name


def grid(name: str) -> dict[str, Any]:
    return yaml.safe_load((GRIDS / f"{name}.yml").read_text(encoding="utf-8"))


def summary(name: str) -> dict[tuple[str, str], dict[str, Any]]:
    rows = json.loads((folder(name) / "summary.json").read_text(encoding="utf-8"))
    return {(row["env"], row["label"]): row for row in rows}


def runs(name: str) -> list[dict[str, Any]]:
    """The committed runs of a sweep, from its ``curves.csv`` (what ``sweep.py report`` reads without ``runs/``)."""
    return sweep_report.results_from_csv(folder(name) / "curves.csv")


def per_run(name: str, key: str, reduce: Any) -> dict[tuple[str, str], list[float]]:
    """(env, label) -> ``reduce(curve of key)`` of each seed."""
    out: dict[tuple[str, str], list[float]] = {}
    for run in runs(name):
        values = np.array([row[key] for row in run["curve"] if key in row], dtype=float)
        out.setdefault((run["env"], run["label"]), []).append(float(reduce(values)))
    return out


def lam(label: str) -> str:
    """``lambda=0.96`` -> ``λ = 0.96`` (how the README names a variant)."""
    return label.replace("lambda=", "λ = ")


# ----------------------------------------------------------------------------------------- the sweeps' own files


@pytest.mark.parametrize("name", SWEEPS)
def test_summary_is_the_report_of_the_committed_curves(name):
    """``summary.json`` is what ``sweep.py report`` computes from the committed ``curves.csv`` (no training)."""
    metric = grid(name).get("summary_metric", "return_mean")
    again = {(r["env"], r["label"]): r for r in sweep_report.summarise(runs(name), key=metric)}
    committed = summary(name)
    assert again.keys() == committed.keys()
    for key, row in committed.items():
        for field, value in row.items():
            if field == "wall_s_mean":  # the run's wall time includes the work after its last curve row
                assert again[key][field] == pytest.approx(value, rel=0.02), (key, field)
            elif isinstance(value, float):
                assert again[key][field] == pytest.approx(value, rel=1e-9, abs=1e-12), (key, field)
            else:
                assert again[key][field] == value, (key, field)


# ----------------------------------------------------------------------------------------- Benchmarks bullets


def test_figure_3():
    text = bullet("Figure 3 reproduced")
    rows = summary("fig3_cartpole")
    auc = {label: row["auc_mean"] for (_, label), row in rows.items()}
    seeds = {row["seeds"] for row in rows.values()}
    assert f"({seeds.pop()} seeds, {len(rows)} variants)" in text and not seeds
    best = max(auc, key=auc.__getitem__)
    low, high = (float(v) for v in re.search(r"inside the paper's \[([\d.]+), ([\d.]+)\]", text).groups())
    assert f"fastest learning is at {lam(best)}," in text and low <= float(best.split("=")[1]) <= high
    assert auc[best] > auc["lambda=1"] > auc["lambda=0"]  # "ahead of λ = 1 and far ahead of λ = 0"
    assert auc["lambda=0"] < 0.5 * auc[best]
    assert auc["no value function"] < auc["lambda=1"]  # "no value function learns slower than λ = 1"


def test_figures_4_and_5():
    text = bullet("Figures 4 and 5, 1M steps per run")
    for name in ("fig4_humanoid_1m", "fig5_tars_1m"):
        assert grid(name)["n_timesteps"] == 1_000_000 and grid(name)["seeds"] == 3
        assert {row["seeds"] for row in summary(name).values()} == {3} and "(3 seeds)" in text
    humanoid = {label: row for (_, label), row in summary("fig4_humanoid_1m").items()}
    zero = humanoid.pop("lambda=0")
    others = sorted(row["final_return_mean"] for row in humanoid.values())
    quoted = f"final {zero['final_return_mean']:.1f} ± {zero['final_return_se']:.1f} vs {others[0]:.1f}–{others[-1]:.1f}"
    assert quoted in text and zero["final_return_mean"] < others[0]  # "λ = 0 is clearly behind"
    leader = max(humanoid, key=lambda label: humanoid[label]["final_return_mean"])
    gap = humanoid[leader]["final_return_mean"] - humanoid["lambda=1"]["final_return_mean"]
    assert f"{lam(leader)} leads but λ = 1 is within its standard error" in text
    assert 0 < gap < humanoid[leader]["final_return_se"]
    # TARS: "the runs do not separate": every two λs within the sum of their standard errors ...
    tars = list(summary("fig5_tars_1m").values())
    assert "On TARS the runs do not separate" in text
    for a in tars:
        for b in tars:
            assert abs(a["final_return_mean"] - b["final_return_mean"]) <= a["final_return_se"] + b["final_return_se"]
    # ... and "λ = 0's mean is carried by one seed": without its best seed, λ = 0 has the lowest mean final
    finals = per_run("fig5_tars_1m", "return_mean", lambda v: v[-max(1, round(0.1 * v.size)) :].mean())
    zero_finals = sorted(finals[("GaeTARS-v0", "lambda=0")])
    assert "λ = 0's mean is carried by one seed" in text
    assert np.mean(zero_finals[:-1]) < min(np.mean(f) for key, f in finals.items() if key[1] != "lambda=0")


def check_gait_budget_bullet(name: str, head: str) -> tuple[str, dict[str, dict[str, Any]], dict[str, int]]:
    """What the Figure 4 and Figure 5 gait-budget bullets share: the budget, the areas under the curve in order
    and the fastest λ, against the report's summary; returns the bullet, the summary rows by label and the number
    of seeds per label that meet the gait target in gait_grid's 12 committed evaluations."""
    import gait_grid

    text = bullet(head)
    assert grid(name)["n_timesteps"] == 15_000_000 and "3 seeds × 1.5e7 steps per λ" in text
    rows = {label: row for (_, label), row in summary(name).items()}
    assert {row["seeds"] for row in rows.values()} == {3}
    best = max(rows, key=lambda label: rows[label]["auc_mean"])
    assert f"the fastest learning is at {lam(best)}, inside the paper's [0.92, 0.98]" in text
    assert 0.92 <= float(best.split("=")[1]) <= 0.98
    others = sorted((label for label in rows if label != best), key=lambda label: -rows[label]["auc_mean"])
    quoted = ", ".join(f"{rows[label]['auc_mean']:.1f} at {lam(label)}" for label in others[:-1])
    assert f"{rows[best]['auc_mean']:.1f} ± {rows[best]['auc_se']:.1f}, against {quoted} and " in " ".join(text.split())
    assert f"{rows[others[-1]]['auc_mean']:.1f} at {lam(others[-1])}" in text
    evals = list((RESULTS / name / "evals").glob("*.json"))
    assert len(evals) == 12
    met: dict[str, int] = {}
    for path in evals:
        record = json.loads(path.read_text(encoding="utf-8"))
        mean = record["mean"]
        ok = gait_grid.meets(mean["length"], mean["forward_speed"], gait_grid.TARGETS[record["env"]])
        met[record["label"]] = met.get(record["label"], 0) + ok
    assert f"{lam('lambda=0.96')} meets the gait target on {met['lambda=0.96']} of 3 seeds" in text
    return text, rows, met


def test_figure_4_at_the_gait_budget():
    """The bullet's areas, finals and seed counts: the report's summary and gait_grid's committed evaluations."""
    text, rows, met = check_gait_budget_bullet("fig4_humanoid_gait", "Figure 4 at the gait budget")
    for label in ("lambda=0.96", "lambda=0.98", "lambda=1"):
        assert f"{rows[label]['final_return_mean']:.1f} ± {rows[label]['final_return_se']:.1f}" in text
    near, behind = rows["lambda=0.96"], rows["lambda=0.98"]  # "differ by less than their standard errors together"
    assert abs(near["final_return_mean"] - behind["final_return_mean"]) < near["final_return_se"] + behind["final_return_se"]
    one = rows["lambda=1"]  # "λ = 1 ends behind"
    assert one["final_return_mean"] + one["final_return_se"] < behind["final_return_mean"] - behind["final_return_se"]
    assert f"{lam('lambda=0.98')} on {met['lambda=0.98']} of 3" in text
    assert f"{lam('lambda=1')} on {met['lambda=1']} of 3" in text
    assert met["lambda=0"] == 0 and "λ = 0 on none" in text


def test_figure_5_at_the_gait_budget():
    """The bullet's areas, finals and seed counts: the report's summary and gait_grid's committed evaluations."""
    text, rows, met = check_gait_budget_bullet("fig5_tars_gait", "Figure 5 at the gait budget")
    for label in ("lambda=1", "lambda=0.98"):
        assert f"{rows[label]['final_return_mean']:.1f} ± {rows[label]['final_return_se']:.1f}" in text
    assert rows["lambda=1"]["final_return_mean"] < rows["lambda=0.98"]["final_return_mean"]  # "λ = 1 ends behind"
    assert f"{lam('lambda=0.98')} on {met['lambda=0.98']} of 3" in text
    assert met["lambda=0"] == met["lambda=1"] == 0 and "λ = 0 and λ = 1 on none" in text


def test_peers():
    text = bullet("Against the zoo's TRPO and PPO")
    rows = summary("peers_mujoco")
    assert grid("peers_mujoco")["n_timesteps"] == 1_000_000 and "3 seeds × 1M steps" in text
    assert {row["seeds"] for row in rows.values()} == {3}
    for row in rows.values():
        assert f"{row['final_return_mean']:.0f} ± {row['final_return_std']:.0f}" in text, row
    for algo in ("GAETRPO", "TRPO", "PPO"):
        walls = [row["wall_s_mean"] for (_, label), row in rows.items() if label == f"{algo} (zoo)"]
        assert f"{min(walls):.0f}–{max(walls):.0f} s" in text, algo
    final = {key: row["final_return_mean"] for key, row in rows.items()}
    for env in ("Hopper-v5", "Walker2d-v5"):  # "ends below rl-zoo3's tuned TRPO", "the least wall time"
        assert final[(env, "GAETRPO (zoo)")] < final[(env, "TRPO (zoo)")]
        assert min(rows, key=lambda k: rows[k]["wall_s_mean"] if k[0] == env else np.inf)[1] == "GAETRPO (zoo)"
    assert final[("Hopper-v5", "GAETRPO (zoo)")] > final[("Hopper-v5", "PPO (zoo)")]  # "above the zoo's PPO on Hopper"
    gae, ppo = rows[("Walker2d-v5", "GAETRPO (zoo)")], rows[("Walker2d-v5", "PPO (zoo)")]  # "level with it on Walker2d"
    assert abs(gae["final_return_mean"] - ppo["final_return_mean"]) < gae["final_return_se"] + ppo["final_return_se"]


GAE_TUNED, TRPO_ZOO, PPO_ZOO = "GAETRPO (tuned zoo entry)", "TRPO (zoo)", "PPO (zoo)"


def test_peers_tuned():
    """Issue 15 item 3: the tuned GAETRPO entries against rl-zoo3's TRPO and PPO on 5 fresh seeds (README table)."""
    name = "peers_mujoco_tuned"
    seeds = grid(name)["seeds"]
    used = {cell.seed for other in ("peers_mujoco", "mujoco_ablation") for cell in sweep_grid.cells(grid(other))}
    assert grid(name)["n_timesteps"] == 1_000_000 and len(seeds) == 5 and not used & set(seeds)
    text = " ".join(section("### A drop-in for sb3-contrib's TRPO, and the paper's ablations").split())
    rows = summary(name)
    walls = per_run(name, "wall_s", np.max)
    shown = {GAE_TUNED: "GAETRPO, tuned entry", TRPO_ZOO: "TRPO, zoo entry", PPO_ZOO: "PPO, zoo entry"}
    assert {label for _, label in rows} == set(shown)
    for (env, label), row in rows.items():
        line = (
            f"| {env} | {shown[label]} | {row['seeds']} | {row['final_return_mean']:.0f} ± {row['final_return_std']:.0f} "
            f"| {row['final_return_se']:.0f} | {row['auc_mean']:.0f} ± {row['auc_se']:.0f} "
            f"| {row['wall_s_mean']:.0f} ({min(walls[env, label]):.0f}–{max(walls[env, label]):.0f}) |"
        )
        assert line in text, line
    ppo = [rows[env, PPO_ZOO]["seeds"] for env in ("Hopper-v5", "Walker2d-v5")]
    if ppo != [5, 5]:
        assert f"({ppo[0]} of 5 on Hopper-v5, {ppo[1]} of 5 on Walker2d-v5)" in text
    # per seed: each run's final (sweep_report's definition) and best evaluation
    final, best = {}, {}
    for r in runs(name):
        final[r["env"], r["label"], r["seed"]] = sweep_report.run_scores(r, key="eval_return_mean")[0]
        best[r["env"], r["label"], r["seed"]] = max(row["eval_return_mean"] for row in r["curve"] if "eval_return_mean" in row)
    claims = {
        "Hopper-v5": (5, "ahead on 5 of 5 seeds, {} paired by seed"),
        "Walker2d-v5": (3, "{} paired, ahead on 3 of 5 seeds"),
    }
    for env, (ahead, claim) in claims.items():
        gae, trpo = rows[env, GAE_TUNED], rows[env, TRPO_ZOO]
        assert gae["seeds"] == trpo["seeds"] == 5
        assert gae["final_return_mean"] >= trpo["final_return_mean"]  # the goal: "at or above TRPO's on both tasks"
        diff = np.array([final[env, GAE_TUNED, s] - final[env, TRPO_ZOO, s] for s in seeds])
        se = diff.std(ddof=1) / np.sqrt(len(diff))
        assert claim.format(f"{diff.mean():+.0f} ± {se:.0f}") in text, env
        assert ahead == int((diff > 0).sum())
        if env == "Walker2d-v5":  # "level ..., within the noise": within two standard errors of zero
            assert abs(diff.mean()) < 2 * se
    # "rl-zoo3's PPO entries end last on both tasks (838 ± 82 on Hopper-v5, 3528 ± 403 on Walker2d-v5, ...)"
    ppo_last = ", ".join(
        f"{rows[env, PPO_ZOO]['final_return_mean']:.0f} ± {rows[env, PPO_ZOO]['final_return_se']:.0f} on {env}"
        for env in ("Hopper-v5", "Walker2d-v5")
    )
    assert f"PPO entries end last on both tasks ({ppo_last}, mean ± s.e.)" in text
    for env in ("Hopper-v5", "Walker2d-v5"):
        assert rows[env, PPO_ZOO]["final_return_mean"] < min(
            rows[env, GAE_TUNED]["final_return_mean"], rows[env, TRPO_ZOO]["final_return_mean"]
        )
        # "a third of PPO's or less"
        assert rows[env, GAE_TUNED]["wall_s_mean"] <= rows[env, PPO_ZOO]["wall_s_mean"] / 3
    trpo_best = [best["Hopper-v5", TRPO_ZOO, s] for s in seeds]
    assert f"same best evaluations ({min(trpo_best):.0f}–{max(trpo_best):.0f}) but falls back" in text
    assert all(best["Hopper-v5", TRPO_ZOO, s] - final["Hopper-v5", TRPO_ZOO, s] > 100 for s in seeds)
    text = bullet("Against the zoo's TRPO and PPO, with the tuned entries")
    for env in ("Hopper-v5", "Walker2d-v5"):
        gae, trpo = rows[env, GAE_TUNED], rows[env, TRPO_ZOO]
        pair = f"{gae['final_return_mean']:.0f} ± {gae['final_return_se']:.0f} vs "
        pair += f"{trpo['final_return_mean']:.0f} ± {trpo['final_return_se']:.0f} on {env}"
        assert pair in text and f"{gae['wall_s_mean']:.0f} vs {trpo['wall_s_mean']:.0f} s" in text
        assert 0.55 < gae["wall_s_mean"] / trpo["wall_s_mean"] < 0.65  # "in about 0.6× the wall time per run"


def test_walker_recipe_against_the_tuned_entry():
    """benchmarks/README.md's bullet on the tuned Walker2d-v5 entry against the untuned recipe, both on seeds 3–7."""
    text = " ".join((ROOT / "benchmarks" / "README.md").read_text(encoding="utf-8").split())
    start = text.index("**The tuned Walker2d-v5 entry against the untuned recipe, on the same seeds**")
    text = text[start : text.index(" - **", start)]
    env, tuned_label = "Walker2d-v5", GAE_TUNED
    (recipe,) = summary("walker_recipe_seeds37").values()
    tuned = summary("peers_mujoco_tuned")[env, tuned_label]
    assert recipe["seeds"] == tuned["seeds"] == 5
    final, auc = {}, {}  # each run's final and area under the curve (sweep_report's definitions)
    for name in ("walker_recipe_seeds37", "peers_mujoco_tuned"):
        for r in runs(name):
            if r["env"] == env and r["label"] in (recipe["label"], tuned_label):
                final[r["label"], r["seed"]], auc[r["label"], r["seed"]] = sweep_report.run_scores(r, key="eval_return_mean")
    seeds = grid("walker_recipe_seeds37")["seeds"]
    diff = np.array([final[tuned_label, s] - final[recipe["label"], s] for s in seeds])
    se = diff.std(ddof=1) / np.sqrt(len(diff))
    assert f"the recipe ends at {recipe['final_return_mean']:.0f} ± {recipe['final_return_se']:.0f}" in text
    assert f"the tuned entry's {tuned['final_return_mean']:.0f} ± {tuned['final_return_se']:.0f}" in text
    assert (
        f"tuned − recipe {diff.mean():+.0f} ± {se:.0f} paired by seed, the tuned entry ahead on {int((diff > 0).sum())} of 5"
        in text
    )
    assert abs(diff.mean()) < 2 * se  # "the finals are level within the noise"
    # "the recipe learns faster": area under the curve, lower for the tuned entry on every seed
    gap = np.array([auc[tuned_label, s] - auc[recipe["label"], s] for s in seeds])
    areas = f"{recipe['auc_mean']:.0f} ± {recipe['auc_se']:.0f} against {tuned['auc_mean']:.0f} ± {tuned['auc_se']:.0f}"
    assert f"its area under the curve is {areas}" in text
    assert (
        f"{gap.mean():+.0f} ± {gap.std(ddof=1) / np.sqrt(len(gap)):.0f} paired, lower on {int((gap < 0).sum())} of 5 seeds"
        in text
    )


def test_mujoco_ablation():
    text = bullet("What costs GAETRPO on Gymnasium's MuJoCo tasks")
    assert grid("mujoco_ablation")["n_timesteps"] == 1_000_000 and "3 seeds × 1M steps" in text
    rows = summary("mujoco_ablation")
    critic = "critic: trust region eps=0.2"
    for env in ("Hopper-v5", "Walker2d-v5"):
        base, tr = rows[(env, "base: TRPO settings")], rows[(env, critic)]
        assert base["seeds"] == tr["seeds"] == 3
        for row in (base, tr):
            assert f"{row['final_return_mean']:.0f} ± {row['final_return_se']:.0f}" in text, (env, row["label"])
        assert tr["final_return_mean"] > base["final_return_mean"]  # "a gain, not the cost"
        assert f"{tr['wall_s_mean'] / base['wall_s_mean']:.2f}×" in text, env
    # "The -v5 entries now use that recipe": tests/test_mujoco_recipe.py


def throughput_rows(path: Path) -> dict[tuple[str, int, str], dict[str, Any]]:
    results = json.loads(path.read_text(encoding="utf-8"))["results"]
    return {(r["env"], r["n_envs"], r["algo"]): r for r in results}


def text_rate(path: Path, algo: str) -> float:
    """steps/s of ``algo`` in a ``throughput.py`` printout (for the one result committed without its JSON)."""
    match = re.search(rf"^{re.escape(algo)}\s+(\d+)\s", path.read_text(encoding="utf-8"), re.M)
    assert match, (path, algo)
    return float(match.group(1))


def test_throughput():
    text = bullet("Throughput")
    path = RESULTS / "throughput.json"
    rows = throughput_rows(path)
    config = json.loads(path.read_text(encoding="utf-8"))["config"]
    assert f"batch {config['n_steps']}" in text and "benchmarks/results/throughput.txt" in text
    assert config["threads"] == 1 and "with 1 torch thread" in section("## Benchmarks")

    def ratio(env: str, n: int, key: str = "steps_per_s") -> float:
        return rows[(env, n, "GAETRPO")][key] / rows[(env, n, "TRPO")][key]

    hopper, humanoid = "Hopper-v5", "GaeHumanoid-v0"
    gae, trpo = rows[(hopper, 1, "GAETRPO")], rows[(hopper, 1, "TRPO")]
    assert f"trains {ratio(hopper, 1):.2f}× faster than sb3-contrib's TRPO on Hopper-v5" in text
    assert f"with 1 env ({gae['steps_per_s']:.0f} vs {trpo['steps_per_s']:.0f} steps/s)" in text
    raw = rows[(hopper, 8, "GAETRPO")]["fraction_of_raw"]
    assert f"and {ratio(hopper, 8):.2f}× with 8 envs, where it reaches {raw:.2f} of the raw env step rate" in text
    raw = rows[(humanoid, 8, "GAETRPO")]["fraction_of_raw"]
    assert f"the figures are {ratio(humanoid, 1):.2f}×, {ratio(humanoid, 8):.2f}× and {raw:.2f}" in text
    train = [ratio(env, n, "train_s_per_batch") for env in (hopper, humanoid) for n in (1, 8)]
    span = f"{min(train):.2f}–{max(train):.2f}" if f"{min(train):.2f}" != f"{max(train):.2f}" else f"{min(train):.2f}"
    assert f"Its `train()` costs {span}× TRPO's per batch" in text
    # the removed hand-written curvature products, measured before the removal
    default = RESULTS / "throughput_curvature_default.txt"
    gain = text_rate(default, "GAETRPO") / text_rate(default, "GAETRPO-autograd") - 1
    batched = throughput_rows(RESULTS / "throughput_curvature_batched.json")
    gain64 = batched[(humanoid, 64, "GAETRPO")]["steps_per_s"] / batched[(humanoid, 64, "GAETRPO-autograd")]["steps_per_s"] - 1
    assert f"they paid +{100 * gain:.1f} % end to end on this benchmark and +{100 * gain64:.1f} % on the batched" in text
    assert max(gain, gain64) < 0.15 and "under the 15 %" in text

    # the batched robots at the zoo recipe, two torch threads, with and without the curvature sub-sample
    def zoo_recipe(name: str) -> tuple[dict, dict, float]:
        report = json.loads((RESULTS / name).read_text(encoding="utf-8"))["batched_report"][humanoid]
        rows = {r["algo"]: r for r in report["zoo_recipe"]}
        assert rows["GAETRPO"]["n_envs"] == 32 and rows["GAETRPO"]["batch"] == 16384
        return rows["GAETRPO"], rows["TRPO"], report["physics"]["mj_step loop, 1 core"]

    def spaced(rate: float) -> str:
        return f"{rate:,.0f}".replace(",", " ")

    full, trpo, physics = zoo_recipe("throughput_batched_2threads.json")
    k5, _, physics_k5 = zoo_recipe("throughput_batched_2threads_k5.json")
    assert (
        f"trains at {spaced(full['steps_per_s'])} steps/s, {full['steps_per_s'] / physics:.2f} of the one-core physics "
        f"rate and {full['steps_per_s'] / trpo['steps_per_s']:.2f}× sb3-contrib TRPO on the same path" in text
    )
    assert f"{spaced(k5['steps_per_s'])} steps/s, {k5['steps_per_s'] / physics_k5:.2f}" in text
    # the rerun with the humanoid entry's own curvature sub-sample, bare and inside sb3-gae train's stack
    report = json.loads((RESULTS / "throughput_batched_recipe.json").read_text(encoding="utf-8"))["batched_report"][humanoid]
    rows = {r["vec_env"]: r for r in report["zoo_recipe"] if r["algo"] == "GAETRPO"}
    one_core = report["physics"]["mj_step loop, 1 core"]
    assert all(r["n_envs"] == 32 and r["batch"] == 16384 for r in rows.values())
    bare, stack, gait = rows["batched"], rows["zoo"], rows["zoo+gait"]
    assert f"{spaced(bare['steps_per_s'])} steps/s, {bare['steps_per_s'] / one_core:.2f} of that day's physics" in text
    assert f"{spaced(stack['steps_per_s'])} ({stack['steps_per_s'] / one_core:.2f}) inside" in text
    assert f"{spaced(gait['steps_per_s'])} ({gait['steps_per_s'] / one_core:.2f}) from the committed gait model" in text


def test_recipe_repeats():
    """The README's rate of sb3-gae train itself: its repeats against the physics measured around each run."""
    text = bullet("Throughput")
    path = RESULTS / "speed/zoo_stack_ab" / "recipe_repeats_534cfe4.json"
    assert "benchmarks/results/speed/zoo_stack_ab/" in text
    repeats = json.loads(path.read_text(encoding="utf-8"))["batched_report"]["recipe_repeats"]["GaeHumanoid-v0"]["repeats"]
    rates = [r["sb3_gae_train"]["steps_per_s"] for r in repeats]
    ratios = [r["sb3_gae_train"]["steps_per_s"] / np.mean(r["physics_before_after"]) for r in repeats]
    gait = [r["zoo_gait"]["steps_per_s"] / np.mean(r["physics_before_after"]) for r in repeats]
    assert np.allclose(ratios, [r["ratio_train"] for r in repeats])  # the ratio is to the mean around the run

    def spaced(rate: float) -> str:
        return f"{rate:,.0f}".replace(",", " ")

    assert f"made {spaced(min(rates))}–{spaced(max(rates))} steps/s over {len(repeats)} repeats" in text
    assert f"{min(ratios):.2f}–{max(ratios):.2f} of the one-core physics rate measured around" in text
    gait_span = f"{min(gait):.2f}–{max(gait):.2f}, median {np.median(gait):.2f}"
    assert f"(median {np.median(ratios):.2f}; from the gait model {gait_span};" in text


def test_physics_helper_numbers():
    """The README's rate of sb3-gae train with the physics helper, and the helper's A/B, from their result files."""
    text = bullet("Throughput")
    path = RESULTS / "speed/physics_helper" / "recipe_repeats.json"
    assert "benchmarks/results/speed/physics_helper/" in text
    report = json.loads(path.read_text(encoding="utf-8"))["batched_report"]["recipe_repeats"]["GaeHumanoid-v0"]
    repeats = report["repeats"]
    rates = [r["sb3_gae_train"]["steps_per_s"] for r in repeats]
    ratios = [rate / np.mean(r["physics_before_after"]) for rate, r in zip(rates, repeats, strict=True)]
    speedups = [rate / r["sb3_gae_train_helper_off"]["steps_per_s"] for rate, r in zip(rates, repeats, strict=True)]
    assert np.allclose(ratios, [r["ratio_train"] for r in repeats])

    def spaced(rate: float) -> str:
        return f"{rate:,.0f}".replace(",", " ")

    assert f"made {spaced(min(rates))}–{spaced(max(rates))} steps/s over {len(repeats)} repeats" in text
    assert f"**{min(ratios):.2f}–{max(ratios):.2f} of the physics rate (median {np.median(ratios):.2f})**" in text
    assert f"{min(speedups):.2f}–{max(speedups):.2f}× its rate with `--physics-helper off`" in text
    assert f"(median {np.median(speedups):.2f})" in text
    assert min(ratios) >= 0.5  # "issue 14's goal on every repeat" (docs/vector_envs.md, the changelog)
    second = json.loads((RESULTS / "speed/physics_helper" / "recipe_repeats_before.json").read_text(encoding="utf-8"))
    rows = second["batched_report"]["recipe_repeats"]["GaeHumanoid-v0"]["repeats"]
    ratios = [r["sb3_gae_train"]["steps_per_s"] / np.mean(r["physics_before_after"]) for r in rows]
    times = [r["sb3_gae_train"]["steps_per_s"] / r["gaetrpo_before_steps_per_s"] for r in rows]
    assert min(ratios) >= 0.5 and min(times) >= 3  # issue 14's two goals, every repeat
    assert "0.54–0.74 of the physics rate (median 0.58)**" in text  # (the first run, above)
    assert f"{min(ratios):.2f}–{max(ratios):.2f} (median {np.median(ratios):.2f})" in text
    assert f"{min(times):.1f}–{max(times):.1f}× GAETRPO before issue 14 timed in the same repeats" in text
    docs = " ".join((ROOT / "docs" / "vector_envs.md").read_text(encoding="utf-8").split())
    ab = json.loads((RESULTS / "speed/physics_helper" / "helper_ab.json").read_text(encoding="utf-8"))["batched_report"]
    for start, label in (("scratch", "from scratch"), ("gait model", "from the gait model")):
        row = ab["helper_ab"][f"GaeHumanoid-v0, {start}"]
        off, on = (spaced(float(np.median(row["steps_per_s"][k]))) for k in ("off", "on"))
        pairs = f"{row['pairs_faster_with_helper']} of {len(row['time_ratio_on_over_off'])}"
        assert f"| {label} | {off} | {on} | {row['median_time_ratio']:.3f} | {pairs} |" in docs


def test_evaluation_cost():
    """The README's cost of rl-zoo3's default evaluation in a gait run is eval_cost.py's committed result."""
    text = " ".join(section("## rl-zoo runs, the command line and TensorBoard").split())
    result = json.loads((RESULTS / "eval_cost.json").read_text(encoding="utf-8"))
    one, batched = result["1 env"]["wall_s"], result["5 batched worlds"]["wall_s"]
    assert result["episodes"] == 5 and result["eval_freq"] == 25_000
    assert f"{one:.2f} s per evaluation against {result['training_s_per_eval_freq']:.2f} s for 25 000 steps" in text
    assert f"{100 * result['eval_share_default']:.0f} % of the run" in text and f"as one batch ({batched:.2f} s)" in text


def test_critic_ablation():
    text = bullet("Critic ablation")
    settings = grid("critic_ablation")
    assert f"{settings['seeds']} seeds, {settings['n_timesteps'] // 1000}k steps" in text
    rows = summary("critic_ablation")
    for env in settings["envs"]:  # "learn about equally fast": areas under the curve within 10 % of each other
        aucs = [row["auc_mean"] for (e, _), row in rows.items() if e == env]
        assert env in text and max(aucs) <= 1.1 * min(aucs)
    # "only the trust-region one keeps Eq. 26's constraint": mean constraint reached over training, against ε = 0.05
    constraint = per_run("critic_ablation", "vf_constraint", np.mean)
    for (env, label), values in constraint.items():
        assert (np.mean(values) <= 0.05) == (label == "trust_region"), (env, label)


def test_robots_first_reward():
    text = bullet("The robots, first reward")
    settings = grid("robots_learnable")
    assert f"{settings['seeds']} seeds, {settings['n_timesteps'] // 1000}k steps" in text
    # "forward velocity ... last": the mean of the last 7 iterations (≈ 14 000 steps), then over seeds
    velocity = {key: np.mean(v) for key, v in per_run("robots_learnable", "x_velocity_mean", lambda v: v[-7:].mean()).items()}
    first = per_run("robots_learnable", "x_velocity_mean", lambda v: v[:5].mean())

    def speed(x: float) -> str:
        return f"{x:.2f}".replace("-", "−") if round(x, 2) != 0 else "0.00"

    for env in ("GaeHumanoid-v0", "GaeTARS-v0"):
        trained, random = velocity[(env, "GAETRPO lambda=0.96")], velocity[(env, "random policy")]
        quoted = rf"to {speed(trained)} m/s on {env} \(random(?: policy)?: {speed(random)}\)"
        assert re.search(quoted, text), quoted
    assert np.mean(first[("GaeHumanoid-v0", "GAETRPO lambda=0.96")]) < 0  # "rises from below zero"


def test_gradient_diagnostics():
    text = bullet("Gradient diagnostics")
    match = re.search(r"at the models' γ = ([\d.]+)", text)
    assert match, "the bullet names the γ its numbers are for"
    gamma = match.group(1)
    with open(ROOT / "benchmarks" / "gradient_diagnostics" / "summary.csv", newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["estimator"] == "gae" and float(r["gamma"]) == float(gamma)]
    stat = {(r["env"], r["checkpoint"], float(r["lam"])): r for r in rows}
    cases = sorted({key[:2] for key in stat})
    falls = [float(stat[(*c, 1.0)]["rel_variance"]) / float(stat[(*c, 0.0)]["rel_variance"]) for c in cases]
    assert len(cases) == 4 and f"falls {min(falls):.0f}–{max(falls):.0f}×" in text
    for c in cases:  # "its bias rises"
        assert float(stat[(*c, 0.0)]["rel_bias2"]) > float(stat[(*c, 1.0)]["rel_bias2"])
    for env in {c[0] for c in cases}:  # "less so once the value function is better" (the late checkpoint)
        assert float(stat[(env, "late", 0.9)]["rel_bias2"]) < float(stat[(env, "early", 0.9)]["rel_bias2"])


# ----------------------------------------------------------------------------------------- the Gaits table

GAIT_ROW = re.compile(r"^\| `(Gae\w+-v0)`, seed (\d+) \| ([^|]+) \| ([\d.]+) m/s \| ([^|]+) \| ([^|]+) \|$", re.M)


def gait_evaluations() -> dict[tuple[str, int], dict[str, Any]]:
    """(robot, seed) -> the ``eval.json`` of each committed gait run (the seed read from the command that trained it)."""
    out = {}
    for path in sorted((RESULTS / "gait").glob("Gae*-v0/**/eval.json")):
        robot = path.relative_to(RESULTS / "gait").parts[0]
        data = json.loads(path.read_text(encoding="utf-8"))
        command = (path.parent / "command.txt").read_text(encoding="utf-8")
        assert data["command"].strip() == command.strip() and f"--env {robot} " in command
        seed = int(re.search(r"--seed (\d+)", command).group(1))
        assert (robot, seed) not in out
        config = (path.parent / "config.yml").read_text(encoding="utf-8")
        data["n_timesteps"] = float(re.search(r"- n_timesteps\n\s+- ([\d.e+]+)", config).group(1))
        out[(robot, seed)] = data
    return out


def test_gait_table():
    text = section("### Gaits")
    evaluations = gait_evaluations()
    rows = GAIT_ROW.findall(text)
    assert {(robot, int(seed)) for robot, seed, *_ in rows} == set(evaluations)  # every committed seed, no other
    seeds = sorted({seed for _, seed in evaluations})
    assert f"seeds {', '.join(map(str, seeds[:-1]))} and {seeds[-1]};" in text
    from sb3_gae.zoo import hyperparams_dir, load_hyperparams_file

    zoo = load_hyperparams_file(hyperparams_dir() / "gae_trpo.yml")
    for robot in {robot for robot, _ in evaluations}:  # every run at the zoo entry's budget, which the text names
        budgets = {data["n_timesteps"] for (r, _), data in evaluations.items() if r == robot}
        assert budgets == {float(zoo[robot]["n_timesteps"])}, robot
        mantissa, exponent = f"{budgets.pop():e}".split("e")
        assert f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)} steps for `{robot}`" in text, robot
    n_episodes = {len(data["episodes"]) for data in evaluations.values()}
    assert len(n_episodes) == 1 and f"Deterministic evaluation, {n_episodes.pop()} episodes per seed" in text
    dt = float(re.search(r"the control step is ([\d.]+) s", README).group(1))
    targets = {
        robot: tuple(map(float, m)) for robot, *m in re.findall(r"`(Gae\w+-v0)`.*≥ (\d+) steps at ≥ ([\d.]+) m/s", text)
    }
    assert set(targets) == {robot for robot, _ in evaluations}
    for robot, seed, length, speed, verdict, gait in rows:
        episodes = evaluations[(robot, int(seed))]["episodes"]
        lengths = [e["length"] for e in episodes]
        mean_length, mean_speed = float(np.mean(lengths)), float(np.mean([e["forward_speed"] for e in episodes]))
        if min(lengths) == max(lengths):
            assert length.strip() == f"{lengths[0]} (all {len(lengths)})", (robot, seed)
        else:
            assert length.strip() == f"{mean_length:.0f} ({min(lengths)}–{max(lengths)})", (robot, seed)
        assert speed == f"{mean_speed:.2f}", (robot, seed)
        check_verdict(verdict, mean_length, mean_speed, *targets[robot])
        for seconds in re.findall(r"after ≈ ([\d.]+) s", gait):  # an episode's duration: length × control step
            assert seconds == f"{mean_length * dt:.1f}", (robot, seed)
        for low, high in re.findall(r"after (\d+)–(\d+) s", gait):
            assert (int(low), int(high)) == (round(min(lengths) * dt), round(max(lengths) * dt)), (robot, seed)


def check_verdict(verdict: str, length: float, speed: float, target_length: float, target_speed: float) -> None:
    """The target column: "met", "missed", or which of length and speed is met or how many per cent short."""
    length_ok, speed_ok = length >= target_length, speed >= target_speed
    verdict = verdict.split(":")[-1].strip()
    if verdict == "met":
        assert length_ok and speed_ok
        return
    assert not (length_ok and speed_ok), verdict
    if verdict == "missed":
        return
    for part in verdict.split(","):
        what, _, state = part.strip().partition(" ")
        reached, goal, ok = (length, target_length, length_ok) if what == "length" else (speed, target_speed, speed_ok)
        assert what in ("length", "speed"), verdict
        if state == "met":
            assert ok, verdict
        else:
            assert not ok and state == f"{100 * (1 - reached / goal):.0f} % short", (verdict, reached, goal)


def test_gait_verdicts():
    """The rules of the target column, on made-up cases (1000 steps at 2 m/s meets ≥ 800 at ≥ 1.0, and so on)."""
    check_verdict("≥ 800 steps at ≥ 1.0 m/s: met", 1000, 2.0, 800, 1.0)
    check_verdict("length 20 % short", 640, 0.9, 800, 0.8)
    check_verdict("length met, speed 15 % short", 900, 0.68, 800, 0.8)
    for wrong in [("met", 640, 0.9), ("length 19 % short", 640, 0.9), ("missed", 900, 0.9), ("length met", 700, 0.5)]:
        with pytest.raises(AssertionError):
            check_verdict(wrong[0], wrong[1], wrong[2], 800, 0.8)


# ----------------------------------------------------------------------------------------- numbers that are the code's


def test_parameter_table_is_the_constructor():
    """The README's table of GAETRPO's parameters: the signature's defaults, the critic's as ``critic_options`` fills them."""
    import ast
    import inspect

    from sb3_gae import GAETRPO
    from sb3_gae.common.validation import critic_options

    signature = inspect.signature(GAETRPO).parameters
    names = ("vf_target_kl", "vf_cg_max_steps", "vf_cg_damping", "vf_steps", "batch_size", "n_critic_updates")
    defaults = {name: p.default for name, p in signature.items()}
    defaults.update(zip(names, critic_options("trust_region", None, None, None, None, None, None), strict=True))
    table = re.findall(r"^\| ((?:`\w+`(?:, )?)+) \| ([^|]+) \|", section("## Use"), re.M)
    seen, skipped = set(), []
    for cell, values in table:
        row = re.findall(r"`(\w+)`", cell)
        try:
            parsed = ast.literal_eval(f"({values.strip().strip('`')},)")
        except (ValueError, SyntaxError):
            skipped += row
            continue
        assert dict(zip(row, parsed, strict=True)) == {name: defaults[name] for name in row}, cell
        seen |= set(row)
    assert skipped == ["policy_kwargs"] and len(seen) >= 15  # the one row in words: the paper's networks


def test_environment_table_is_the_envs():
    import inspect

    import gymnasium as gym

    import gae_envs

    rows = re.findall(r"^\| `(Gae\w+-v0)` \| [^|]+ \| ([^|]+) \| `([^`]+)` \| ([^|]+) \| [^|]+ < ([\d.]+) m \|$", README, re.M)
    assert {row[0] for row in rows} == set(gae_envs.ENV_IDS)
    for env_id, observation, action, reward, fall in rows:
        env = gym.make(env_id)
        unwrapped: Any = env.unwrapped
        kwargs = {k: p.default for k, p in inspect.signature(type(unwrapped).__init__).parameters.items()}
        n_obs, nq, nv = map(int, re.fullmatch(r"(\d+) = qpos (\d+) \+ qvel (\d+)", observation.strip()).groups())
        assert (n_obs, nq, nv) == (env.observation_space.shape[0], unwrapped.model.nq, unwrapped.model.nv)
        low, high, n_act = re.fullmatch(r"Box\((-?\d+), (\d+), \((\d+),\)\)", action).groups()
        space = env.action_space
        assert (float(low), float(high), int(n_act)) == (space.low.min(), space.high.max(), space.shape[0])
        ctrl, impact, alive = re.fullmatch(r"v − ([\de.-]+)‖τ‖² − ([\de.-]+) e² \+ ([\d.]+)", reward.strip()).groups()
        assert kwargs["forward_reward_weight"] == 1.0 and float(ctrl) == kwargs["ctrl_cost_weight"]
        assert (float(impact), float(alive), float(fall)) == (
            kwargs["impact_cost_weight"],
            kwargs["alive_reward"],
            kwargs["fall_threshold"],
        )
        assert f"the control step is {unwrapped.dt:g} s" in README
        assert f"episodes are capped at\n{env.spec.max_episode_steps} steps" in README
        env.close()


def test_env_step_cost_table_in_the_env_docs():
    """docs/envs.md's step-cost table: the compiled step's idle run and the code before it (the kernel, b27ae3f) in
    the same window, to the printed rounding, and the verdict on issue 14's 1.5×."""
    docs = " ".join((ROOT / "docs" / "envs.md").read_text(encoding="utf-8").split())
    before, now = (
        {(r["env"], r["policy"]): r for r in json.loads((RESULTS / "env_step" / name).read_text(encoding="utf-8"))["rows"]}
        for name in ("before_compiled_idle.json", "compiled_idle.json")
    )
    assert before.keys() == now.keys() and len(now) == 4
    for key, r in now.items():
        old = before[key]
        row = (
            f"| {key[0]} | {key[1]} | {r['physics_us']:.1f} | {r['raw_env_us']:.1f} ({r['raw_ratio']:.2f}×) "
            f"| {r['gym_make_env_us']:.1f} ({r['gym_make_ratio']:.2f}×) "
            f"| {r['python_calls_env_us']:.1f} ({r['python_calls_ratio']:.2f}×) "
            f"| {old['raw_env_us']:.1f} ({old['raw_ratio']:.2f}×) |"
        )
        assert row in docs, row
        assert r["raw_ratio"] < old["raw_ratio"] and r["raw_ratio"] < r["python_calls_ratio"]
    raw = [r["raw_ratio"] for r in now.values()]
    wrapped = [r["gym_make_ratio"] for r in now.values()]
    assert f"raw {min(raw):.2f}–{max(raw):.2f}×" in docs
    assert f"through `gym.make` {min(wrapped):.2f}–{max(wrapped):.2f}×" in docs
    if max(raw) <= 1.5:
        assert "issue 14's ≤ 1.5× is reached" in docs
    else:
        assert "issue 14's ≤ 1.5× is not reached" in docs
