# What the Python line `GAETRPO("MlpPolicy", "GaeHumanoid-v0").learn(...)` is missing against the gait recipe
# (zoo_hyperparams/gae_trpo.yml, GaeHumanoid-v0): start from GAETRPO's defaults (algo `gae_trpo` without `zoo:`
# is the library's defaults, one env, as the Python line builds it) and add the recipe's differences one at a
# time, each variant keeping the ones before it; the last variant is the recipe itself. 2 seeds x 5e6 steps, where
# the recipe's gait already shows; then `benchmarks/gait_grid.py` evaluates each final policy on the gait metric
# (deterministic episodes: length and forward speed; target >= 800 steps at >= 1.0 m/s).
# The other way round, "env route": variant 3 with the env itself better scaled instead of VecNormalize, its
# unbounded root x-y position left out of the observation (Gymnasium's keyword; the rest is of order 1 or a
# velocity).
#   OMP_NUM_THREADS=1 sb3-gae sweep run benchmarks/grids/python_line_gait.yml --out benchmarks/results/python_line_gait --workers 2
#   MUJOCO_GL=egl python benchmarks/gait_grid.py benchmarks/grids/python_line_gait.yml --out benchmarks/results/python_line_gait
name: python_line_gait
envs: [GaeHumanoid-v0]
n_timesteps: 5000000
seeds: [0, 1]
checkpoint_freq: 500000
variants:
  - {label: "1 defaults (the Python line)", algo: gae_trpo}
  - {label: "2 + batch of 16384 (1 env)", algo: gae_trpo, params: {n_steps: 16384}}
  - {label: "3 + 32 batched envs x 512", algo: gae_trpo, params: &batched {n_envs: 32, n_steps: 512}}
  - label: "4 + VecNormalize (observations)"
    algo: gae_trpo
    params: &normalized {<<: *batched, normalize: {norm_obs: true, norm_reward: false}}
  - {label: "5 + log-std -0.5", algo: gae_trpo, params: &log_std {<<: *normalized, policy_kwargs: {log_std_init: -0.5}}}
  - {label: "6 + lambda 0.98", algo: gae_trpo, params: &lam {<<: *log_std, gae_lambda: 0.98}}
  - {label: "7 + curvature on every 5th state (the recipe)", algo: gae_trpo, params: {<<: *lam, curvature_sub_sampling_factor: 5}}
  - label: "env route: 3 + positions out of the observation (no VecNormalize)"
    algo: gae_trpo
    params: {<<: *batched, env_kwargs: {exclude_current_positions_from_observation: true}}
