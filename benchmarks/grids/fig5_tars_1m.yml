# Paper Figure 5 (TARS), longer: the fig45_robots settings (batches of 2048, γ = 0.99, 3 seeds,
# λ ∈ {0, 0.96, 0.98, 1}) for 1 000 000 steps per run (≈ 488 policy iterations), 5× fig45_robots' budget and
# about 1/50 of the paper's experience per run.
name: fig5_tars_1m
envs: [GaeTARS-v0]
n_timesteps: 1000000
seeds: 3
variants:
  - {label: "lambda=0", algo: gae_trpo, params: &p {gae_lambda: 0.0, gamma: 0.99, n_steps: 2048}}
  - {label: "lambda=0.96", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.96}}
  - {label: "lambda=0.98", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.98}}
  - {label: "lambda=1", algo: gae_trpo, params: {<<: *p, gae_lambda: 1.0}}
