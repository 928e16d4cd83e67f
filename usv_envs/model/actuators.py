"""The actuator stage: what the thruster and the rudder deliver to the hull for the input the
controller or the agent commanded (docs/model.md#conditions)."""

from __future__ import annotations

from usv_envs.jit.boundary import inlined


@inlined
def applied_input(conditions, tau_u: float, tau_r: float) -> tuple[float, float]:
    """The (surge force [N], yaw moment [N m]) applied to the hull for the saturated command
    (tau_u, tau_r), under one vessel's ``conditions`` (core.state.Conditions): scaled by the
    actuators' effectiveness (thrust, torque) [-]."""
    effectiveness = conditions.effectiveness
    return effectiveness[0] * tau_u, effectiveness[1] * tau_r
