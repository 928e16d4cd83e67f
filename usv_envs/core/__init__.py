"""The batched simulation: the state layout (:mod:`~usv_envs.core.layout`,
:mod:`~usv_envs.core.state`), the closed-loop right-hand side
(:mod:`~usv_envs.core.closed_loop`), the physics kernel (:mod:`~usv_envs.core.advance`) and the
batch of simulations with its buffers and generators (:mod:`~usv_envs.core.sim`)."""
