"""
GAETRPO's lean collector (``fast_rollouts=True``, :mod:`sb3_gae.common.fast_rollout`) against SB3's own
``collect_rollouts`` (``fast_rollouts=False``), end to end on the documented commands, side by side in one run.

For each env, ``sb3-gae train --algo gae_trpo --env ENV -n STEPS --eval-freq -1 -params fast_rollouts:X`` runs
with X = True and X = False in turns, ``--repeats`` times; each run's training rate is the last ``time/fps`` row it
prints (startup excluded). The ratio of the medians is what the second path gains end to end.

    OMP_NUM_THREADS=2 MUJOCO_GL=egl python benchmarks/fast_rollouts_ab.py --repeats 2 \\
        --out benchmarks/results/speed/fast_rollouts_ab.json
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
#: env id -> steps per run (a few iterations of the zoo entry's batch)
ENVS = {"Hopper-v5": 30_720, "GaeHumanoid-v0": 163_840}


def rate(env_id: str, steps: int, fast: bool) -> float:
    """One run's last ``time/fps``."""
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-m", "sb3_gae", "train", "--algo", "gae_trpo", "--env", env_id, "-n", str(steps)]
        command += ["--eval-freq", "-1", "-f", tmp, "-params", f"fast_rollouts:{fast}"]
        output = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return float(re.findall(r"\|\s+fps\s+\|\s+([0-9.]+)", output)[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    result: dict[str, object] = {"nproc": os.cpu_count(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}
    for env_id, steps in ENVS.items():
        rates: dict[str, list[float]] = {"fast": [], "sb3": []}
        for _ in range(args.repeats):
            rates["fast"].append(rate(env_id, steps, True))
            rates["sb3"].append(rate(env_id, steps, False))
        ratio = statistics.median(rates["fast"]) / statistics.median(rates["sb3"])
        result[env_id] = {"steps": steps, "fps": rates, "fast_over_sb3": ratio}
        print(f"{env_id}: fast {rates['fast']}, SB3 {rates['sb3']}: {ratio:.3f}x", flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        command = "python benchmarks/fast_rollouts_ab.py " + " ".join(argv if argv is not None else sys.argv[1:])
        args.out.write_text(json.dumps({"command": command.strip(), **result}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
