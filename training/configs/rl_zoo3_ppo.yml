# rl-zoo3 hyperparameters (PPO) for the Gymnasium ids of usv_envs:
#   python -m rl_zoo3.train --algo ppo --env usv_envs/USVPathFollowing-v0 \
#       --gym-packages usv_envs --conf-file training/configs/rl_zoo3_ppo.yml
# One vessel on random paths with full thrust and torque: the env terms and PPO settings of
# training/configs/ppo.yaml [full].
usv_envs/USVPathFollowing-v0:
  env_kwargs:
    scenario: random
    action_mode: full
    w_progress: 4.0
    w_alive: 2.0
    termination_penalty: 200.0
    w_action_rate: 0.5
  n_envs: 16
  n_timesteps: !!float 6e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.5)"
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
