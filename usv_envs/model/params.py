"""Frozen parameter records of the vessel and of the paper's controller.

They are ``typing.NamedTuple`` classes: immutable like a frozen dataclass, and the compiled
(numba) kernels take them directly as arguments, so there is one definition of every number.
SI units throughout (docs/model.md#vessel-model, #paper-scenario).
"""

from __future__ import annotations

from typing import NamedTuple

from usv_envs.jit.boundary import inline_jitable

# Option codes used by the compiled kernels (strings are the public spelling).
HEADING_LAWS = ("corrected", "printed")
RD_SOURCES = ("analytic", "prefilter", "numerical")
OFFSET_FRAMES = ("earth", "path")
MODEL_ERROR_SIDES = ("controller", "plant", "none")


class VesselParams(NamedTuple):
    """3-DOF surge/sway/yaw model M nu_dot + C(nu) nu + D(nu) nu = tau + tau_e
    (docs/model.md#vessel-model).

    Defaults are Table 1 of the paper (the true plant).
    """

    m11: float = 2403.0  # surge mass incl. added mass [kg]
    m22: float = 3350.0  # sway mass incl. added mass [kg]
    m33: float = 24896.0  # yaw inertia incl. added inertia [kg m^2]
    d11: float = 24.5  # linear surge damping [kg/s]
    d11q: float = 50.0  # quadratic surge damping, d11(u) = d11 + d11q |u| [kg/m]
    d22: float = 580.0  # linear sway damping [kg/s]
    d22q: float = 450.0  # quadratic sway damping [kg/m]
    d33: float = 1420.0  # linear yaw damping [kg m^2/s]
    d33q: float = 1250.0  # quadratic yaw damping [kg m^2]
    length: float = 5.2  # hull length, for rendering only [m]

    def scaled(self, mass_factor: float, damping_factor: float) -> VesselParams:
        """A copy with M scaled by ``mass_factor`` and all of D(nu) by ``damping_factor``."""
        return self._replace(
            m11=self.m11 * mass_factor,
            m22=self.m22 * mass_factor,
            m33=self.m33 * mass_factor,
            d11=self.d11 * damping_factor,
            d11q=self.d11q * damping_factor,
            d22=self.d22 * damping_factor,
            d22q=self.d22q * damping_factor,
            d33=self.d33 * damping_factor,
            d33q=self.d33q * damping_factor,
        )


@inline_jitable
def plant_scaled(p: VesselParams, mass_factor: float, damping_factor: float) -> VesselParams:
    """:meth:`VesselParams.scaled` for compiled callers (the per-env plant conditions)."""
    return VesselParams(
        p.m11 * mass_factor, p.m22 * mass_factor, p.m33 * mass_factor,
        p.d11 * damping_factor, p.d11q * damping_factor, p.d22 * damping_factor,
        p.d22q * damping_factor, p.d33 * damping_factor, p.d33q * damping_factor, p.length,
    )  # fmt: skip


class ControllerParams(NamedTuple):
    """Gains and options of the reference controller (docs/model.md#paper-scenario).

    Option fields hold integer codes; build instances with :func:`controller_params` to use
    the string names.
    """

    k_eu: float = 10.0  # observer gain, surge [1/s]
    k_ev: float = 10.0  # observer gain, sway [1/s]
    k_er: float = 10.0  # observer gain, yaw [1/s]
    k_u: float = 2.5  # surge error gain [1/s]
    lam: float = 0.5  # sliding-surface slope lambda [1/s]
    k_tr: float = 0.2  # sliding-surface gain [1/s]
    delta: float = 50.0  # LOS look-ahead distance [m]
    k_x: float = 0.5  # along-track gain in the path-parameter law (eq. 6) [1/s]
    u0: float = 8.0  # desired surge speed [m/s]
    t_f: float = 0.5  # r_d derivative filter time constant (analytic source) [s]
    w_f: float = 0.5  # reference prefilter natural frequency (prefilter source) [rad/s]
    t_num: float = 0.2  # dirty-derivative time constant (numerical source) [s]
    k_s: float = 0.0  # formation coordination gain (0 = paper, no coupling) [1/s]
    sync_limit: float = 2.0  # saturation of the coordination speed correction [m/s]
    surface_bound: float = 0.0  # bound p of S = r_t + lam p tanh(psi_t/p); 0 = off [rad]
    max_thrust: float = 7000.0  # actuator limit |tau_u| [N]
    max_torque: float = 30000.0  # actuator limit |tau_r| [N m]
    observer: bool = True  # use the disturbance observer estimate in the laws
    heading_law: int = 0  # index into HEADING_LAWS
    rd_source: int = 0  # index into RD_SOURCES
    offset_frame: int = 0  # index into OFFSET_FRAMES


def _code(name: str, value: str, options: tuple[str, ...]) -> int:
    if value not in options:
        raise ValueError(f"{name}={value!r} is not one of {list(options)}")
    return options.index(value)


def controller_params(
    *,
    heading_law: str = "corrected",
    rd_source: str = "analytic",
    offset_frame: str = "earth",
    **gains: float,
) -> ControllerParams:
    """Build :class:`ControllerParams` from option names and gain overrides.

    Raises ``ValueError`` for unknown option names or gains, and for non-positive gains
    where the law needs them positive.
    """
    valid = set(ControllerParams._fields) - {"heading_law", "rd_source", "offset_frame"}
    unknown = set(gains) - valid
    if unknown:
        raise ValueError(
            f"unknown controller parameter(s) {sorted(unknown)}; valid: {sorted(valid)}"
        )
    params = ControllerParams(
        heading_law=_code("heading_law", heading_law, HEADING_LAWS),
        rd_source=_code("rd_source", rd_source, RD_SOURCES),
        offset_frame=_code("offset_frame", offset_frame, OFFSET_FRAMES),
        **gains,
    )
    positive = ("k_eu", "k_ev", "k_er", "k_u", "lam", "k_tr", "delta", "t_f", "w_f", "t_num")
    positive += ("max_thrust", "max_torque")
    for name in positive:
        value = getattr(params, name)
        if not (value > 0 and value < float("inf")):
            raise ValueError(
                f"controller parameter {name} must be positive and finite, got {value}"
            )
    for name in ("k_x", "u0", "k_s", "sync_limit", "surface_bound"):
        value = getattr(params, name)
        if not (value >= 0 and value < float("inf")):
            raise ValueError(f"controller parameter {name} must be >= 0 and finite, got {value}")
    return params


# The model error of docs/model.md#model-uncertainty: the erroneous model's factors on the
# masses and on the damping (the defaults of every argument that sets them).
MASS_FACTOR = 0.9
DAMPING_FACTOR = 1.1
# The actuator limits, defaults of every argument that sets them: |tau_u| [N], |tau_r| [N m].
MAX_THRUST = ControllerParams._field_defaults["max_thrust"]
MAX_TORQUE = ControllerParams._field_defaults["max_torque"]


def model_pair(
    side: str = "controller",
    mass_factor: float = MASS_FACTOR,
    damping_factor: float = DAMPING_FACTOR,
) -> tuple[VesselParams, VesselParams]:
    """(plant, controller model) for a model-error reading (docs/model.md#model-uncertainty).

    ``controller`` (default): the plant is Table 1, the controller and observer use
    ``mass_factor`` M and ``damping_factor`` D. ``plant``: the opposite. ``none``: both exact.
    """
    _code("model_error_side", side, MODEL_ERROR_SIDES)
    for name, value in (("mass_factor", mass_factor), ("damping_factor", damping_factor)):
        if not (0 < value < float("inf")):
            raise ValueError(f"{name} must be positive and finite, got {value}")
    table1 = VesselParams()
    perturbed = table1.scaled(mass_factor, damping_factor)
    if side == "controller":
        return table1, perturbed
    if side == "plant":
        return perturbed, table1
    return table1, table1
