# The standard MuJoCo table: Hopper, Walker2d, HalfCheetah, Ant and Humanoid (-v5) at 1M steps, GAETRPO's one
# recipe against sb3-contrib TRPO and SB3 PPO, each through rl-zoo3's own machinery (`sb3-gae train --algo ...`).
#   OMP_NUM_THREADS=1 sb3-gae sweep run benchmarks/grids/mujoco_table.yml --out benchmarks/results/mujoco_table --workers 2
#   sb3-gae sweep report benchmarks/grids/mujoco_table.yml --out benchmarks/results/mujoco_table \
#       --metrics eval_return_mean --x timesteps
#   sb3-gae sweep report benchmarks/grids/mujoco_table.yml --out benchmarks/results/mujoco_table \
#       --metrics eval_return_mean --x wall_s --suffix _wall
#
# Fixed before any of this grid's GAETRPO numbers were seen:
# - GAETRPO runs one recipe on all five tasks: the -v5 recipe of zoo_hyperparams/gae_trpo.yml (&mujoco-v5: rl-zoo3's
#   TRPO settings, 2 x 1024 steps, lambda 0.95, 64 x 64 tanh, CG 25, delta and damping = the zoo TRPO entry's x the
#   action dimensions, one Eq. 26 value step at eps 0.2 toward TD(lambda) targets). The recipe was chosen on
#   Hopper-v5 and Walker2d-v5 alone (benchmarks/results/mujoco_ablation/); HalfCheetah, Ant and Humanoid were never
#   tuned on. Hopper-v5's and Walker2d-v5's zoo entries are tuned on top of the recipe: env_params below put those
#   two back to the plain recipe, so every task runs the same rule (tests/test_mujoco_recipe.py checks it).
# - Each baseline runs both its rl-zoo3 entry (zoo_hyperparams/trpo.yml, ppo.yml: copies of the zoo's -v4 entries)
#   and its library's documented defaults with VecNormalize. The rule: the defaults run seeds 3-4 first; where their
#   mean final there is above the zoo entry's on the same seeds, they are run on all of the zoo entry's seeds as well.
#   The table reports, per task and baseline, whichever config has the higher final mean over the full seeds (the
#   better of two for the baseline, on the seeds reported); both configs are listed in summary.md.
# - 5 seeds (3-7) for GAETRPO and TRPO, 3 (3-5) for PPO; a deterministic evaluation of 10 episodes every 25 000 steps;
#   final = the mean of the last 4 evaluations.
name: mujoco_table
envs: [Hopper-v5, Walker2d-v5, HalfCheetah-v5, Ant-v5, Humanoid-v5]
n_timesteps: 1000000
seeds: [3, 4, 5, 6, 7]
eval: {freq: 25000, episodes: 10}
summary_metric: eval_return_mean
variants:
  - label: "GAETRPO (recipe)"
    algo: "zoo:gae_trpo"
    env_params:
      Hopper-v5:
        n_steps: 1024
        gae_lambda: 0.95
        vf_lambda: 0.95
        target_kl: 0.03
        vf_target_kl: 0.2
        policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: 0.0}
      Walker2d-v5: {n_steps: 1024, target_kl: 0.06, vf_target_kl: 0.2}
  - {label: "TRPO (zoo)", algo: "zoo:trpo"}
  - {label: "PPO (zoo)", algo: "zoo:ppo", seeds: [3, 4, 5]}
  - {label: "TRPO (defaults)", algo: "trpo", params: {normalize: true}, seeds: [3, 4]}
  - {label: "PPO (defaults)", algo: "ppo", params: {normalize: true}, seeds: [3, 4]}
