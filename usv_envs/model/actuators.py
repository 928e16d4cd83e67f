"""The actuator stage: what the thruster and the rudder deliver to the hull for the input the
controller or the agent commanded (docs/model.md#conditions)."""

from __future__ import annotations

from usv_envs.jit.boundary import inlined


@inlined
def _channel(tau, effectiveness, bias, stuck, stuck_at, limit):  # pragma: no cover - compiled
    """One channel's applied force [N or N m] from its saturated command ``tau``."""
    x = effectiveness * tau + bias
    x = (1.0 - stuck) * x + stuck * stuck_at  # a stuck actuator delivers stuck_at
    return min(max(x, -limit), limit)


@inlined
def fault_acts(conditions, t: float) -> bool:
    """Whether a vessel's faults act at ``t`` [s]: from their onset to their end, and, with a
    period p > 0, for the first duty x p of each period from the onset."""
    onset, end = conditions.fault_onset[0], conditions.fault_end[0]
    if t < onset or t >= end:
        return False
    period = conditions.fault_period[0]
    return period == 0.0 or (t - onset) % period < conditions.fault_duty[0] * period


@inlined
def applied_input(conditions, g, t: float, tau_u: float, tau_r: float) -> tuple[float, float]:
    """The (surge force [N], yaw moment [N m]) applied to the hull for the saturated command
    (tau_u, tau_r) at time ``t`` [s] into the episode, under one vessel's ``conditions``
    (core.state.Conditions; docs/model.md#conditions). From the faults' onset on, each
    channel is scaled by its effectiveness [-], shifted by its bias [N, N m], replaced by
    ``stuck_at`` where it is stuck, and held within its saturation's share of the limits
    (the ControllerParams ``g``): an actuator delivers no more than it can, whatever its
    fault. Before the onset, from the end on and in an intermittent fault's breaks the
    actuators are healthy."""
    if not fault_acts(conditions, t):
        return tau_u, tau_r
    e, b, s, at, sat = (
        conditions.effectiveness, conditions.bias, conditions.stuck, conditions.stuck_at,
        conditions.saturation,
    )  # fmt: skip
    u = _channel(tau_u, e[0], b[0], s[0], at[0], sat[0] * g.max_thrust)
    r = _channel(tau_r, e[1], b[1], s[1], at[1], sat[1] * g.max_torque)
    return u, r
