"""The actuator stage: what the thruster and the rudder deliver to the hull for the input the
controller or the agent commanded (docs/model.md#conditions)."""

from __future__ import annotations

from usv_envs.jit.boundary import inlined


@inlined
def applied_input(conditions, g, tau_u: float, tau_r: float) -> tuple[float, float]:
    """The (surge force [N], yaw moment [N m]) applied to the hull for the saturated command
    (tau_u, tau_r), under one vessel's ``conditions`` (core.state.Conditions): scaled by the
    actuators' effectiveness (thrust, torque) [-], shifted by their bias [N, N m], and held
    within the actuators' limits (the ControllerParams ``g``: an actuator delivers no more
    than it can, whatever its fault)."""
    effectiveness, bias = conditions.effectiveness, conditions.bias
    u = effectiveness[0] * tau_u + bias[0]
    r = effectiveness[1] * tau_r + bias[1]
    return min(max(u, -g.max_thrust), g.max_thrust), min(max(r, -g.max_torque), g.max_torque)
