"""
The physics helper's ``auto`` rule on this machine: the documented command alone, and two of it at once (what a
2-worker sweep runs), each with ``--physics-helper`` off, on and auto, side by side in one run.

Each case starts its ``sb3-gae train --algo gae_trpo --env GaeHumanoid-v0 -n STEPS`` process(es) at the same time
and reads each process's training rate from the last ``time/fps`` row it prints (startup excluded); a case's rate
is the sum over its processes. Two at once run one torch thread each, as a sweep's workers do. With two processes
on two cores, ``on`` gives each its helper (four spinning processes on two cores), while ``auto`` gives a helper
only where a core is free (one of the two). The cases run in turns, ``--repeats`` times, so that a drift of the
machine touches every case alike.

    OMP_NUM_THREADS=2 MUJOCO_GL=egl python benchmarks/helper_auto.py --steps 163840 --repeats 2 \
        --out benchmarks/results/speed/helper_auto.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("alone", 1, "off"),
    ("alone", 1, "auto"),
    ("two at once", 2, "off"),
    ("two at once", 2, "on"),
    ("two at once", 2, "auto"),
]


def _command(steps: int, helper: str, folder: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_gae",
        "train",
        "--algo",
        "gae_trpo",
        "--env",
        "GaeHumanoid-v0",
        "-n",
        str(steps),
        "--eval-freq",
        "-1",
        "--physics-helper",
        helper,
        "-f",
        str(folder),
    ]


def _fps(output: str) -> float:
    rates = re.findall(r"\|\s+fps\s+\|\s+([0-9.]+)", output)
    if not rates:
        raise RuntimeError(f"no time/fps row in the output:\n{output[-2000:]}")
    return float(rates[-1])


def run_case(processes: int, helper: str, steps: int, slots: Path) -> dict[str, object]:
    """
    Start ``processes`` trainings at once; :return: each one's last fps and whether it had the helper. One process
    runs torch on the threads it is given (``OMP_NUM_THREADS``); several run one torch thread each, as a sweep's
    workers do (``OMP_NUM_THREADS=1``: with more, their torch threads alone oversubscribe the cores).
    """
    env = {**os.environ, "GAE_ENVS_CPU_SLOTS": str(slots)}
    if processes > 1:
        env["OMP_NUM_THREADS"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        procs = [
            subprocess.Popen(
                _command(steps, helper, Path(tmp) / str(i)),
                cwd=ROOT,
                env=env,
                text=True,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
            )
            for i in range(processes)
        ]
        outputs = [proc.communicate(timeout=1800)[0] for proc in procs]
    for proc, output in zip(procs, outputs, strict=True):
        if proc.returncode != 0:
            raise RuntimeError(f"sb3-gae train exited {proc.returncode}:\n{output[-2000:]}")
    helpers = [helper == "on" or "--physics-helper auto: on" in output for output in outputs]
    return {"fps": [_fps(output) for output in outputs], "helper": helpers}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=163_840)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as slots:
        for repeat in range(args.repeats):
            for name, processes, helper in CASES:
                result = run_case(processes, helper, args.steps, Path(slots))
                fps: list[float] = result["fps"]  # type: ignore[assignment]
                total = sum(fps)
                row = {"repeat": repeat, "case": name, "processes": processes, "physics_helper": helper, **result}
                rows.append({**row, "total_fps": total})
                print(f"repeat {repeat}: {name}, --physics-helper {helper}: {result} (total {total:.0f})", flush=True)
    summary = {}
    for name, _, helper in CASES:
        totals = [float(r["total_fps"]) for r in rows if r["case"] == name and r["physics_helper"] == helper]  # type: ignore[arg-type]
        summary[f"{name}, {helper}"] = statistics.median(totals)
    print(json.dumps(summary, indent=1))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        command = "python benchmarks/helper_auto.py " + " ".join(argv if argv is not None else sys.argv[1:])
        record = {"command": command.strip(), "nproc": os.cpu_count(), "rows": rows, "median_total_fps": summary}
        args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
