"""
The update-cost study of the results page: what an iteration of the documented MuJoCo commands costs against the
env's own step rate (the profile, the end-to-end rates, the ``torch.compile`` bound), and the README's gait command
alone on the machine. Every number is read from a committed result file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from results_python_line import gait_span, python_line_runs
from results_tables import RESULTS, Row, Study, read_json, rel, sci, spaced, table

#: the end-to-end rate the update-cost study is judged against, as a share of the raw env rate
RATE_GOAL = 0.5
#: the minutes the README's gait command (1.5e7 steps) should take with the machine to itself
GAIT_MINUTES_GOAL = 10
#: what a second implementation must gain end to end to stay
SECOND_PATH_GAIN = 1.15
PROFILES = {"Hopper-v5": "update_hopper_v5", "Walker2d-v5": "update_walker2d_v5"}
#: the profile's categories, grouped as the study reports them
GROUPS = {
    "env steps (wrappers included)": ["env_step"],
    "collector forward passes": ["rollout_policy_forward"],
    "policy step: Fisher products": ["policy_cg_fisher_products"],
    "policy step: the rest": ["policy_setup", "policy_cg_vector_ops", "policy_line_search"],
    "value step (Eq. 26)": ["critic_gauss_newton_products", "critic_setup", "critic_cg_vector_ops", "critic_line_search"],
    "evaluation": ["evaluation"],
    "logging and callbacks": ["logging_callbacks"],
    "the rest (collector loop, buffer, setup)": ["rollout_buffer", "update_other", "unattributed"],
}
#: GAETRPO.train: the policy and value steps and the rest of the update (explained variance, the value check)
UPDATE = [name for group in list(GROUPS)[2:5] for name in GROUPS[group]] + ["update_other"]
RATE_COLUMNS = {"gae_trpo": "GAETRPO", "gae_trpo_no_eval": "GAETRPO, no evaluation", "trpo": "TRPO (zoo)", "ppo": "PPO (zoo)"}
COMPILE_PIECES = {
    "fisher": "Fisher product",
    "gauss_newton": "Gauss–Newton product",
    "rollout_forward": "collector forward pass",
}


def _profile(env: str) -> tuple[Path, dict[str, Any]]:
    path = RESULTS / "profiles" / PROFILES[env] / "double_backward.json"
    return path, read_json(path)


def _rate_cell(run: dict[str, Any] | None) -> str:
    return "–" if run is None else f"{spaced(run['fps'])} ({run['ratio_to_raw']:.2f})"


def _compile_table(data: dict[str, Any]) -> list[str]:
    body = [
        [
            COMPILE_PIECES[name],
            f"{piece['eager_ms']:.3f}",
            f"{piece['compiled_ms']:.3f}",
            f"{piece['eager_ms'] / piece['compiled_ms']:.2f}×",
            f"{piece['compile_s']:.1f}",
        ]
        for name, piece in data["pieces"].items()
    ]
    return table(["piece", "eager ms", "compiled ms", "per call", "compile s"], body)


def _rates() -> tuple[Path, dict[str, Any], list[list[str]], dict[str, float]]:
    """The end-to-end rates: the file, its data, the table's rows and GAETRPO's share of the raw rate per env."""
    path = RESULTS / "speed" / "update_rate.json"
    rates = read_json(path)
    body, ratios = [], {}
    for env, result in rates["results"].items():
        runs = result["runs"]
        body.append([f"{env} ({spaced(result['raw_env_steps_per_s'])})", *(_rate_cell(runs.get(k)) for k in RATE_COLUMNS)])
        ratios[env] = runs["gae_trpo"]["ratio_to_raw"]
    return path, rates, body, ratios


def _alone_verdict() -> tuple[list[str], list[str]]:
    """The README's gait command alone on the machine, against its goal in minutes: (files, verdict lines)."""
    folder = RESULTS / "python_line_alone"
    alone = python_line_runs(folder)
    if not alone:
        return [], []
    walls = [run["wall_s"] for run in alone.values()]
    over = max(walls) / 60 - GAIT_MINUTES_GOAL
    judged = "met" if over <= 0 else f"missed by {over:.1f}"
    seeds = ", ".join(str(seed) for _, seed in sorted(alone))
    walls_text = ", ".join(f"{wall:.0f} s" for wall in walls)
    line = (
        f"- The README's gait command alone on the machine, `--physics-helper auto` on (`benchmarks/python_line.py "
        f"--kinds train`, seed{'s' * (len(alone) > 1)} {seeds}): {sci(next(iter(alone.values()))['steps'])} steps in "
        f"{walls_text} (goal ≤ {GAIT_MINUTES_GOAL} minutes: {judged}), ending at {gait_span(list(alone.values()))}."
    )
    return sorted(rel(path) for path in folder.glob("*_seed*.json")), [line]


def _compile_verdict(projection: dict[str, Any]) -> str:
    return (
        f"- `torch.compile` of the Fisher and Gauss–Newton products and of the collector's forward pass, all three at "
        f"once, could save {projection['saved_s']:.0f} s of the {projection['wall_s']:.0f} s of 1M Hopper-v5 steps and "
        f"costs {projection['compile_s']:.0f} s to compile: at most {projection['ratio']:.2f}× end to end, "
        f"{'under' if projection['ratio'] < SECOND_PATH_GAIN else 'over'} the {SECOND_PATH_GAIN:.2f}× a second path "
        "must pay. `torch.func` products without compiling were slower than double backward; hand-written products "
        "paid about 1.11× (docs/benchmarks.md, the 15 % rule): neither is kept."
    )


def _update_extra(profile_rows: list[list[str]], compiled: dict[str, Any], rates: dict[str, Any]) -> list[str]:
    """The profile's shares and the compile timings, below the rates."""
    extra = [
        "Shares of the wall time (%) of the documented command, by category (`benchmarks/profile_update.py`, 50 000 "
        "steps, idle machine):",
        "",
        *table(["env", *GROUPS], profile_rows),
        "",
        f"`torch.compile` against eager on {compiled['env']}'s model and batch, {compiled.get('torch_threads', '?')} "
        "torch threads, per call:",
        "",
        *_compile_table(compiled),
    ]
    helper = rates["results"].get("GaeHumanoid-v0", {}).get("runs", {}).get("gae_trpo_helper_on")
    if helper is not None:
        extra += [
            "",
            f"GaeHumanoid-v0 is the robots' gait command at {rates['gait_steps']} steps, its raw rate that of the batched "
            f"env of 32 worlds; with `--physics-helper on` it ran at {_rate_cell(helper)}.",
        ]
    return extra


def update_cost_study() -> Study:
    rates_path, rates, body, ratios = _rates()
    compile_path = RESULTS / "speed" / "update_compile_hopper_v5.json"
    compiled = read_json(compile_path)
    files, shares, profile_rows, commands = [rel(rates_path)], {}, [], [rates["script"]]
    for env in PROFILES:
        path, profile = _profile(env)
        files.append(rel(path))
        shares[env] = sum(profile["shares"][name] for name in UPDATE)
        profile_rows.append([env, *(f"{100 * sum(profile['shares'][n] for n in names):.1f}" for names in GROUPS.values())])
        commands.append(f"python benchmarks/profile_update.py --env {env} -n 50000 --out {rel(path)}")
    missed = [env for env in PROFILES if ratios[env] < RATE_GOAL]
    bound = {env: 1 / (1 - share) for env, share in shares.items()}
    verdict = [
        f"- {env}: {ratios[env]:.2f} of the raw env rate end to end, evaluation included (goal ≥ {RATE_GOAL}: "
        f"{'missed by ' + format(RATE_GOAL - ratios[env], '.2f') if env in missed else 'met'}); the update is "
        f"{100 * shares[env]:.0f} % of the wall time, so a free update would give at most {bound[env]:.2f}×."
        for env in PROFILES
    ]
    verdict.append(_compile_verdict(compiled["projection"]))
    verdict.append(
        "- What is left is the env steps through the zoo's wrappers (DummyVecEnv, Monitor, VecNormalize) and the "
        "collector's per-step forward pass on 2 observations: the cost of SB3's collector at 2 envs, which a faster "
        "update cannot remove."
    )
    alone_files, alone_verdict = _alone_verdict()
    rows = [
        Row(
            "Update cost, Hopper-v5 and Walker2d-v5, the tuned entries",
            " and ".join(f"{ratios[env]:.2f}" for env in PROFILES) + f" of the raw env rate (goal {RATE_GOAL})",
            f"{'missed' if missed else 'met'}; a free update would give at most {max(bound.values()):.2f}×",
        )
    ]
    return Study(
        title="The update at small batches",
        compared=(
            "The documented `sb3-gae train --algo gae_trpo --env Hopper-v5` (and Walker2d-v5) with and without "
            "evaluation, against sb3-contrib TRPO and SB3 PPO at their zoo entries: each run's last logged steps/s "
            "over the raw env rate (`gym.make(env)`, random actions, one core) measured in the same run, with the "
            "background trainings paused; in brackets, that share."
        ),
        files=[*files, rel(compile_path), *alone_files],
        commands=[*commands, compiled["command"]],
        table=table(["env (raw steps/s)", *RATE_COLUMNS.values()], body),
        verdict=verdict + alone_verdict,
        extra=_update_extra(profile_rows, compiled, rates),
        provenance=[
            f"- `{rel(rates_path)}`: {rates['machine']['cpus']} CPUs, {rates['machine']['platform']}, numpy "
            f"{rates['machine']['numpy']}.",
            f"- `{rel(compile_path)}`: torch {compiled['torch']}, Python {compiled['python']}, {compiled['machine']}.",
        ],
        rows=rows,
    )
