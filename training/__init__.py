"""Training and evaluation of learned agents (stable-baselines3), and the ``usv-envs`` CLI."""
