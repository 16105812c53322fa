"""
The speed studies of the results page: GAETRPO's training rate against sb3-contrib's TRPO, `sb3-gae train` on the
batched humanoid against its one-core physics rate (with and without the physics helper), what an evaluation costs,
and the single env's step against its physics. Every number is read from a committed result file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from results_tables import RESULTS, Row, Study, read_json, recorded, rel, reproduce, spaced, span, table

HUMANOID = "GaeHumanoid-v0"
PHYSICS = "mj_step loop, 1 core"


def throughput_rows(path: Path) -> dict[tuple[str, int, str], dict[str, Any]]:
    return {(r["env"], r["n_envs"], r["algo"]): r for r in read_json(path)["results"]}


def text_rate(path: Path, algo: str) -> float:
    """steps/s of ``algo`` in a ``throughput.py`` printout (for the one result committed without its JSON)."""
    match = re.search(rf"^{re.escape(algo)}\s+(\d+)\s", path.read_text(encoding="utf-8"), re.M)
    assert match, (path, algo)
    return float(match.group(1))


def throughput_study() -> Study:
    path = RESULTS / "throughput.json"
    rows, config = throughput_rows(path), read_json(path)["config"]
    body = []
    for env in config["envs"]:
        for n in config["n_envs"]:
            gae, trpo = rows[env, n, "GAETRPO"], rows[env, n, "TRPO"]
            body.append(
                [
                    env,
                    str(n),
                    spaced(gae["steps_per_s"]),
                    spaced(trpo["steps_per_s"]),
                    f"{gae['steps_per_s'] / trpo['steps_per_s']:.2f}×",
                    f"{gae['train_s_per_batch'] / trpo['train_s_per_batch']:.2f}×",
                    f"{gae['fraction_of_raw']:.2f}",
                ]
            )
    hopper = rows["Hopper-v5", 1, "GAETRPO"]["steps_per_s"] / rows["Hopper-v5", 1, "TRPO"]["steps_per_s"]
    # the removed hand-written curvature products, measured before the removal
    default = RESULTS / "throughput_curvature_default.txt"
    gain = text_rate(default, "GAETRPO") / text_rate(default, "GAETRPO-autograd") - 1
    batched = throughput_rows(RESULTS / "throughput_curvature_batched.json")
    gain64 = batched[HUMANOID, 64, "GAETRPO"]["steps_per_s"] / batched[HUMANOID, 64, "GAETRPO-autograd"]["steps_per_s"] - 1
    under = "under" if max(gain, gain64) < 0.15 else "over"
    trains = [r[5] for r in body]
    return Study(
        title="Training rate against TRPO",
        compared=(
            f"GAETRPO against sb3-contrib's TRPO, the same env, batch {config['n_steps']}, network and seed, "
            f"{config['iterations']} iterations, {config['threads']} torch thread; `of raw` is GAETRPO's rate over the "
            "env's own step rate."
        ),
        files=[
            rel(path),
            "benchmarks/results/throughput_curvature_default.txt",
            rel(RESULTS / "throughput_curvature_batched.json"),
        ],
        commands=[reproduce(path)],
        table=table(["env", "envs", "GAETRPO steps/s", "TRPO steps/s", "ratio", "train() per batch", "of raw"], body),
        verdict=[
            f"- GAETRPO trains {hopper:.2f}× as fast as TRPO on Hopper-v5 with 1 env; its `train()` costs "
            f"{span([float(t[:-1]) for t in trains])}× TRPO's per batch.",
            f"- The hand-written Fisher / Gauss–Newton products of earlier versions paid +{100 * gain:.1f} % end to end "
            f"here and +{100 * gain64:.1f} % on the batched humanoid at 64 envs, {under} the 15 % a second path must "
            "pay: they were removed (measured before the removal; the variant is gone with them).",
        ],
        provenance=recorded(path),
        rows=[
            Row(
                "Training rate, Hopper-v5, 1 env",
                f"{hopper:.2f}× sb3-contrib TRPO's steps/s",
                "faster" if hopper > 1 else "slower",
            )
        ],
    )


def zoo_recipe(name: str) -> tuple[dict[str, Any], dict[str, Any], float]:
    report = read_json(RESULTS / name)["batched_report"][HUMANOID]
    rows = {r["algo"]: r for r in report["zoo_recipe"] if r.get("vec_env", "batched") == "batched"}
    assert rows["GAETRPO"]["n_envs"] == 32 and rows["GAETRPO"]["batch"] == 16384
    return rows["GAETRPO"], rows["TRPO"], report["physics"][PHYSICS]


def batched_study() -> Study:
    full, trpo, physics = zoo_recipe("throughput_batched_2threads.json")
    k5, _, physics_k5 = zoo_recipe("throughput_batched_2threads_k5.json")
    report = read_json(RESULTS / "throughput_batched_recipe.json")["batched_report"][HUMANOID]
    day = report["physics"][PHYSICS]
    stacks = {r["vec_env"]: r for r in report["zoo_recipe"] if r["algo"] == "GAETRPO"}
    assert all(r["n_envs"] == 32 and r["batch"] == 16384 for r in stacks.values())
    body = [
        [
            "full-batch curvature",
            "bare",
            spaced(full["steps_per_s"]),
            f"{full['steps_per_s'] / physics:.2f}",
            f"{full['steps_per_s'] / trpo['steps_per_s']:.2f}×",
        ],
        ["curvature on every 5th state", "bare", spaced(k5["steps_per_s"]), f"{k5['steps_per_s'] / physics_k5:.2f}", "–"],
    ]
    for stack, what in (
        ("batched", "bare"),
        ("zoo", "VecNormalize and dashboard"),
        ("zoo+gait", "the same, from the gait model"),
    ):
        rate = stacks[stack]["steps_per_s"]
        body.append(["the entry (rerun)", what, spaced(rate), f"{rate / day:.2f}", "–"])
    files = ["throughput_batched_2threads.json", "throughput_batched_2threads_k5.json", "throughput_batched_recipe.json"]
    return Study(
        title="The batched humanoid at the zoo recipe",
        compared=(
            f"GAETRPO on {HUMANOID}'s zoo recipe (32 batched envs × 512 steps), two torch threads, against the one-core "
            "physics rate measured in the same run, and sb3-contrib TRPO on the same path."
        ),
        files=[rel(RESULTS / name) for name in files],
        commands=[reproduce(RESULTS / name) for name in files],
        table=table(["run", "stack", "steps/s", "of one-core physics", "× TRPO"], body),
        verdict=[
            f"- With the curvature products on every 5th state GAETRPO trains at {k5['steps_per_s'] / physics_k5:.2f} of "
            f"the physics rate, against {full['steps_per_s'] / physics:.2f} with the full batch."
        ],
        provenance=[line for name in files for line in recorded(RESULTS / name)],
    )


def repeats(path: Path) -> list[dict[str, Any]]:
    return read_json(path)["batched_report"]["recipe_repeats"][HUMANOID]["repeats"]


def ratios(rows: list[dict[str, Any]], key: str = "sb3_gae_train") -> list[float]:
    return [r[key]["steps_per_s"] / float(np.mean(r["physics_before_after"])) for r in rows]


def helper_study() -> Study:
    stack = RESULTS / "speed" / "zoo_stack_ab" / "recipe_repeats_534cfe4.json"
    helper = RESULTS / "speed" / "physics_helper" / "recipe_repeats.json"
    before = RESULTS / "speed" / "physics_helper" / "recipe_repeats_before.json"
    without, with_helper, again = repeats(stack), repeats(helper), repeats(before)
    assert np.allclose(ratios(without), [r["ratio_train"] for r in without])  # the ratio is to the mean around the run
    assert np.allclose(ratios(with_helper), [r["ratio_train"] for r in with_helper])
    speedups = [r["sb3_gae_train"]["steps_per_s"] / r["sb3_gae_train_helper_off"]["steps_per_s"] for r in with_helper]
    times = [r["sb3_gae_train"]["steps_per_s"] / r["gaetrpo_before_steps_per_s"] for r in again]
    body = []
    for what, rows, key in (
        ("before the helper", without, "sb3_gae_train"),
        ("before the helper, from the gait model", without, "zoo_gait"),
        ("with the helper", with_helper, "sb3_gae_train"),
        ("with the helper, second run", again, "sb3_gae_train"),
    ):
        rates = [r[key]["steps_per_s"] for r in rows]
        values = ratios(rows, key)
        body.append(
            [what, str(len(rows)), f"{spaced(min(rates))}–{spaced(max(rates))}", span(values), f"{np.median(values):.2f}"]
        )
    median = float(np.median(ratios(with_helper)))
    ab = read_json(RESULTS / "speed" / "physics_helper" / "helper_ab.json")["batched_report"]["helper_ab"]
    ab_rows = [
        [
            start,
            spaced(float(np.median(row["steps_per_s"]["off"]))),
            spaced(float(np.median(row["steps_per_s"]["on"]))),
            f"{row['median_time_ratio']:.3f}",
            f"{row['pairs_faster_with_helper']} of {len(row['time_ratio_on_over_off'])}",
        ]
        for start, row in ((s, ab[f"{HUMANOID}, {s}"]) for s in ("scratch", "gait model"))
    ]
    goal = all(v >= 0.5 for v in ratios(with_helper) + ratios(again))
    files = [stack, helper, before, RESULTS / "speed" / "physics_helper" / "helper_ab.json"]
    return Study(
        title="The training command against the physics rate",
        compared=(
            f"`sb3-gae train --algo gae_trpo --env {HUMANOID}` itself (32 batched worlds, VecNormalize, the dashboard), "
            "each repeat against the mean of the one-core physics rate measured just before and just after it; with the "
            "physics helper (half of the worlds stepped in a second process) and before it."
        ),
        files=[rel(path) for path in files],
        commands=[reproduce(path) for path in files],
        table=table(["code", "repeats", "steps/s", "of the physics rate", "median"], body),
        verdict=[
            f"- With the helper the command runs at {span(ratios(with_helper))} of the physics rate (median {median:.2f}), "
            f"{span(speedups)}× its rate with `--physics-helper off` in the same minutes (median {np.median(speedups):.2f}); "
            f"in the second run {span(times, 1)}× GAETRPO before the speed work, timed in the same repeats.",
            f"- Half the physics rate or more on {'every' if goal else 'not every'} repeat of both runs.",
        ],
        extra=[
            "The helper's A/B (`helper_ab.json`): two models of the same seed, alternating iterations in one process.",
            "",
            *table(
                ["start", "helper off, median steps/s", "helper on", "time per iteration, on / off", "pairs faster"], ab_rows
            ),
        ],
        provenance=[line for path in files for line in recorded(path)],
        rows=[
            Row(
                f"`sb3-gae train`, {HUMANOID}, {len(with_helper)} repeats",
                f"{median:.2f} of the one-core physics rate (median)",
                f"{np.median(speedups):.2f}× its rate without the physics helper (median)",
            )
        ],
    )


def evaluation_study() -> Study:
    path = RESULTS / "eval_cost.json"
    result = read_json(path)
    one, batched = result["1 env"]["wall_s"], result["5 batched worlds"]["wall_s"]
    body = [
        [f"{result['episodes']} episodes, 1 env (rl-zoo3's default)", f"{one:.2f}"],
        [f"{result['episodes']} episodes, 5 batched worlds (`--n-eval-envs 5`)", f"{batched:.2f}"],
        [f"{spaced(result['eval_freq'])} steps of training", f"{result['training_s_per_eval_freq']:.2f}"],
    ]
    return Study(
        title="What an evaluation costs a gait run",
        compared=f"rl-zoo3's default evaluation against the training it interrupts, from {result['env']}'s gait model.",
        files=[rel(path)],
        commands=["OMP_NUM_THREADS=2 MUJOCO_GL=egl python benchmarks/eval_cost.py --json benchmarks/results/eval_cost.json"],
        table=table(["what", "wall s"], body),
        verdict=[
            f"- The default evaluation takes {100 * result['eval_share_default']:.0f} % of the run; `--n-eval-envs 5` "
            f"cuts one evaluation to {batched / one:.2f} of its time."
        ],
        provenance=["- Versions and hardware: not recorded in this file."],
    )


def env_step_study() -> Study:
    folder = RESULTS / "env_step"
    before, now = (
        {(r["env"], r["policy"]): r for r in read_json(folder / name)["rows"]}
        for name in ("before_compiled_idle.json", "compiled_idle.json")
    )
    assert before.keys() == now.keys()
    body = [
        [
            env,
            policy,
            f"{r['physics_us']:.1f}",
            f"{r['raw_env_us']:.1f} ({r['raw_ratio']:.2f}×)",
            f"{r['gym_make_env_us']:.1f} ({r['gym_make_ratio']:.2f}×)",
            f"{r['python_calls_env_us']:.1f} ({r['python_calls_ratio']:.2f}×)",
            f"{before[env, policy]['raw_env_us']:.1f} ({before[env, policy]['raw_ratio']:.2f}×)",
        ]
        for (env, policy), r in now.items()
    ]
    raw = [r["raw_ratio"] for r in now.values()]
    wrapped = [r["gym_make_ratio"] for r in now.values()]
    faster = all(r["raw_ratio"] < before[k]["raw_ratio"] and r["raw_ratio"] < r["python_calls_ratio"] for k, r in now.items())
    meta = read_json(folder / "compiled_idle.json")["meta"]
    header = ["env", "actions", "physics µs/step", "raw env.step µs (ratio)", "through `gym.make`", "python calls", "before"]
    return Study(
        title="The single env step against its physics",
        compared=(
            "The robots' `env.step` against `mj_step × frame_skip` alone on the same states, in one window: the compiled "
            "step, the same step making its MuJoCo calls from Python, and the code before the compiled step. Both of the "
            "first two are gone since: the single env now steps as a batch of one through the batched env's "
            "`mujoco.rollout` call, which trained SB3 PPO as fast as either (`benchmarks/results/speed/single_env_path.json`)."
        ),
        files=[
            rel(folder / "compiled_idle.json"),
            rel(folder / "before_compiled_idle.json"),
            rel(folder / "compiled_idle.txt"),
        ],
        commands=[
            line for line in (folder / "compiled_idle.txt").read_text(encoding="utf-8").splitlines() if "env_step.py" in line
        ],
        table=table(header, body),
        verdict=[
            f"- The compiled step costs raw {span(raw)}× its physics and {span(wrapped)}× through `gym.make`: the ≤ 1.5× "
            f"goal is {'reached' if max(raw) <= 1.5 else 'not reached'}; "
            f"{'faster than' if faster else 'not faster than'} both the Python calls and the code before it on every "
            "row. With the calls from Python the step costs "
            f"{span([r['python_calls_ratio'] for r in now.values()])}× its physics."
        ],
        provenance=[f"- Recorded: mujoco {meta['mujoco']}, {meta['cpus']} CPUs, {meta['machine']}."],
    )
