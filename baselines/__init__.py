"""Scripted policies (the paper's reference controller and variants), rollouts, metrics and
the paper reproduction. Depends on ``usv_envs`` only."""
