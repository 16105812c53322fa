"""
The learning studies of the results page: GAETRPO against rl-zoo3's TRPO and PPO on Gymnasium's MuJoCo tasks, what
the paper's critic gains there, the paper's Figures 3-5 and the robots' gaits. Every number is read from a committed
result file and every verdict is computed from those numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from results_tables import (
    RESULTS,
    ROOT,
    Row,
    Study,
    curves,
    grid,
    lam,
    lambda_of,
    paired,
    per_seed,
    pm,
    provenance,
    read_json,
    rel,
    report_commands,
    runs,
    sci,
    seeds_text,
    spaced,
    span,
    summary,
    sweep_table,
    table,
)

PAPER_RANGE = (0.92, 0.98)  # the paper's fastest λ on cart-pole and the humanoid
GAIT_TARGETS = {"GaeHumanoid-v0": (800.0, 1.0), "GaeTARS-v0": (800.0, 0.8)}  # steps, m/s (benchmarks/gait_grid.py)


@dataclass
class Peers:
    """A comparison of GAETRPO against baselines on MuJoCo tasks: one sweep folder, its labels."""

    name: str
    title: str  # the page's section heading (letters, digits and spaces)
    gae: str
    baselines: tuple[str, ...]  # the first is the one GAETRPO is paired with seed by seed
    shown: dict[str, str]


#: every MuJoCo comparison on the page and in the README's table (a new study is one more entry)
MUJOCO = [
    Peers(
        "peers_mujoco_tuned",
        "MuJoCo tasks against TRPO and PPO",
        "GAETRPO (tuned zoo entry)",
        ("TRPO (zoo)", "PPO (zoo)"),
        {"GAETRPO (tuned zoo entry)": "GAETRPO", "TRPO (zoo)": "TRPO", "PPO (zoo)": "PPO"},
    )
]


def steps(n: float) -> str:
    return f"{n / 1e6:g}M steps" if n >= 1e6 else f"{n / 1e3:g}k steps"


def noise(mean: float, se: float) -> str:
    """A paired difference against zero: ahead / level / behind at two standard errors."""
    if abs(mean) < 2 * se:
        return "level within the noise"
    return "ahead" if mean > 0 else "behind"


def against(mean: float, se: float, baseline: str) -> str:
    """``ahead of TRPO`` / ``level with TRPO within the noise`` / ``behind TRPO``."""
    verdict = noise(mean, se)
    return {"ahead": f"ahead of {baseline}", "behind": f"behind {baseline}"}.get(
        verdict, f"level with {baseline} within the noise"
    )


def best_evaluations(folder: Path, key: str) -> dict[tuple[str, str], dict[int, float]]:
    out: dict[tuple[str, str], dict[int, float]] = {}
    for run in runs(folder):
        values = [row[key] for row in run["curve"] if key in row]
        out.setdefault((run["env"], run["label"]), {})[int(run["seed"])] = max(values)
    return out


def walls(folder: Path) -> dict[tuple[str, str], list[float]]:
    out: dict[tuple[str, str], list[float]] = {}
    for run in runs(folder):
        out.setdefault((run["env"], run["label"]), []).append(max(row["wall_s"] for row in run["curve"]))
    return out


def mujoco_rows(spec: Peers, folder: Path, key: str) -> list[list[str]]:
    rows, best, wall = summary(folder), best_evaluations(folder, key), walls(folder)
    body = []
    for env, label in sorted(rows, key=lambda k: (k[0], [spec.gae, *spec.baselines].index(k[1]))):
        row = rows[env, label]
        body.append(
            [
                env,
                spec.shown[label],
                str(row["seeds"]),
                pm(row["final_return_mean"], row["final_return_std"]),
                f"{row['final_return_se']:.0f}",
                pm(row["auc_mean"], row["auc_se"]),
                span(list(best[env, label].values()), 0),
                f"{row['wall_s_mean']:.0f} ({span(wall[env, label], 0)})",
            ]
        )
    return body


def mujoco_study(spec: Peers) -> Study:
    folder, settings = RESULTS / spec.name, grid(spec.name)
    key = settings.get("summary_metric", "eval_return_mean")
    rows, seeds, best = summary(folder), per_seed(folder, key), best_evaluations(folder, key)
    header = ["env", "algorithm", "seeds", "final, mean ± std", "s.e.", "area under the curve ± s.e."]
    lines = table(
        [*header, "best evaluation, range over seeds", "wall s per run, mean (min–max)"], mujoco_rows(spec, folder, key)
    )
    verdict, readme = [], []
    first = spec.baselines[0]
    for env in sorted({env for env, _ in rows}):
        gae, base = rows[env, spec.gae], rows[env, first]
        finals = {s: v[0] for s, v in seeds[env, spec.gae].items()}
        diff, se, ahead, n = paired(finals, {s: v[0] for s, v in seeds[env, first].items()})
        last = min((label for e, label in rows if e == env), key=lambda label: rows[env, label]["final_return_mean"])
        ratios = ", ".join(
            f"{gae['wall_s_mean'] / rows[env, b]['wall_s_mean']:.2f}× {spec.shown[b]}'s" for b in spec.baselines
        )
        drops = [best[env, first][s] - seeds[env, first][s][0] for s in seeds[env, first]]
        at_or_above = "at or above" if gae["final_return_mean"] >= base["final_return_mean"] else "below"
        verdict.append(
            f"- **{env}**: GAETRPO's final mean is {at_or_above} {spec.shown[first]}'s; paired by seed "
            f"{diff:+.0f} ± {se:.0f}, ahead on {ahead} of {n} seeds: {noise(diff, se)}. "
            f"{spec.shown[first]}'s best evaluations are {span(list(best[env, first].values()), 0)} (GAETRPO's "
            f"{span(list(best[env, spec.gae].values()), 0)}); its final is below its best by {span(drops, 0)} per seed. "
            f"GAETRPO's wall time per run is {ratios}; {spec.shown[last]} ends last."
        )
        result = ", ".join(
            f"{spec.shown[label]} {pm(rows[env, label]['final_return_mean'], rows[env, label]['final_return_se'])}"
            for label in (spec.gae, *spec.baselines)
        )
        readme.append(
            Row(
                f"{env}, {steps(settings['n_timesteps'])}, {gae['seeds']} seeds",
                f"final return (mean ± s.e.): {result}",
                f"{against(diff, se, spec.shown[first])} ({diff:+.0f} ± {se:.0f} paired by seed, ahead on {ahead} of {n})",
            )
        )
    return Study(
        title=spec.title,
        compared=(
            f"Each algorithm through `sb3-gae train` with its zoo entry (`benchmarks/grids/{spec.name}.yml`), "
            f"{steps(settings['n_timesteps'])}, seeds {seeds_text(settings['seeds'])}, a deterministic evaluation of "
            f"{settings['eval']['episodes']} episodes every {spaced(settings['eval']['freq'])} steps; final = the mean of the "
            "last 10 % of the evaluations, then over seeds; paired = GAETRPO's final minus the baseline's on the same "
            "seed. Wall times are per run, two runs at a time on the recorded machine."
        ),
        files=[f"{rel(folder)}/summary.json", f"{rel(folder)}/curves.csv"],
        commands=report_commands(folder),
        table=lines,
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
        rows=readme,
    )


def walker_recipe_study() -> Study:
    """The untuned -v5 recipe against the tuned Walker2d-v5 entry, on the same seeds."""
    recipe_folder, tuned_folder = RESULTS / "walker_recipe_seeds37", RESULTS / "peers_mujoco_tuned"
    ((env, label),) = summary(recipe_folder)
    recipe, tuned = summary(recipe_folder)[env, label], summary(tuned_folder)[env, MUJOCO[0].gae]
    a = per_seed(recipe_folder, "eval_return_mean")[env, label]
    b = per_seed(tuned_folder, "eval_return_mean")[env, MUJOCO[0].gae]
    final = paired({s: v[0] for s, v in b.items()}, {s: v[0] for s, v in a.items()})
    area = paired({s: v[1] for s, v in b.items()}, {s: v[1] for s, v in a.items()})
    body = [
        [
            "the -v5 recipe, untuned",
            str(recipe["seeds"]),
            pm(recipe["final_return_mean"], recipe["final_return_se"]),
            pm(recipe["auc_mean"], recipe["auc_se"]),
        ],
        [
            "the tuned entry",
            str(tuned["seeds"]),
            pm(tuned["final_return_mean"], tuned["final_return_se"]),
            pm(tuned["auc_mean"], tuned["auc_se"]),
        ],
    ]
    faster = "the recipe learns faster" if area[2] == 0 else "neither learns faster on every seed"
    return Study(
        title="Walker2d tuned entry against the untuned recipe",
        compared=f"{env}: GAETRPO's untuned `-v5` recipe and its tuned entry, the same protocol and seeds (3–7).",
        files=[f"{rel(recipe_folder)}/summary.json", f"{rel(recipe_folder)}/curves.csv", f"{rel(tuned_folder)}/curves.csv"],
        commands=report_commands(recipe_folder),
        table=table(["variant", "seeds", "final, mean ± s.e.", "area under the curve ± s.e."], body),
        verdict=[
            f"- Finals: tuned − recipe {final[0]:+.0f} ± {final[1]:.0f} paired by seed, the tuned entry ahead on "
            f"{final[2]} of {final[3]}: {noise(final[0], final[1])}.",
            f"- Area under the curve: tuned − recipe {area[0]:+.0f} ± {area[1]:.0f} paired, lower on "
            f"{area[3] - area[2]} of {area[3]} seeds: {faster}.",
        ],
        plots=curves(recipe_folder),
        provenance=provenance(recipe_folder),
    )


def critic_gain_study() -> Study:
    """The MuJoCo ablation: GAETRPO with TRPO's settings, then one change at a time."""
    folder = RESULTS / "mujoco_ablation"
    settings, rows = grid("mujoco_ablation"), summary(RESULTS / "mujoco_ablation")
    base_label, critic = settings["baseline"], "critic: trust region eps=0.2"
    verdict = []
    for env in sorted({env for env, _ in rows}):
        base, tr = rows[env, base_label], rows[env, critic]
        gain = "raised" if tr["final_return_mean"] > base["final_return_mean"] else "did not raise"
        verdict.append(
            f"- **{env}**: one Eq. 26 step in place of TRPO's Adam critic {gain} the final return from "
            f"{pm(base['final_return_mean'], base['final_return_se'])} to "
            f"{pm(tr['final_return_mean'], tr['final_return_se'])} (mean ± s.e.), in "
            f"{tr['wall_s_mean'] / base['wall_s_mean']:.2f}× the wall time."
        )
    return Study(
        title="What the trust region critic gains on MuJoCo",
        compared=(
            f"GAETRPO with rl-zoo3's TRPO settings (`{base_label}`), then one change at a time toward the entry "
            f"GAETRPO had, on {' and '.join(settings['envs'])}: {steps(settings['n_timesteps'])}, seeds "
            f"{seeds_text(settings['seeds'])}, deterministic evaluations."
        ),
        files=[f"{rel(folder)}/summary.json", f"{rel(folder)}/curves.csv"],
        commands=report_commands(folder),
        table=sweep_table(rows, 0),
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
    )


def figure3_study() -> Study:
    folder, settings = RESULTS / "fig3_cartpole", grid("fig3_cartpole")
    rows = {label: row for (_, label), row in summary(folder).items()}
    auc = {label: row["auc_mean"] for label, row in rows.items()}
    best = max(auc, key=auc.__getitem__)
    best_lambda = lambda_of(best)
    inside = best_lambda is not None and PAPER_RANGE[0] <= best_lambda <= PAPER_RANGE[1]
    checks = {
        f"the fastest learning (largest area under the curve) is at {lam(best)}, "
        f"{'inside' if inside else 'outside'} the paper's [{PAPER_RANGE[0]}, {PAPER_RANGE[1]}]": inside,
        "ahead of λ = 1": auc[best] > auc["lambda=1"],
        "λ = 1 ahead of λ = 0": auc["lambda=1"] > auc["lambda=0"],
        f"λ = 0 at {auc['lambda=0'] / auc[best]:.2f} of the best area": auc["lambda=0"] < 0.5 * auc[best],
        "no value function slower than λ = 1": auc["no value function"] < auc["lambda=1"],
    }
    seeds = {row["seeds"] for row in rows.values()}
    assert len(seeds) == 1, seeds
    word = "reproduced" if all(checks.values()) else "not reproduced"
    verdict = [f"- **Figure 3 {word}** ({seeds.pop()} seeds, {len(rows)} variants): " + "; ".join(checks) + "."]
    if not all(checks.values()):
        verdict.append("- Not met: " + "; ".join(claim for claim, ok in checks.items() if not ok) + ".")
    return Study(
        title="Figure 3 the lambda sweep on cart pole",
        compared=(
            f"GAETRPO at each λ and the paper's estimator without a value function on cart-pole (episodes ≤ "
            f"{settings['env_kwargs']['max_episode_steps']} steps), {settings['seeds']} seeds × "
            f"{steps(settings['n_timesteps'])}."
        ),
        files=[f"{rel(folder)}/summary.json", f"{rel(folder)}/curves.csv"],
        commands=report_commands(folder),
        table=sweep_table(summary(folder), 1),
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
        rows=[
            Row(f"Figure 3, cart-pole, {rows[best]['seeds']} seeds", f"fastest learning at {lam(best)}", f"Figure 3 {word}")
        ],
    )


def gait_met(folder: Path) -> dict[str, list[bool]]:
    """label -> whether each seed's committed evaluation meets its robot's gait target."""
    met: dict[str, list[bool]] = {}
    for path in sorted((folder / "evals").glob("*.json")):
        record = read_json(path)
        target = GAIT_TARGETS[record["env"]]
        ok = record["mean"]["length"] >= target[0] and record["mean"]["forward_speed"] >= target[1]
        met.setdefault(record["label"], []).append(ok)
    return met


def gait_budget_verdict(rows: dict[str, dict[str, Any]], met: dict[str, list[bool]]) -> tuple[list[str], list[str]]:
    auc = {label: row["auc_mean"] for label, row in rows.items()}
    best = max(auc, key=auc.__getitem__)
    others = sorted((label for label in rows if label != best), key=lambda label: -auc[label])
    inside = PAPER_RANGE[0] <= (lambda_of(best) or -1) <= PAPER_RANGE[1]
    top = sorted(rows, key=lambda label: -rows[label]["final_return_mean"])[:2]
    a, b = rows[top[0]], rows[top[1]]
    close = abs(a["final_return_mean"] - b["final_return_mean"]) < a["final_return_se"] + b["final_return_se"]
    one = rows["lambda=1"]
    behind = one["final_return_mean"] + one["final_return_se"] < a["final_return_mean"] - a["final_return_se"]
    areas = ", ".join(f"{auc[label]:.1f} at {lam(label)}" for label in others)
    lines = [
        f"- The fastest learning is at {lam(best)}, {'inside' if inside else 'outside'} the paper's "
        f"[{PAPER_RANGE[0]}, {PAPER_RANGE[1]}]: area under the return curve {pm(auc[best], rows[best]['auc_se'], 1)}, "
        f"against {areas}.",
        f"- Final returns: {lam(top[0])} and {lam(top[1])} differ by {'less' if close else 'more'} than their standard "
        f"errors together; λ = 1 ends {'behind' if behind else 'level'} "
        f"({pm(one['final_return_mean'], one['final_return_se'], 1)} against "
        f"{pm(a['final_return_mean'], a['final_return_se'], 1)}).",
        "- Seeds meeting the gait target: "
        + ", ".join(f"{lam(label)} {sum(met[label])} of {len(met[label])}" for label in sorted(met, key=lambda x: -auc[x]))
        + ".",
    ]
    result = f"fastest learning at {lam(best)}; gait target met on {sum(met[best])} of {len(met[best])} seeds there"
    return lines, [result, f"{'inside' if inside else 'outside'} the paper's [{PAPER_RANGE[0]}, {PAPER_RANGE[1]}]"]


def gait_budget_study(name: str, figure: int) -> Study:
    folder, settings = RESULTS / name, grid(name)
    rows = {label: row for (_, label), row in summary(folder).items()}
    met = gait_met(folder)
    assert sum(len(v) for v in met.values()) == len(rows) * settings["seeds"], "one evaluation per run"
    (env,) = settings["envs"]
    verdict, short = gait_budget_verdict(rows, met)
    body = [
        [
            lam(label),
            str(row["seeds"]),
            pm(row["final_return_mean"], row["final_return_se"], 1),
            pm(row["auc_mean"], row["auc_se"], 1),
            f"{sum(met[label])} of {len(met[label])}",
        ]
        for label, row in sorted(rows.items(), key=lambda item: lambda_of(item[0]) or 0.0)
    ]
    target = GAIT_TARGETS[env]
    return Study(
        title=f"Figure {figure} at the gait budget",
        compared=(
            f"{env}: the zoo recipe with only λ changed, {settings['seeds']} seeds × {sci(settings['n_timesteps'])} steps "
            f"per λ; each run played deterministically for 10 episodes (`evals/`) against the gait target "
            f"(≥ {target[0]:.0f} steps at ≥ {target[1]:g} m/s)."
        ),
        files=[f"{rel(folder)}/summary.json", f"{rel(folder)}/curves.csv", f"{rel(folder)}/evals/"],
        commands=[*report_commands(folder), f"python benchmarks/gait_grid.py benchmarks/grids/{name}.yml --out {rel(folder)}"],
        table=table(["λ", "seeds", "final, mean ± s.e.", "area under the curve ± s.e.", "seeds meeting the target"], body),
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
        rows=[
            Row(
                f"Figure {figure}, {env}, {settings['seeds']} seeds × {sci(settings['n_timesteps'])} steps per λ",
                *short,
            )
        ],
    )


def target_verdict(length: float, speed: float, target: tuple[float, float]) -> str:
    """``met``, or which of length and speed is met and how many per cent short the other is."""
    parts = []
    for what, reached, goal in (("length", length, target[0]), ("speed", speed, target[1])):
        parts.append((what, reached >= goal, f"{100 * (1 - reached / goal):.0f} % short"))
    if all(ok for _, ok, _ in parts):
        return "met"
    return ", ".join(f"{what} {'met' if ok else short}" for what, ok, short in parts)


def gait_runs() -> dict[tuple[str, int], dict[str, Any]]:
    """(robot, seed) -> the committed evaluation of each gait run, with its folder and budget."""
    out = {}
    for path in sorted((RESULTS / "gait").glob("Gae*-v0/**/eval.json")):
        if "history" in path.parts:
            continue
        robot = path.relative_to(RESULTS / "gait").parts[0]
        data = read_json(path)
        command = (path.parent / "command.txt").read_text(encoding="utf-8")
        assert data["command"].strip() == command.strip() and f"--env {robot} " in command, path
        seed = int(command.split("--seed ")[1].split()[0])
        assert (robot, seed) not in out, (robot, seed)
        config = (path.parent / "config.yml").read_text(encoding="utf-8")
        data["n_timesteps"] = float(config.split("- n_timesteps\n")[1].split("- ")[1].split()[0])
        data["folder"], data["command"] = path.parent, command.strip().splitlines()[0]
        out[robot, seed] = data
    return out


def gait_row(robot: str, seed: int, data: dict[str, Any]) -> list[str]:
    lengths = [e["length"] for e in data["episodes"]]
    mean_length, speed = float(np.mean(lengths)), float(np.mean([e["forward_speed"] for e in data["episodes"]]))
    shown = f"{lengths[0]} (all {len(lengths)})" if min(lengths) == max(lengths) else f"{mean_length:.0f} ({span(lengths, 0)})"
    flight = data.get("gait_mean", {}).get("flight_fraction")
    return [
        f"`{robot}`",
        str(seed),
        shown,
        f"{speed:.2f}",
        "–" if flight is None else f"{100 * flight:.0f} %",
        target_verdict(mean_length, speed, GAIT_TARGETS[robot]),
    ]


def gaits_study() -> Study:
    evaluations = gait_runs()
    body, rows, plots = [], [], []
    for robot in sorted({robot for robot, _ in evaluations}):
        seeds = sorted(seed for r, seed in evaluations if r == robot)
        budgets = {evaluations[robot, s]["n_timesteps"] for s in seeds}
        assert len(budgets) == 1, (robot, budgets)
        lines = [gait_row(robot, s, evaluations[robot, s]) for s in seeds]
        body += lines
        met = sum(line[-1] == "met" for line in lines)
        best = RESULTS / "gait" / robot  # the robot's own folder holds its best seed
        plots += [rel(path) for path in (best / "gait.gif", best / "strip.png") if path.exists()]
        target = GAIT_TARGETS[robot]
        rows.append(
            Row(
                f"{robot} gait, {sci(budgets.pop())} steps, {len(seeds)} seeds",
                f"≥ {target[0]:.0f} steps at ≥ {target[1]:g} m/s: met on {met} of {len(seeds)} seeds",
                f"best {max(float(line[3]) for line in lines):.2f} m/s",
            )
        )
    return Study(
        title="Gaits of the robots",
        compared=(
            "What `sb3-gae train --algo gae_trpo --env <robot>` learns with the zoo entry, one run per seed; each final "
            "model played deterministically for 10 episodes (`benchmarks/gait_report.py`). Flight: the fraction of steps "
            "with no foot (block) on the floor."
        ),
        files=sorted(rel(data["folder"] / "eval.json") for data in evaluations.values()),
        commands=[
            *sorted({"sb3-gae " + data["command"].split("sb3-gae ", 1)[-1] for data in evaluations.values()}),
            "MUJOCO_GL=egl python benchmarks/gait_report.py <run folder> --episodes 10",
        ],
        table=table(["robot", "seed", "episode length", "forward speed, m/s", "flight", "target"], body),
        verdict=[f"- **{row.what}**: {row.result}; {row.verdict}." for row in rows],
        plots=plots,
        provenance=[
            "- Versions and hardware: not recorded with these runs (`benchmarks/results/gait/README.md` describes them)."
        ],
        rows=rows,
    )


CRITIC_EPSILON = 0.05  # GAETRPO's default vf_target_kl, the bound the trust-region critic keeps


def critic_ablation_study() -> Study:
    folder, settings = RESULTS / "critic_ablation", grid("critic_ablation")
    rows = summary(folder)
    constraint = {key: float(np.mean(v)) for key, v in per_run_mean(folder, "vf_constraint").items()}
    verdict = []
    for env in settings["envs"]:
        aucs = [row["auc_mean"] for (e, _), row in rows.items() if e == env]
        close = max(aucs) <= 1.1 * min(aucs)
        kept = sorted(label for (e, label), value in constraint.items() if e == env and value <= CRITIC_EPSILON)
        verdict.append(
            f"- **{env}**: areas under the curve {span(aucs, 1)}, {'within' if close else 'not within'} 10 % of each "
            f"other; mean constraint reached ≤ ε = {CRITIC_EPSILON} by: {', '.join(kept) or 'none'}."
        )
    return Study(
        title="Critic ablation",
        compared=(
            f"GAETRPO's three critics (trust region, Adam, L-BFGS) on the same λ_v targets, {settings['seeds']} seeds, "
            f"{steps(settings['n_timesteps'])}; the constraint is the critic step's mean (V − V_old)² / (2σ²)."
        ),
        files=[f"{rel(folder)}/summary.json", f"{rel(folder)}/curves.csv"],
        commands=report_commands(folder),
        table=sweep_table(rows, 1),
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
    )


def per_run_mean(folder: Path, key: str) -> dict[tuple[str, str], list[float]]:
    out: dict[tuple[str, str], list[float]] = {}
    for run in runs(folder):
        values = [row[key] for row in run["curve"] if key in row and row[key] == row[key]]
        out.setdefault((run["env"], run["label"]), []).append(float(np.mean(values)))
    return out


def gradient_study() -> Study:
    import csv

    path = ROOT / "benchmarks" / "gradient_diagnostics" / "summary.csv"
    gamma = 0.99
    with open(path, newline="", encoding="utf-8") as handle:
        rows = [r for r in csv.DictReader(handle) if r["estimator"] == "gae" and float(r["gamma"]) == gamma]
    stat = {(r["env"], r["checkpoint"], float(r["lam"])): r for r in rows}
    cases = sorted({key[:2] for key in stat})
    body, falls = [], []
    for env, checkpoint in cases:
        one, zero = stat[env, checkpoint, 1.0], stat[env, checkpoint, 0.0]
        falls.append(float(one["rel_variance"]) / float(zero["rel_variance"]))
        body.append(
            [env, checkpoint, f"{falls[-1]:.0f}×", f"{float(one['rel_bias2']):.3f}", f"{float(zero['rel_bias2']):.3f}"]
        )
    rises = all(float(stat[(*c, 0.0)]["rel_bias2"]) > float(stat[(*c, 1.0)]["rel_bias2"]) for c in cases)
    later = all(float(stat[env, "late", 0.9]["rel_bias2"]) < float(stat[env, "early", 0.9]["rel_bias2"]) for env, _ in cases)
    return Study(
        title="Bias and variance of the gradient estimator",
        compared=(
            f"The policy-gradient estimate of Eq. 17 at each λ on the same rollouts, γ = {gamma}, at an early and a late "
            "checkpoint of one training run per env."
        ),
        files=[rel(path)],
        commands=["python benchmarks/gradient_diagnostics.py", "python benchmarks/gradient_diagnostics.py --replot"],
        table=table(["env", "checkpoint", "variance, λ = 1 over λ = 0", "bias², λ = 1", "bias², λ = 0"], body),
        verdict=[
            f"- From λ = 1 to λ = 0 the variance falls {span(falls, 0)}× over the {len(cases)} cases; the bias "
            f"{'rises in every case' if rises else 'does not rise in every case'}, and at λ = 0.9 it is "
            f"{'lower at the late checkpoint than the early one on every env' if later else 'not lower late on every env'}."
        ],
        plots=["benchmarks/gradient_diagnostics/summary.png"],
        provenance=["- Versions and hardware: as recorded in `benchmarks/gradient_diagnostics/run.json`."],
    )
