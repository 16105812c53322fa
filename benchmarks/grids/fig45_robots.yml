# Paper Figures 4 and 5: GAE λ on the 3D humanoid and on TARS, 3 seeds each (paper §6.3), γ = 0.99.
# Scaled to this 2-core machine: batches of 2048 transitions and 200 000 steps per run (≈ 98 policy
# iterations). The paper's text states no batch size or budget; this is our choice, enough for the early
# part of the curves only.
name: fig45_robots
envs: [GaeHumanoid-v0, GaeTARS-v0]
n_timesteps: 200000
seeds: 3
variants:
  - {label: "lambda=0", algo: gae_trpo, params: &p {gae_lambda: 0.0, gamma: 0.99, n_steps: 2048}}
  - {label: "lambda=0.96", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.96}}
  - {label: "lambda=0.98", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.98}}
  - {label: "lambda=1", algo: gae_trpo, params: {<<: *p, gae_lambda: 1.0}}
