#!/usr/bin/env bash
# Issue 15's long runs, one after the other, each resumable: rerun this script to go on where it stopped.
#   1. the ablation grid (benchmarks/grids/mujoco_ablation.yml), 2 workers, then its report;
#   2. the Optuna search of the gae_trpo entry on Hopper-v5, then Walker2d-v5 (sb3-gae train -optimize, journal
#      storage under benchmarks/results/tuning/, 2 runners sharing one study, 24 trials of 1M steps in all),
#      then each study's summary (benchmarks/tuning.py).
# Trials a killed runner left RUNNING are released before a search starts again (no runner is alive then).
# The tuned entries go into zoo_hyperparams/gae_trpo.yml by hand (from best.json), before the peers grid.
set -u
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl}
TRIALS=${TRIALS:-24}      # trials per study
BUDGET=${BUDGET:-1000000}  # steps per trial
TUNING=${TUNING:-benchmarks/results/tuning}
ABLATION=${ABLATION:-1}    # 0: skip the ablation (a smoke test of the searches: ABLATION=0 BUDGET=4096 TRIALS=2 TUNING=/tmp/t)

if [ "$ABLATION" = 1 ]; then
  grid=benchmarks/grids/mujoco_ablation.yml
  out=benchmarks/results/mujoco_ablation
  $PY benchmarks/sweep.py run $grid --out $out --workers 2 || exit $?
  $PY benchmarks/sweep.py report $grid --out $out --metrics eval_return_mean --x timesteps
  $PY benchmarks/sweep.py report $grid --out $out --metrics eval_return_mean --x wall_s --suffix _wall >/dev/null
fi

tune() {  # env id
  local env=$1 study="gae_trpo-$1" storage="$TUNING/$1.log"
  mkdir -p "$TUNING"
  if [ -f "$storage" ]; then
    $PY benchmarks/tuning.py release "$storage" --study "$study" || true  # no study yet: nothing to release
  fi
  local pids=()
  for runner in 1 2; do
    $PY -m sb3_gae train --algo gae_trpo --env "$env" -optimize --max-total-trials "$TRIALS" --n-trials "$TRIALS" \
      -n "$BUDGET" --n-evaluations 10 --eval-episodes 5 --sampler tpe --pruner median --n-startup-trials 8 \
      --storage "$storage" --study-name "$study" -f "logs/tuning/$env" > "logs/tuning_${env}_$runner.log" 2>&1 &
    pids+=($!)
    sleep 30  # the first runner creates the study
  done
  local status=0
  for pid in "${pids[@]}"; do wait "$pid" || status=$?; done
  $PY benchmarks/tuning.py summary "$storage" --study "$study" --out "$TUNING/$env"
  return $status
}
mkdir -p logs
tune Hopper-v5 || exit $?
tune Walker2d-v5 || exit $?
