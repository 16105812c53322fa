# GAETRPO (sb3-gae) hyperparameters in rl-baselines3-zoo's format.
#   sb3-gae train --algo gae_trpo --env GaeHumanoid-v0
# Paper: Schulman et al., "Generalized Advantage Estimation for Policy Gradients" (arXiv:1506.02438).
# γ = 0.99 in every experiment of the paper (§6.3). The paper gives no batch size, step sizes or budget:
# the values without a "Paper" comment are sb3-gae's documented choices (see docs/zoo.md), not tuned.
# Every entry logs the reward terms and the hyperparameters to TensorBoard (sb3_gae.callbacks.DashboardCallback).
# Keys rl-zoo3 evaluates as Python: see docs/zoo.md, "Configuration safety".

# Default hyperparameters for environments not explicitly listed
default: &gae-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  # Paper §6.2: two hidden layers of 50 ReLU units, no parameter shared between policy and value
  # function. GAETRPO's default policy_kwargs are exactly that, so no policy_kwargs here.
  gamma: 0.99              # Paper §6.3
  gae_lambda: 0.96         # Paper §6.3: fastest learning for λ in [0.92, 0.98]
  vf_lambda: 1.0           # Paper Eq. 25: Monte-Carlo value targets (λ_v < 1: TD(λ), §5 footnote)
  target_kl: 0.01          # δ, policy trust region (sb3-contrib TRPO's default)
  vf_target_kl: 0.05       # ε of Eq. 26, value trust region (sb3-gae's default)
  n_steps: 2048            # steps per env per iteration (sb3-contrib TRPO's default)
  callback: sb3_gae.callbacks.DashboardCallback

# === The paper's tasks (§6.2) ===

# Paper §6.2: Barto et al.'s cart-pole (Gymnasium's CartPole-v1 physics). Episodes of up to 1000 steps are
# sb3-gae's choice (the paper's text gives no episode length). The paper averages 21 seeds; batch and budget
# are sb3-gae's choice (the README's quickstart uses the same).
CartPole-v1:
  <<: *gae-defaults
  env_kwargs:
    max_episode_steps: 1000
  n_envs: 1
  n_steps: 1024
  n_timesteps: !!float 1e5
  gae_lambda: 0.96         # Paper Fig. 3: fastest for λ in [0.92, 0.98]

# The paper's 3D robots. The paper's text gives no batch size or budget; sb3-gae's choice here is 200
# iterations of 10 000 steps (4 envs × 2500) = 2e6 steps. No observation normalization: the paper
# mentions none.
GaeHumanoid-v0: &paper-robot
  <<: *gae-defaults
  n_envs: 4
  n_steps: 2500
  n_timesteps: !!float 2e6
  gae_lambda: 0.98         # Paper Fig. 4: λ = 0.98 learned fastest and produced the best final policy

GaeTARS-v0:
  <<: *paper-robot
  gae_lambda: 0.98         # Paper Fig. 5: λ = 0.98 fastest; λ = 1 reached a comparable final policy

# === Gymnasium MuJoCo -v5 tasks (not in the paper; untuned) ===
# Batch and normalization follow rl-zoo3's TRPO MuJoCo settings (zoo trpo.yml, *-v4 entries: 2 envs ×
# 1024 steps, VecNormalize) so that gae_trpo, trpo and ppo compare on the same footing;
# λ = 0.98 is the paper's best value on its locomotion tasks.
InvertedPendulum-v5: &mujoco-v5
  <<: *gae-defaults
  normalize: true
  n_envs: 2
  n_steps: 1024
  n_timesteps: !!float 1e6
  gae_lambda: 0.98

Hopper-v5:
  <<: *mujoco-v5

Walker2d-v5:
  <<: *mujoco-v5

HalfCheetah-v5:
  <<: *mujoco-v5

Ant-v5:
  <<: *mujoco-v5

Humanoid-v5:
  <<: *mujoco-v5
  n_timesteps: !!float 2e6
