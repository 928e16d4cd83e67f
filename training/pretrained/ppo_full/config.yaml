n_envs: 16
env:
  scenario: random
  action_mode: full
  w_progress: 4.0
  w_alive: 2.0
  termination_penalty: 200.0
  w_action_rate: 0.5
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 128
  - 128
  log_std_init: -1.5
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
hyperparams:
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
algo: ppo
action_mode: full
seed: 3
