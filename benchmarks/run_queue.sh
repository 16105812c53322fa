#!/usr/bin/env bash
# The sweeps of benchmarks/README.md, one after the other, each resumable (rerun this script to go on).
set -u
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1
run() {  # grid, report args...
  local grid=$1; shift
  local name; name=$(basename "$grid" .yml)
  $PY benchmarks/sweep.py run "benchmarks/grids/$name.yml" --out "benchmarks/results/$name" --workers "${WORKERS:-2}"
  $PY benchmarks/sweep.py report "benchmarks/grids/$name.yml" --out "benchmarks/results/$name" "$@"
}
run fig3_cartpole
run fig45_robots --metrics return_mean x_velocity_mean --x timesteps
run fig4_humanoid_1m --metrics return_mean x_velocity_mean --x timesteps
run fig5_tars_1m --metrics return_mean x_velocity_mean --x timesteps
run peers_mujoco --metrics eval_return_mean --x timesteps
$PY benchmarks/sweep.py report benchmarks/grids/peers_mujoco.yml --out benchmarks/results/peers_mujoco \
  --metrics eval_return_mean --x wall_s --suffix _wall >/dev/null
