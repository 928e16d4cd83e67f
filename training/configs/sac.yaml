# SAC hyperparameters, keyed by action mode (see ppo.yaml for the layout).
residual:
  n_envs: 4
  env:
    scenario: random
    action_mode: residual
    residual_scale: 0.5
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
