"""
The superseded studies of the results page (``benchmarks/results/archive/``): what they measured under the code,
rewards and zoo entries of their time, and what replaced them (``archive/README.md``).
"""

from __future__ import annotations

import numpy as np
from results_tables import (
    RESULTS,
    Study,
    curves,
    grid,
    lam,
    per_run,
    pm,
    provenance,
    rel,
    report_commands,
    sci,
    span,
    summary,
    sweep_table,
)

ARCHIVE = RESULTS / "archive"


def figures_1m_study() -> Study:
    humanoid = {label: row for (_, label), row in summary(ARCHIVE / "fig4_humanoid_1m").items()}
    tars = list(summary(ARCHIVE / "fig5_tars_1m").values())
    zero = humanoid.pop("lambda=0")
    others = sorted(row["final_return_mean"] for row in humanoid.values())
    leader = max(humanoid, key=lambda label: humanoid[label]["final_return_mean"])
    gap = humanoid[leader]["final_return_mean"] - humanoid["lambda=1"]["final_return_mean"]
    separate = any(
        abs(a["final_return_mean"] - b["final_return_mean"]) > a["final_return_se"] + b["final_return_se"]
        for a in tars
        for b in tars
    )
    finals = per_run(ARCHIVE / "fig5_tars_1m", "return_mean", lambda v: v[-max(1, round(0.1 * v.size)) :].mean())
    zero_finals = sorted(finals["GaeTARS-v0", "lambda=0"])
    carried = np.mean(zero_finals[:-1]) < min(np.mean(f) for key, f in finals.items() if key[1] != "lambda=0")
    folders = [ARCHIVE / "fig4_humanoid_1m", ARCHIVE / "fig5_tars_1m"]
    settings = grid("fig4_humanoid_1m")
    assert {k: v for k, v in settings.items() if k in ("seeds", "n_timesteps")} == {
        k: v for k, v in grid("fig5_tars_1m").items() if k in ("seeds", "n_timesteps")
    }
    return Study(
        title="Archived Figures 4 and 5 at 1M steps",
        compared=(
            f"λ on both robots with their first reward and TARS's narrow stance, {settings['seeds']} seeds × "
            f"{sci(settings['n_timesteps'])} steps per λ."
        ),
        files=[f"{rel(folder)}/summary.json" for folder in folders],
        commands=[line for folder in folders for line in report_commands(folder)],
        table=sweep_table({**summary(folders[0]), **summary(folders[1])}, 1),
        verdict=[
            f"- Humanoid: λ = 0 {'behind' if zero['final_return_mean'] < others[0] else 'not behind'} (final "
            f"{pm(zero['final_return_mean'], zero['final_return_se'], 1)} against {span(others, 1)}); {lam(leader)} leads, "
            f"λ = 1 {'within' if 0 < gap < humanoid[leader]['final_return_se'] else 'outside'} its standard error.",
            f"- TARS: the λs {'separate' if separate else 'do not separate'}; without its best seed λ = 0 has "
            f"{'the lowest' if carried else 'not the lowest'} mean final (its mean is carried by one seed).",
        ],
        plots=[path for folder in folders for path in curves(folder)],
        provenance=[line for folder in folders for line in provenance(folder)],
    )


def peers_untuned_study() -> Study:
    folder = ARCHIVE / "peers_mujoco"
    rows = summary(folder)
    final = {key: row["final_return_mean"] for key, row in rows.items()}
    verdict = []
    for env in sorted({env for env, _ in rows}):
        gae, trpo, ppo = rows[env, "GAETRPO (zoo)"], rows[env, "TRPO (zoo)"], rows[env, "PPO (zoo)"]
        level = abs(gae["final_return_mean"] - ppo["final_return_mean"]) < gae["final_return_se"] + ppo["final_return_se"]
        above = gae["final_return_mean"] > ppo["final_return_mean"]
        relation = "level with" if level else ("above" if above else "below")
        fastest = min((k for k in rows if k[0] == env), key=lambda k: rows[k]["wall_s_mean"])[1]
        verdict.append(
            f"- **{env}**: GAETRPO {pm(gae['final_return_mean'], gae['final_return_std'])} (mean ± std) "
            f"{'below' if final[env, 'GAETRPO (zoo)'] < final[env, 'TRPO (zoo)'] else 'at or above'} TRPO's "
            f"{pm(trpo['final_return_mean'], trpo['final_return_std'])}; "
            f"{relation} PPO's "
            f"{pm(ppo['final_return_mean'], ppo['final_return_std'])}; least wall time: {fastest}."
        )
    walls = {
        algo: [row["wall_s_mean"] for (_, label), row in rows.items() if label == f"{algo} (zoo)"]
        for algo in ("GAETRPO", "TRPO", "PPO")
    }
    verdict.append("- Wall s per run, range over the envs: " + ", ".join(f"{a} {span(w, 0)}" for a, w in walls.items()) + ".")
    settings = grid("peers_mujoco")
    return Study(
        title="Archived MuJoCo tasks with the untuned entries",
        compared=(
            f"GAETRPO's untuned `-v5` zoo entries of the time against rl-zoo3's TRPO and PPO, {settings['seeds']} seeds × "
            f"{sci(settings['n_timesteps'])} steps."
        ),
        files=[f"{rel(folder)}/summary.json"],
        commands=report_commands(folder),
        table=sweep_table(rows, 0),
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
    )


def robots_first_reward_study() -> Study:
    folder = ARCHIVE / "robots_learnable"
    settings = grid("robots_learnable")
    velocity = {key: float(np.mean(v)) for key, v in per_run(folder, "x_velocity_mean", lambda v: v[-7:].mean()).items()}
    first = per_run(folder, "x_velocity_mean", lambda v: v[:5].mean())
    verdict = [
        f"- **{env}**: forward velocity over the last 7 iterations {velocity[env, 'GAETRPO lambda=0.96']:.2f} m/s, "
        f"random policy {velocity[env, 'random policy']:.2f} (first 5 iterations "
        f"{float(np.mean(first[env, 'GAETRPO lambda=0.96'])):.2f})."
        for env in settings["envs"]
    ]
    return Study(
        title="Archived robots with their first reward",
        compared=(
            f"GAETRPO (λ = 0.96) against a random policy on both robots, first reward, {settings['seeds']} seeds × "
            f"{sci(settings['n_timesteps'])} steps."
        ),
        files=[f"{rel(folder)}/summary.json"],
        commands=report_commands(folder),
        table=sweep_table(summary(folder), 1),
        verdict=verdict,
        plots=curves(folder),
        provenance=provenance(folder),
    )
