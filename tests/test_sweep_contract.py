"""
The sweep contract, one test per scenario: real ``sb3-gae sweep run`` processes, killed by their pid
with SIGKILL, on a journal file and on a real PostgreSQL server (started here from the Debian package).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import optuna
import pytest
from sweep_helpers import (
    SWEEP,
    alive,
    assert_whole_curves,
    checkpoints,
    children,
    descendants,
    kill,
    postgres_server,
    results,
    run,
    start,
    started,
    sweep_args,
    wait_for,
    write_grid,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def postgres():
    yield from postgres_server()


@pytest.fixture(params=["journal", "postgres"])
def storage(request, tmp_path):
    """``--storage`` value and study name, unique per test (the PostgreSQL server is shared by the module)."""
    name = f"t{time.time_ns()}"
    if request.param == "journal":
        return ["--storage", f"journal:{tmp_path / 'sweep.journal'}", "--study-name", name]
    return ["--storage", request.getfixturevalue("postgres"), "--study-name", name]


def test_killed_worker_is_taken_over_and_resumed(tmp_path, storage):
    """2 workers, one killed with SIGKILL mid-cell, one restarted: every cell finished once, the killed one resumed."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=2048, seeds=1, lambdas=(0.0, 0.5, 1.0)), tmp_path / "out"
    args = sweep_args(grid, out, *storage)
    first = start(args, tmp_path / "w1.log")
    wait_for(lambda: checkpoints(out), what="a first checkpoint")
    second = start(args, tmp_path / "w2.log")
    children = descendants(first.pid)
    kill(first)
    wait_for(lambda: not any(alive(pid) for pid in children), timeout=10, what="the killed worker's training to die")
    restarted = run(args)
    assert restarted.returncode == 0, restarted.stdout + restarted.stderr
    assert second.wait(timeout=300) == 0, (tmp_path / "w2.log").read_text()
    assert "3/3 done" in restarted.stdout
    counts = started(out)
    assert len(results(out)) == 3 and len(counts) == 3
    killed = [cell for cell, n in counts.items() if n == 2]
    assert len(killed) == 1 and sum(counts.values()) == 4  # only the killed cell started twice
    train_log = (out / "cells" / killed[0] / "train.log").read_text()
    assert "from its checkpoint at" in train_log  # continued, not started over
    assert_whole_curves(out, 64, 2048)  # no gap and no double count in the resumed curve


def test_worker_killed_while_claiming(tmp_path, storage):
    """The worker that first touched the study killed at once, and a claim left half-written: the others finish."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=256, seeds=1), tmp_path / "out"
    args = sweep_args(grid, out, *storage, "--stale", "3", "--heartbeat", "0.5")
    from sb3_gae.sweeps.grid import cells, load_grid
    from sb3_gae.sweeps.store import CellStore

    ids = sorted(c.cell_id for c in cells(load_grid(grid)))
    store = CellStore(storage[1], storage[3])
    # what a worker killed between creating its claim and writing its attributes leaves behind
    store.storage.create_new_study([optuna.study.StudyDirection.MINIMIZE], f"{store.prefix}{ids[0]}#0")
    first = start(args, tmp_path / "w1.log")
    wait_for(lambda: len(store.latest()) == 2, what="the first worker's claim")
    kill(first)
    restarted = run(args)
    assert restarted.returncode == 0, restarted.stdout + restarted.stderr
    assert "2/2 done" in restarted.stdout
    assert sorted(results(out)) == ids
    assert {a.k for a in store.latest().values()} == {1}  # both claims were taken over


def test_grid_grows(tmp_path, storage):
    """3 → 4 seeds after the study exists: the new cells are run, the old ones are not."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=128, seeds=1), tmp_path / "out"
    assert run(sweep_args(grid, out, *storage)).returncode == 0
    before = started(out)
    write_grid(grid, steps=128, seeds=2)
    grown = run(sweep_args(grid, out, *storage))
    assert grown.returncode == 0, grown.stdout + grown.stderr
    assert "4 runs, 2 already finished, 2 to go" in grown.stdout and "4/4 done" in grown.stdout
    after = started(out)
    assert len(after) == 4 and set(after.values()) == {1} and set(before) < set(after)


def test_changed_definition_is_a_new_cell(tmp_path):
    """n_timesteps changed: the old results are not reported as the new cells'; the new cells run."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=128, seeds=1, lambdas=(1.0,)), tmp_path / "out"
    assert run(sweep_args(grid, out)).returncode == 0
    write_grid(grid, steps=192, seeds=1, lambdas=(1.0,))
    again = run(sweep_args(grid, out))
    assert again.returncode == 0, again.stdout + again.stderr
    assert "1 runs, 0 already finished, 1 to go" in again.stdout
    steps = sorted(r["curve"][-1]["timesteps"] for r in results(out).values())
    assert steps == [128, 192]
    report = run([*SWEEP, "report", str(grid), "--out", str(out)])
    assert report.returncode == 0 and json.loads((out / "summary.json").read_text())[0]["seeds"] == 1


def test_local_parent_killed_leaves_no_orphans(tmp_path):
    """A local sweep of 2 workers, its parent killed: the workers and their trainings die; a restart finishes once."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=6144, seeds=1), tmp_path / "out"
    parent = start(sweep_args(grid, out, "--workers", "2"), tmp_path / "parent.log")
    wait_for(lambda: len(checkpoints(out)) >= 2, what="both workers training")
    family = descendants(parent.pid)
    assert len(family) >= 4  # 2 workers, each with its sb3-gae train
    kill(parent)
    wait_for(lambda: not any(alive(pid) for pid in family), timeout=10, what="every worker and training to die")
    restarted = run(sweep_args(grid, out, "--workers", "2"))
    assert restarted.returncode == 0, restarted.stdout + restarted.stderr
    assert len(results(out)) == 2 and set(started(out).values()) == {2}
    assert_whole_curves(out, 64, 6144)


def test_workers_added_to_a_running_sweep(tmp_path):
    """``--storage journal:OUT/.sweep.journal --workers 2`` beside a local sweep: two more workers, not one; every
    cell once."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=6144, seeds=1, lambdas=(0.0, 0.5, 1.0)), tmp_path / "out"
    local = start(sweep_args(grid, out), tmp_path / "local.log")
    wait_for(lambda: (out / ".sweep.journal").exists() and checkpoints(out), what="the local sweep training")
    added = start(
        sweep_args(grid, out, "--storage", f"journal:{out / '.sweep.journal'}", "--workers", "2"), tmp_path / "added.log"
    )
    wait_for(lambda: len(_sweep_children(added.pid)) == 2, what="two worker processes under the added one")
    assert added.wait(timeout=300) == 0, (tmp_path / "added.log").read_text()
    assert local.wait(timeout=300) == 0, (tmp_path / "local.log").read_text()
    assert len(results(out)) == 3 and set(started(out).values()) == {1}
    assert_whole_curves(out, 64, 6144)


def _sweep_children(pid: int) -> list[int]:
    """The direct children of ``pid`` that are sweep workers (not trainings)."""
    found = []
    for child in children(pid):
        try:
            if b"\0sweep\0run\0" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
        except OSError:
            continue
    return found


def test_two_local_sweeps_on_one_out(tmp_path):
    """The second local sweep on the same --out is refused with a pointer to the journal; nothing runs twice."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=256, seeds=1), tmp_path / "out"
    first = start(sweep_args(grid, out), tmp_path / "first.log")
    wait_for(lambda: (out / ".sweep.lock").exists() and (out / ".sweep.lock").read_text().strip(), what="the lock")
    second = run(sweep_args(grid, out))
    assert second.returncode == 2
    assert f"pid {first.pid}" in second.stderr and "--storage journal:" in second.stderr
    assert first.wait(timeout=300) == 0
    assert len(results(out)) == 2 and set(started(out).values()) == {1}


def test_bad_cell_is_recorded_and_the_sweep_goes_on(tmp_path, storage):
    """A misspelled hyperparameter fails its cell alone; exit 1 naming it; a restart does not repeat the good cells."""
    grid = tmp_path / "grid.yml"
    write_grid(grid, steps=128, seeds=1)
    grid.write_text(grid.read_text() + '  - {label: "typo", algo: gae_trpo, params: {gae_lamda: 0.9}}\n')
    out = tmp_path / "out"
    proc = run(sweep_args(grid, out, *storage))
    assert proc.returncode == 1
    assert "2/3 done; 1 failed cell(s)" in proc.stdout
    assert "typo" in proc.stdout and "gae_lamda" in proc.stdout and "did you mean 'gae_lambda'" in proc.stdout
    again = run(sweep_args(grid, out, *storage))
    assert again.returncode == 1 and "typo" in again.stdout
    counts = started(out)
    assert len(results(out)) == 2 and set(counts.values()) == {1}  # neither the good nor the bad cell ran again
    retry = run(sweep_args(grid, out, *storage, "--retry-failed"))
    assert retry.returncode == 1 and sum(started(out).values()) == 4  # --retry-failed: the bad cell once more


def test_sqlite_concurrent_start(tmp_path):
    """Two workers starting together on a fresh sqlite:/// file: both work, every cell once."""
    grid, out = write_grid(tmp_path / "grid.yml", steps=128, seeds=1), tmp_path / "out"
    args = sweep_args(grid, out, "--storage", f"sqlite:///{tmp_path / 'sweep.db'}")
    workers = [start(args, tmp_path / f"w{i}.log") for i in range(2)]
    codes = [w.wait(timeout=300) for w in workers]
    assert codes == [0, 0], [(tmp_path / f"w{i}.log").read_text()[-2000:] for i in range(2)]
    assert len(results(out)) == 2 and set(started(out).values()) == {1}


def test_sqlite_simultaneous_opens_are_retried(tmp_path):
    """Six processes opening a fresh sqlite:/// storage at the same instant all succeed (Optuna alone often fails)."""
    import subprocess
    import sys

    code = (
        "import sys, time; from sb3_gae.sweeps.store import open_storage\n"
        "while time.time() < float(sys.argv[2]): pass\n"
        "open_storage('sqlite:///' + sys.argv[1]); print('opened')\n"
    )
    for round_ in range(2):
        at = time.time() + 8  # after every interpreter has started
        db = tmp_path / f"r{round_}.db"
        command = [sys.executable, "-c", code, str(db), str(at)]
        procs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(6)]
        outputs = [p.communicate(timeout=120) for p in procs]
        assert [p.returncode for p in procs] == [0] * 6, [err[-500:] for _, err in outputs]
