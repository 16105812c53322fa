# Paper Figure 3: cart-pole, GAE λ over [0, 1] (both limits, dense in [0.9, 1]) plus "no value function".
# Paper §6.3: γ = 0.99, 21 seeds. The paper's text gives no batch size, episode length or budget: ours are
# episodes up to 1000 steps, batches of n_steps = 2000 transitions and 20 iterations (40 000 steps) per run.
# "no value function": reward-to-go minus the leave-one-out mean at the same timestep, complete episodes only
# (our baseline; the text names none).
name: fig3_cartpole
envs: [CartPole-v1]
env_kwargs: {max_episode_steps: 1000}
n_timesteps: 40000
seeds: 21
variants:
  - {label: "lambda=0", algo: gae_trpo, params: &p {gae_lambda: 0.0, gamma: 0.99, n_steps: 2000}}
  - {label: "lambda=0.5", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.5}}
  - {label: "lambda=0.8", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.8}}
  - {label: "lambda=0.9", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.9}}
  - {label: "lambda=0.92", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.92}}
  - {label: "lambda=0.94", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.94}}
  - {label: "lambda=0.96", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.96}}
  - {label: "lambda=0.98", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.98}}
  - {label: "lambda=0.99", algo: gae_trpo, params: {<<: *p, gae_lambda: 0.99}}
  - {label: "lambda=1", algo: gae_trpo, params: {<<: *p, gae_lambda: 1.0}}
  - {label: "no value function", algo: gae_trpo, params: {<<: *p, gae_lambda: 1.0, advantage_estimator: no_value_function}}
