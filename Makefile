# The usual targets. `make run` and `make test` install everything they need first.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# On the project's build machines this takes the CPU build from local disk; elsewhere use e.g. TORCH=torch.
TORCH ?= torch==2.13.0
EXTRAS ?= test

.PHONY: install run test test-all lint format type docs bench bench-report results

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# setuptools tells every editable install of a remapped folder (envs/ -> gae_envs) that it uses a meta path
# finder: information only, silenced (PYTHONWARNINGS) so that the install is quiet.
install: $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH)"
	PYTHONWARNINGS=ignore $(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"

run: install
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/sb3-gae quickstart

test: install
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q

test-all: install
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q -m "slow or not slow"

lint:
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format:
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

type:
	$(BIN)/mypy

docs:
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

bench:
	$(BIN)/python benchmarks/throughput.py

# docs/results.md and the README's results table, from the committed result files (no training).
results:
	$(BIN)/python benchmarks/results_page.py

# Every sweep's tables and plots, again, from the committed raw results (no training).
bench-report:
	$(BIN)/sb3-gae sweep report benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3_cartpole
	$(BIN)/sb3-gae sweep report benchmarks/grids/fig45_robots.yml --out benchmarks/results/archive/fig45_robots --metrics return_mean x_velocity_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/fig4_humanoid_1m.yml --out benchmarks/results/archive/fig4_humanoid_1m --metrics return_mean x_velocity_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/fig5_tars_1m.yml --out benchmarks/results/archive/fig5_tars_1m --metrics return_mean x_velocity_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/robots_learnable.yml --out benchmarks/results/archive/robots_learnable --metrics return_mean x_velocity_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/critic_ablation.yml --out benchmarks/results/critic_ablation --metrics return_mean explained_variance --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/peers_mujoco.yml --out benchmarks/results/archive/peers_mujoco --metrics eval_return_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/peers_mujoco.yml --out benchmarks/results/archive/peers_mujoco --metrics eval_return_mean --x wall_s --suffix _wall
	$(BIN)/sb3-gae sweep report benchmarks/grids/mujoco_ablation.yml --out benchmarks/results/mujoco_ablation --metrics eval_return_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/mujoco_ablation.yml --out benchmarks/results/mujoco_ablation --metrics eval_return_mean --x wall_s --suffix _wall
	$(BIN)/sb3-gae sweep report benchmarks/grids/peers_mujoco_tuned.yml --out benchmarks/results/peers_mujoco_tuned --metrics eval_return_mean --x timesteps
	$(BIN)/sb3-gae sweep report benchmarks/grids/peers_mujoco_tuned.yml --out benchmarks/results/peers_mujoco_tuned --metrics eval_return_mean --x wall_s --suffix _wall
