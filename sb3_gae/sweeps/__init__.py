"""
Sweeps (``sb3-gae sweep run|report GRID``): a resumable grid of training runs, (env, variant, seed) cells, where
a variant is an algorithm with its hyperparameters (for example GAETRPO at one λ). Every cell is an
``sb3-gae train --resume`` run of a zoo entry plus the grid's overrides, passed as data in a generated ``-conf``
YAML (``OUT/cells/<cell>/conf.yml``); it checkpoints as it goes, and its result is written once to
``OUT/runs/<cell>.json`` (learning curve per iteration, at most 2 000 rows, wall time, versions, hardware,
command, the cell's whole definition).

    sb3-gae sweep run benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3_cartpole --workers 2
    sb3-gae sweep report benchmarks/grids/fig3_cartpole.yml --out benchmarks/results/fig3_cartpole

Past one machine, give every machine the same command with a shared Optuna storage (and a shared ``--out``):

    sb3-gae sweep run GRID --out /shared/disk/fig3 --storage journal:/shared/disk/fig3.journal
    sb3-gae sweep run GRID --out /shared/disk/fig3 --storage postgresql://user@host/db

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

The modules, one per concern: :mod:`~sb3_gae.sweeps.grid` (grid files and cells), :mod:`~sb3_gae.sweeps.cell`
(running one cell), :mod:`~sb3_gae.sweeps.results` (result files), :mod:`~sb3_gae.sweeps.store` (who runs which
cell), :mod:`~sb3_gae.sweeps.runner` (the workers), :mod:`~sb3_gae.sweeps.report` (tables and plots) and
:mod:`~sb3_gae.sweeps.cli` (the command line).
"""

from __future__ import annotations

from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """``sb3-gae sweep``: :func:`sb3_gae.sweeps.cli.main`, imported when called (``sb3-gae``'s other commands
    do not pay for it)."""
    from sb3_gae.sweeps.cli import main as sweep_main

    return sweep_main(argv)
