# SAC hyperparameters, keyed by action mode (see ppo.yaml for the layout).
residual:
  n_envs: 4
  env:  # the same training distribution and reward as ppo.yaml [residual]
    scenario: random
    action_mode: residual
    residual_scale: [1.0, 0.0]
    w_cross_track: 5.0
    w_formation: 2.0
    w_progress: 1.0
    w_effort: 0.0
    w_action_rate: 2.0
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [128, 128]
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  hyperparams:
    buffer_size: 300000
    learning_starts: 2000
    batch_size: 256
    train_freq: 4
    gradient_steps: 4
    learning_rate: 3.0e-4
    gamma: 0.99
    tau: 0.005
full:
  n_envs: 4
  env:
    scenario: random
    action_mode: full
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [256, 256]
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  hyperparams:
    buffer_size: 300000
    learning_starts: 2000
    batch_size: 256
    train_freq: 4
    gradient_steps: 4
    learning_rate: 3.0e-4
    gamma: 0.99
    tau: 0.005
