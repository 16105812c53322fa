"""The sweep runner on a tiny grid: per-run results, resume after a kill, two workers on one journal, report."""

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

SWEEP = str(Path(__file__).resolve().parents[1] / "benchmarks" / "sweep.py")
GRID = """\
name: tiny
envs: [CartPole-v1]
n_timesteps: {steps}
seeds: 2
variants:
  - {{label: "lambda=0", algo: gae_trpo, params: {{gae_lambda: 0.0, n_steps: 64}}}}
  - {{label: "lambda=1", algo: gae_trpo, params: {{gae_lambda: 1.0, n_steps: 64}}}}
"""


def write_grid(tmp_path, steps=256):
    path = tmp_path / "grid.yml"
    path.write_text(GRID.format(steps=steps))
    return path


def sweep(*args, **kwargs):
    return subprocess.run([sys.executable, SWEEP, *map(str, args)], capture_output=True, text=True, timeout=300, **kwargs)


def started(out):
    return Counter(line.split()[0] for line in (out / "started.log").read_text().splitlines())


def test_results_per_run_and_report(tmp_path):
    grid, out = write_grid(tmp_path), tmp_path / "out"
    proc = sweep("run", grid, "--out", out, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert "[4/4]" in proc.stdout and "ETA" in proc.stdout
    results = [json.loads(p.read_text()) for p in (out / "runs").glob("*.json")]
    assert len(results) == 4
    for r in results:
        assert r["curve"] and r["curve"][-1]["timesteps"] == 256
        assert {"versions", "hardware", "command", "wall_s"} <= set(r)
    assert {(r["label"], r["seed"]) for r in results} == {(f"lambda={lam}", s) for lam in (0, 1) for s in (0, 1)}
    rep = sweep("report", grid, "--out", out)
    assert rep.returncode == 0, rep.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert {row["label"] for row in summary} == {"lambda=0", "lambda=1"}
    assert all(row["seeds"] == 2 for row in summary)
    assert (out / "curves_CartPole_v1.png").stat().st_size > 1000
    best = max(summary, key=lambda row: row["auc_mean"])["label"].split("=")[1]
    assert f"at λ = {best} " in (out / "summary.md").read_text()  # the verdict names the fastest λ
    # a second run finds everything done and runs nothing
    again = sweep("run", grid, "--out", out)
    assert "4 already finished, 0 to go" in again.stdout
    assert sum(started(out).values()) == 4


def test_killed_sweep_resumes_without_repeating(tmp_path):
    grid, out = write_grid(tmp_path, steps=1024), tmp_path / "out"
    proc = subprocess.Popen([sys.executable, SWEEP, "run", str(grid), "--out", str(out)], stdout=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline and len(list((out / "runs").glob("*.json")) if (out / "runs").exists() else []) < 1:
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = {p.name: p.read_text() for p in (out / "runs").glob("*.json")}
    assert 1 <= len(first) < 4
    resumed = sweep("run", grid, "--out", out)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(first)} already finished" in resumed.stdout
    final = {p.name: p.read_text() for p in (out / "runs").glob("*.json")}
    assert len(final) == 4
    assert all(final[name] == text for name, text in first.items())  # finished runs untouched
    counts = started(out)
    assert all(counts[Path(name).stem] == 1 for name in first)  # and never started again
    # a killed run can leave at most a hidden temp file, never a partial result
    assert all(json.loads(text)["curve"][-1]["timesteps"] == 1024 for text in final.values())


def test_two_workers_share_a_journal(tmp_path):
    pytest.importorskip("optuna")
    grid, out = write_grid(tmp_path), tmp_path / "out"
    journal = tmp_path / "sweep.journal"
    args = [sys.executable, SWEEP, "run", str(grid), "--out", str(out), "--storage", f"journal:{journal}"]
    workers = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [w.communicate(timeout=300) for w in workers]
    assert all(w.returncode == 0 for w in workers), [o[1][-2000:] for o in outputs]
    counts = started(out)
    assert len(counts) == 4 and set(counts.values()) == {1}  # every cell ran exactly once
    pids = {line.split()[1] for line in (out / "started.log").read_text().splitlines()}
    assert len(pids) == 2  # and the work was split between the two workers
    import optuna

    study = optuna.load_study(
        study_name="sweep-tiny",
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal))),
    )
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert sorted(t.params["cell"] for t in complete) == sorted(counts)
    assert os.path.exists(out / "runs")
