# PPO hyperparameters, keyed by action mode. `env` holds formation env keyword arguments
# (training distribution); `n_envs` formation envs run in one FormationVectorEnv and every
# vessel is one SB3 env (parameter sharing).
residual:
  n_envs: 16
  env:
    scenario: random
    action_mode: residual
    residual_scale: [1.0, 0.0]  # thrust only: the formation is an along-track problem
    w_cross_track: 5.0  # do not trade the reference's path accuracy for formation
    w_formation: 6.0  # strong enough to resolve sub-metre errors (2.0: 0.87 m, 6.0: 0.63 m on validation)
    w_team: 6.0  # the leader too answers for the followers (it can wait for them in turns)
    w_progress: 1.0  # without speed or progress terms the agent learned to stop everyone
    w_effort: 0.0  # with it the agent learned to save energy by slowing everyone down
    w_action_rate: 2.0  # bang-bang thrust shakes the heading loop (seen in training)
    observe_coordination: true  # path lags and speed factors: what the sync law uses
    error_obs_scale: 5.0  # errors and lags / 5 m (50 m: 0.63 m on validation, 5 m: 0.49 m)
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -0.5
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  hyperparams:
    n_steps: 128
    batch_size: 1024
    n_epochs: 10
    learning_rate: 3.0e-4
    gamma: 0.998
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    max_grad_norm: 0.5
full:
  n_envs: 16
  env:
    scenario: random
    action_mode: full
    w_progress: 4.0  # without it the agent learned to stop (errors vanish at 0.4 m/s)
    w_alive: 2.0  # per-step costs are negative: without a bonus, spinning out early pays
    termination_penalty: 200.0
    w_action_rate: 0.5
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  hyperparams:
    n_steps: 256
    batch_size: 2048
    n_epochs: 5
    learning_rate: 3.0e-4
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    max_grad_norm: 0.5
