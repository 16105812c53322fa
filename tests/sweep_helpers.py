"""Shared pieces of the sweep tests: tiny grids, running and killing sweep processes, a PostgreSQL server."""

from __future__ import annotations

import glob
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the sweep command, ``sb3-gae sweep``, as a subprocess of this interpreter
SWEEP = [sys.executable, "-m", "sb3_gae", "sweep"]
#: the committed grid files
GRIDS = ROOT / "benchmarks" / "grids"


def write_grid(path: Path, steps: int = 512, seeds: int = 2, lambdas=(0.0, 1.0), extra: str = "", params: str = "") -> Path:
    variants = "\n".join(
        f'  - {{label: "lambda={lam:g}", algo: gae_trpo, params: {{gae_lambda: {lam}, n_steps: 64{params}}}}}'
        for lam in lambdas
    )
    path.write_text(
        f"name: tiny\nenvs: [CartPole-v1]\nn_timesteps: {steps}\nseeds: {seeds}\ncheckpoint_freq: 256\n{extra}"
        f"variants:\n{variants}\n"
    )
    return path


def sweep_args(grid: Path, out: Path, *extra: str) -> list[str]:
    return [*SWEEP, "run", str(grid), "--out", str(out), *extra]


def start(args: list[str], log: Path) -> subprocess.Popen:
    handle = open(log, "ab")  # noqa: SIM115  (kept open by the child)
    return subprocess.Popen(args, stdout=handle, stderr=subprocess.STDOUT)


def run(args: list[str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def started(out: Path) -> Counter:
    log = out / "started.log"
    return Counter(line.split()[0] for line in log.read_text().splitlines()) if log.exists() else Counter()


def results(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")} if (out / "runs").exists() else {}


def wait_for(predicate, timeout: float = 240, what: str = "condition") -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def checkpoints(out: Path) -> list[str]:
    return glob.glob(str(out / "cells" / "*" / "*" / "*" / "rl_model_*_steps.json"))


def children(pid: int) -> set[int]:
    """The living direct children of a process (Linux /proc)."""
    found: set[int] = set()
    for task in glob.glob(f"/proc/{pid}/task/*/children"):
        try:
            found |= {int(c) for c in Path(task).read_text().split()}
        except OSError:
            continue
    return found


def descendants(pid: int) -> set[int]:
    """All living descendants of a process (Linux /proc)."""
    found, frontier = set(), [pid]
    while frontier:
        below = children(frontier.pop())
        frontier += list(below - found)
        found |= below
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def kill(proc: subprocess.Popen) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


def assert_whole_curves(out: Path, n_steps: int, total: int) -> None:
    """Every result's curve: one row per iteration of n_steps, from the first to the last, none twice."""
    for cell_id, result in results(out).items():
        steps = [row["timesteps"] for row in result["curve"]]
        assert steps == list(range(n_steps, total + 1, n_steps)), (cell_id, steps)
        assert [row["iteration"] for row in result["curve"]] == list(range(1, len(steps) + 1))


# ------------------------------------------------------------------------------------------ PostgreSQL


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pg_bin(name: str) -> str | None:
    candidates = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return candidates[-1] if candidates else shutil.which(name)


def postgres_server():
    """A throwaway PostgreSQL server (Debian's ``postgresql`` package) on 127.0.0.1; yields its URL."""
    initdb, pg_ctl = _pg_bin("initdb"), _pg_bin("pg_ctl")
    if initdb is None or pg_ctl is None:
        pytest.skip("PostgreSQL server binaries (initdb, pg_ctl) are not installed: apt-get install postgresql")
    pytest.importorskip("psycopg2", reason="the PostgreSQL driver psycopg2 is not installed (test extra)")
    root = tempfile.mkdtemp(prefix="sb3gae-pg-")
    data, sockets = os.path.join(root, "data"), os.path.join(root, "sock")
    os.makedirs(sockets)
    as_user: list[str] = []
    if os.geteuid() == 0:  # postgres refuses to run as root
        shutil.chown(root, "postgres")
        shutil.chown(sockets, "postgres")
        as_user = ["runuser", "-u", "postgres", "--"]
    subprocess.run([*as_user, initdb, "-D", data, "-A", "trust", "-U", "postgres"], check=True, capture_output=True)
    port = _free_port()
    options = f"-p {port} -k {sockets} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=100"
    subprocess.run(
        [*as_user, pg_ctl, "-D", data, "-o", options, "-l", os.path.join(root, "log"), "-w", "start"],
        check=True,
        capture_output=True,
    )
    try:
        yield f"postgresql+psycopg2://postgres@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*as_user, pg_ctl, "-D", data, "-m", "immediate", "stop"], capture_output=True)
        shutil.rmtree(root, ignore_errors=True)
