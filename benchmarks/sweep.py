"""
A resumable grid of training runs: (env, variant, seed) cells, where a variant is an algorithm with its
hyperparameters (for example GAETRPO at one λ). Every cell is an ``sb3-gae train --resume`` run of a zoo
entry plus the grid's overrides, passed as data in a generated ``-conf`` YAML (``OUT/cells/<cell>/conf.yml``);
it checkpoints as it goes, and its result is written once to ``OUT/runs/<cell>.json`` (learning curve per
iteration, wall time, versions, hardware, command, the cell's whole definition).

    python benchmarks/sweep.py run benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3 --workers 2
    python benchmarks/sweep.py report benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3

Past one machine, give every machine the same command with a shared Optuna storage (and a shared ``--out``):

    python benchmarks/sweep.py run GRID --out /shared/disk/fig3 --storage journal:/shared/disk/fig3.journal
    python benchmarks/sweep.py run GRID --out /shared/disk/fig3 --storage postgresql://user@host/db

The contract: any worker may be killed at any moment and any number started or restarted at any time; every
cell is finished exactly once (a cell whose worker died is taken over and continues from its checkpoint), a
result is never overwritten, cells added to the grid are run, a changed cell (steps, envs, env kwargs,
evaluation, parameters) is a new cell, a failing cell is recorded with its error while the sweep goes on, and
a worker exits 0 only when every cell has a result (else 1, naming the failed cells, or "k/N done").

Grid files are YAML, read with ``yaml.safe_load``; keys are identifiers and values are plain data::

    name: fig3_cartpole
    envs: [CartPole-v1]
    env_kwargs: {max_episode_steps: 1000}
    n_timesteps: 50000
    seeds: 21                    # or a list
    checkpoint_freq: 100000      # steps between checkpoints of a cell (default 100 000)
    baseline: "lambda=0.96"      # optional: the report adds each variant minus this one (labels are unique)
    variants:
      - {label: "lambda=0.96", algo: gae_trpo, params: {gae_lambda: 0.96, n_steps: 1000}}
      - {label: "GAETRPO (zoo)", algo: "zoo:gae_trpo"}       # the zoo's entry for the env, plus params
      # env_params: for some envs, parameters on top of params (a cell's params are the merged ones)
      - {label: "delta=0.02", algo: gae_trpo, params: {n_steps: 1000}, env_params: {CartPole-v1: {target_kl: 0.02}}}
"""

from __future__ import annotations

import argparse
import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sweep_grid import CellFailed, cells, child_preexec, finished, load_grid, run_cell
from sweep_report import report
from sweep_store import CellStore


def _decide(cell_id: str, attempt: Any, store: CellStore, retry: bool) -> int | str:
    """The attempt number to claim for a cell, or its state: ``done``, ``failed`` or ``busy``."""
    if attempt is None:
        return 0
    if attempt.state == "done":
        return "done"
    if attempt.state == "failed":
        return attempt.k + 1 if retry else "failed"
    return attempt.k + 1 if store.stale(attempt) else "busy"


def work(grid: dict[str, Any], out: Path, store: CellStore, retry_failed: bool = False, poll_s: float = 2.0) -> int:
    """
    One worker: claim and run cells until every cell is done or failed (waiting for cells other workers run,
    and taking over those whose worker is gone).

    :return: 0 when every cell has a result, 1 when some failed
    """
    todo = cells(grid)
    total = len(todo)
    retried: set[str] = set()
    ran, start = 0, time.perf_counter()
    done = len(finished(out) & {c.cell_id for c in todo})
    print(f"sweep {grid.get('name', '')}: {total} runs, {done} already finished, {total - done} to go (worker {os.getpid()})")
    while True:
        if _stopped_by is not None:  # a SIGTERM whose KeyboardInterrupt a library swallowed (see _terminate)
            raise KeyboardInterrupt(f"signal {_stopped_by}")
        attempts, results = store.latest(), finished(out)
        busy, failed, claimed = 0, {}, None
        for cell in todo:
            if cell.cell_id in results:
                continue
            attempt = attempts.get(cell.cell_id)
            decision = _decide(cell.cell_id, attempt, store, retry_failed and cell.cell_id not in retried)
            if decision == "failed" and attempt is not None:
                failed[cell.cell_id] = attempt.attrs.get("error", "")
            elif decision == "busy" or decision == "done":
                busy += decision == "busy"
            elif (study_id := store.claim(cell.cell_id, int(decision))) is not None:
                claimed = (cell, study_id)
                break
            else:
                busy += 1
        if claimed is None:
            if busy:
                time.sleep(poll_s)
                continue
            break
        cell, study_id = claimed
        retried.add(cell.cell_id)
        stop = store.heartbeat(study_id)
        try:
            run_cell(cell, grid, out)
            state: dict[str, Any] = {"state": "done"}
        except (CellFailed, ValueError) as e:
            state = {"state": "failed", "error": str(e)[-2000:]}
            print(f"FAILED {cell.cell_id}: {e}", flush=True)
        finally:
            stop()
        store.set(study_id, **state)
        ran += 1
        n_done = len(finished(out) & {c.cell_id for c in todo})
        elapsed = time.perf_counter() - start
        eta = elapsed / ran * (total - n_done) if ran else float("nan")
        print(
            f"[{n_done}/{total}] {cell.cell_id}  elapsed {elapsed:.0f} s, ETA {eta:.0f} s (worker {os.getpid()})", flush=True
        )
    return _summary(total, len(finished(out) & {c.cell_id for c in todo}), failed)


def _summary(total: int, n_done: int, failed: dict[str, str]) -> int:
    if failed:
        print(f"{n_done}/{total} done; {len(failed)} failed cell(s):")
        for cell_id, error in sorted(failed.items()):
            print(f"  {cell_id}: {error.splitlines()[-1] if error else '?'}")
        return 1
    print(f"{n_done}/{total} done")
    return 0 if n_done == total else 1


def run_local(grid_path: str, grid: dict[str, Any], out: Path, args: argparse.Namespace) -> int:
    """
    A sweep on this machine: a lock on ``--out`` (a second local sweep there is refused), a journal in
    ``OUT/.sweep.journal``, and ``--workers`` worker processes that die with this one.
    """
    lock = open(out / ".sweep.lock", "a+")  # noqa: SIM115  (held for the whole sweep)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.seek(0)
        holder = lock.read().strip() or "?"
        print(
            f"another sweep (pid {holder}) is running on {out}; wait for it, or add workers to it with "
            f"--storage journal:{out / '.sweep.journal'}",
            file=sys.stderr,
        )
        return 2
    lock.seek(0)
    lock.truncate()
    lock.write(str(os.getpid()))
    lock.flush()
    return run_workers(grid_path, grid, out, f"journal:{out / '.sweep.journal'}", args)


def run_workers(grid_path: str, grid: dict[str, Any], out: Path, storage: str, args: argparse.Namespace) -> int:
    """``--workers`` workers on ``storage``: this process itself for one, else as many child processes that die
    with this one (a local sweep, or workers added to a shared sweep with ``--storage``)."""
    if args.workers <= 1:
        return work(grid, out, _store(storage, grid, args), args.retry_failed)
    command = [sys.executable, os.path.abspath(__file__), "run", grid_path, "--out", str(out), "--storage", storage]
    command += _pass_on(args)
    workers = [subprocess.Popen(command, preexec_fn=child_preexec()) for _ in range(args.workers)]
    try:
        codes = [w.wait() for w in workers]
    finally:
        for w in workers:
            if w.poll() is None:
                w.kill()
    return max(codes)


def _pass_on(args: argparse.Namespace) -> list[str]:
    extra = ["--heartbeat", str(args.heartbeat), "--stale", str(args.stale)]
    extra += ["--study-name", args.study_name] if args.study_name else []
    return [*extra, "--retry-failed"] if args.retry_failed else extra


def _store(url: str, grid: dict[str, Any], args: argparse.Namespace) -> CellStore:
    name = args.study_name or f"sweep-{grid.get('name', 'grid')}"
    return CellStore(url, name, heartbeat_s=args.heartbeat, stale_s=args.stale)


#: the signal that stopped this process, once one has (see :func:`_terminate`)
_stopped_by: int | None = None


def _terminate(signum: int, _frame: Any) -> None:
    """SIGTERM: stop like Ctrl-C. The interrupt can land inside a library's cleanup (Optuna's journal lock),
    which may then raise its own error instead, or inside a handler whose exceptions Python ignores (logging's
    at-fork lock release while a cell's training starts). So :func:`main` reads the flag, not the exception's
    type, and :func:`work` checks it before it claims each cell."""
    global _stopped_by
    if _stopped_by is None:
        _stopped_by = signum
        raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_p = sub.add_parser("run", help="run the grid's unfinished cells")
    run_p.add_argument("grid")
    run_p.add_argument("--out", required=True)
    run_p.add_argument("--workers", type=int, default=1, help="worker processes on this machine (with --storage too)")
    run_p.add_argument("--storage", default=None, help="shared Optuna storage: journal:PATH or an RDB URL")
    run_p.add_argument("--study-name", default=None, help="name of the sweep in the storage (default sweep-<name>)")
    run_p.add_argument("--retry-failed", action="store_true", help="run the cells that failed before once more")
    run_p.add_argument("--heartbeat", type=float, default=10.0, help="seconds between heartbeats of a running cell")
    run_p.add_argument(
        "--stale", type=float, default=120.0, help="seconds without heartbeat before another host's cell is taken over"
    )
    rep_p = sub.add_parser("report", help="tables and plots from the finished runs")
    rep_p.add_argument("grid")
    rep_p.add_argument("--out", required=True)
    rep_p.add_argument("--metrics", nargs="+", default=["return_mean", "cost"], help="curve keys (cost = −return)")
    rep_p.add_argument("--x", choices=["iteration", "timesteps", "wall_s"], default="iteration")
    rep_p.add_argument("--suffix", default="", help="appended to the PNG names (e.g. _wall for a second x axis)")
    args = parser.parse_args(argv)
    try:
        grid = load_grid(args.grid)
    except ValueError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.command == "report":
        return report(grid, out, args.metrics, args.x, args.suffix)
    out.mkdir(parents=True, exist_ok=True)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        if args.storage:
            code = run_workers(args.grid, grid, out, args.storage, args)
        else:
            code = run_local(args.grid, grid, out, args)
        if _stopped_by is None:
            return code
    except KeyboardInterrupt:
        pass
    except Exception:
        if _stopped_by is None:
            raise  # a real error, not the aftermath of SIGTERM
    ids = {c.cell_id for c in cells(grid)}
    print(f"interrupted: {len(finished(out) & ids)}/{len(ids)} done; run the same command again to go on")
    return 130


if __name__ == "__main__":
    raise SystemExit(main())
