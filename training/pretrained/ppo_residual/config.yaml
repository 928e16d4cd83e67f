n_envs: 16
env:
  scenario: random
  action_mode: residual
  residual_scale:
  - 1.0
  - 0.0
  w_cross_track: 5.0
  w_formation: 6.0
  w_team: 6.0
  w_progress: 1.0
  w_effort: 0.0
  w_action_rate: 2.0
  error_obs_scale: 5.0
  observe_coordination: true
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
  log_std_init: -0.5
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
hyperparams:
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.998
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
algo: ppo
action_mode: residual
seed: 6
