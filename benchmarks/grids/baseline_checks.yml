# Why rl-zoo3's PPO entry ends Hopper below its published numbers here: the same entry (rl-zoo3's own ppo.yml
# Hopper-v4 entry, which zoo_hyperparams/ppo.yml copies for Hopper-v5) on Hopper-v4, seeds 3-4, with the
# evaluation of benchmarks/grids/peers_mujoco_tuned.yml (5 deterministic episodes every 25 000 steps), so that its
# finals compare with that grid's Hopper-v5 PPO seeds 3-4 (847 and 995) directly.
#   OMP_NUM_THREADS=1 sb3-gae sweep run benchmarks/grids/baseline_checks.yml --out benchmarks/results/baseline_checks --workers 2
#   sb3-gae sweep report benchmarks/grids/baseline_checks.yml --out benchmarks/results/baseline_checks \
#       --metrics eval_return_mean --x timesteps
name: baseline_checks
envs: [Hopper-v4]
n_timesteps: 1000000
seeds: [3, 4]
eval: {freq: 25000, episodes: 5}
summary_metric: eval_return_mean
variants:
  - {label: "PPO (zoo)", algo: "zoo:ppo"}
