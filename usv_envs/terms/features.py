"""Observations, reward terms and termination checks over a FormationSim batch (B, N).

Shared by the PettingZoo env, the Gymnasium envs and (batched) vector envs, so every env
computes the same numbers from the same simulation state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from usv_envs.core.sim import FormationSim
from usv_envs.model.paths import curvature_preview, speed_factor_preview
from usv_envs.terms.custom import CustomTerms, TermContext
from usv_envs.terms.rows import (
    DIST_SCALE,
    KAPPA_SCALE,
    NBR_POS_SCALE,
    NBR_VEL_SCALE,
    OBS_LIMIT,
    OVERSPEED,
    PROGRESS_MAX,
    PROGRESS_MIN,
    R_SCALE,
    REWARD_CLIP,
    REWARD_ERR_SCALE,
    REWARD_SPEED_SCALE,
    SCALE_INDEX,
    SCALES,
    SPIN_OUT_RATE,
    SURGE_ERR_SCALE,
    U_SCALE,
    V_SCALE,
    WIND_SCALE,
    FeatureActions,
    FeatureState,
)
from usv_envs.terms.tables import (
    OPTIONS,
    REWARD_TERMS,
    TERM_INDEX,
    TERMINATION_REASONS,
    WEIGHT_KEYS,
    FeatureConstants,
    observation_names,
    termination_reason,
)

if TYPE_CHECKING:
    from usv_envs.envs.config import EnvConfig

# Re-exported: usv_envs.terms.tables and usv_envs.terms.rows declare them.
__all__ = [
    "OBS_LIMIT",
    "REWARD_TERMS",
    "SCALES",
    "SCALE_INDEX",
    "TERMINATION_REASONS",
    "TERM_INDEX",
    "WEIGHT_KEYS",
    "Features",
    "observation_names",
    "termination_reason",
]


BACKENDS = ("numba", "numpy")


class Features:
    """Computes observations, rewards and terminations for ``sim`` under ``cfg``.

    ``backend="numpy"`` is the reference implementation (the methods below); ``"numba"``
    computes the same numbers in one compiled call (:mod:`usv_envs.terms.kernel`).
    """

    def __init__(self, cfg: EnvConfig, n_envs: int, backend: str = "numba") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend {backend!r} is not one of {list(BACKENDS)}")
        self.backend = backend
        self.cfg = cfg
        builtin = observation_names(cfg)
        self.custom = CustomTerms(cfg, n_envs, first_entry=len(builtin))
        self.has_custom = bool(self.custom)  # read every step: an attribute, not a call
        self.names = builtin + self.custom.names
        self.termination_reasons = self.custom.reasons  # names of the reason codes
        self.obs_dim = len(self.names)
        n = cfg.n_vessels
        self._lookahead = np.asarray(cfg.lookahead, dtype=np.float64)
        self._kappa = np.empty((n_envs, n, len(cfg.lookahead)))
        self._speed_factor = np.empty((n_envs, n, len(cfg.lookahead)))
        self._frame = 1 if cfg.frame == "path" else 0
        # Neighbour j of agent i, in index order with i left out.
        self._nbr = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64)
        self._limits = np.array([cfg.max_thrust, cfg.max_torque])
        self._obs = np.zeros((n_envs, n, self.obs_dim), np.float32)
        self._terms = np.zeros((n_envs, n, len(REWARD_TERMS) + 1))
        self._reason = np.zeros(n_envs, np.int64)
        self._vessel = np.zeros(n_envs, np.int64)
        self._scales = np.array(
            [cfg.error_obs_scale if value is None else value for _, value in SCALES],
            dtype=np.float64,
        )
        self._weights = np.array([getattr(cfg, key) for key in WEIGHT_KEYS], dtype=np.float64)
        self._corridor = -1.0 if cfg.corridor is None else float(cfg.corridor)
        self._zeros = np.zeros((n_envs, n, 2))
        # zero effort, C-contiguous as the step's energy rate (one compiled signature)
        self._zero_rate = np.zeros((n_envs, n))
        # The compiled kernel's constants, by name, and its output buffers (obs, terms,
        # reason, vessel).
        self.constants = FeatureConstants(
            lookahead=self._lookahead,
            limits=self._limits,
            scales=self._scales,
            weights=self._weights,
            corridor=self._corridor,
            frame=self._frame,
            **{flag: when(cfg) for when, flag in OPTIONS.values()},
        )
        self.outputs = (self._obs, self._terms, self._reason, self._vessel)

    def compute(
        self,
        sim: FormationSim,
        last_action: np.ndarray,
        energy_rate: np.ndarray | None = None,
        action_change: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(obs, terms, terminated, reason, vessel) at the current state.

        ``terms`` (B, N, len(REWARD_TERMS) + 1) holds the reward terms in REWARD_TERMS order
        and their sum last (valid until the next call). Without ``energy_rate`` (at reset)
        the terms are computed with zero effort.
        """
        if energy_rate is None:
            energy_rate = self._zero_rate
        if action_change is None:
            action_change = self._zeros
        if self.backend == "numpy":
            terminated, reason, vessel = self.termination(sim)
            named = self.rewards(sim, energy_rate, action_change, terminated)
            terms = np.stack([named[name] for name in (*REWARD_TERMS, "total")], axis=-1)
            obs = self.observations(sim, last_action)
            if self.has_custom:
                pad = np.zeros((*obs.shape[:2], self.obs_dim - obs.shape[-1]), np.float32)
                obs = np.concatenate([obs, pad], axis=-1)
                ctx = TermContext(sim, last_action, action_change, energy_rate, terminated)
                terminated = self.custom.apply(ctx, obs, terms, reason, vessel).terminated
            return obs, terms, terminated, reason, vessel
        from usv_envs.terms import kernel as features_kernel

        st = sim.state
        state = FeatureState(*(getattr(st, name) for name in FeatureState._fields))
        actions = FeatureActions(last_action, energy_rate, action_change)
        # A threaded simulation computes its features on the same threads (its step has just
        # set numba's thread count).
        if sim.parallel:
            features_kernel.compute_features_parallel(state, actions, self.constants, self.outputs)
        else:
            n_envs = st.eta.shape[0]
            features_kernel.compute_features(
                state, actions, self.constants, self.outputs, 0, n_envs
            )
        if self.has_custom:
            self.apply_custom(sim, last_action, energy_rate, action_change)
        return self._obs.copy(), self._terms, self._reason > 0, self._reason, self._vessel

    def apply_custom(
        self,
        sim: FormationSim,
        last_action: np.ndarray,
        energy_rate: np.ndarray,
        action_change: np.ndarray,
    ) -> None:
        """Add the custom terms (usv_envs.terms.custom) to the output buffers the
        compiled features just filled."""
        terminated = self._reason > 0
        ctx = TermContext(sim, last_action, action_change, energy_rate, terminated)
        self.custom.apply(ctx, self._obs, self._terms, self._reason, self._vessel)

    # ------------------------------------------------------------------ observations
    def observations(self, sim: FormationSim, last_action: np.ndarray) -> np.ndarray:
        """(B, N, obs_dim) float32 observations; non-finite values become 0, all clipped."""
        cfg = self.cfg
        pos_scale = cfg.error_obs_scale
        st = sim.state
        psi = st.eta[..., 2]
        cos_p, sin_p = np.cos(psi), np.sin(psi)
        u, v, r = st.nu[..., 0], st.nu[..., 1], st.nu[..., 2]
        heading_to_path = psi - sim.ctrl("chi_d")
        parts = [
            sim.ctrl("y_e")[..., None] / pos_scale,
            sim.ctrl("x_e")[..., None] / pos_scale,
            np.sin(sim.ctrl("psi_t"))[..., None],
            np.cos(sim.ctrl("psi_t"))[..., None],
            np.sin(heading_to_path)[..., None],
            np.cos(heading_to_path)[..., None],
            ((u - sim.ctrl("u_d")) / SURGE_ERR_SCALE)[..., None],
            (u / U_SCALE)[..., None],
            (v / V_SCALE)[..., None],
            (r / R_SCALE)[..., None],
        ]
        curvature_preview(st.segments, st.n_segments, st.theta, self._lookahead, self._kappa)
        parts.append(self._kappa * KAPPA_SCALE)
        fx, fy = sim.ctrl("form_x"), sim.ctrl("form_y")
        parts.append(np.stack([cos_p * fx + sin_p * fy, -sin_p * fx + cos_p * fy], -1) / pos_scale)
        if cfg.observe_coordination:
            theta = st.theta
            lag_leader = (theta[:, :1] - theta) / pos_scale
            lag_team = (theta.mean(axis=1, keepdims=True) - theta) / pos_scale
            leader_rate = np.broadcast_to(sim.ctrl("theta_dot")[:, :1], theta.shape) / U_SCALE
            parts.append(np.stack([lag_leader, lag_team, leader_rate], -1))
            speed_factor_preview(
                st.segments,
                st.n_segments,
                theta,
                st.offsets,
                self._frame,
                self._lookahead,
                self._speed_factor,
            )
            parts.append(self._speed_factor)
        if cfg.n_vessels > 1:
            pos = st.eta[..., :2]
            vel = np.stack([u * cos_p - v * sin_p, u * sin_p + v * cos_p], -1)
            dp = pos[:, self._nbr] - pos[:, :, None]  # (B, N, N-1, 2)
            dv = vel[:, self._nbr] - vel[:, :, None]
            c, s = cos_p[..., None], sin_p[..., None]
            rel = np.stack(
                [
                    (c * dp[..., 0] + s * dp[..., 1]) / NBR_POS_SCALE,
                    (-s * dp[..., 0] + c * dp[..., 1]) / NBR_POS_SCALE,
                    (c * dv[..., 0] + s * dv[..., 1]) / NBR_VEL_SCALE,
                    (-s * dv[..., 0] + c * dv[..., 1]) / NBR_VEL_SCALE,
                ],
                -1,
            )
            parts.append(rel.reshape(*rel.shape[:2], -1))
        parts.append(last_action)
        if cfg.observe_disturbance_estimate:
            hat = np.stack(
                [sim.ctrl("tau_hat_u"), sim.ctrl("tau_hat_v"), sim.ctrl("tau_hat_r")], -1
            )
            parts.append(hat / DIST_SCALE)
        if cfg.observe_weather:
            parts.append(self._weather(sim, cos_p, sin_p))
        if cfg.action_mode == "residual":
            parts.append(sim.reference_tau / self._limits)
        obs = np.concatenate(parts, axis=-1)
        np.nan_to_num(obs, copy=False, nan=0.0, posinf=OBS_LIMIT, neginf=-OBS_LIMIT)
        np.clip(obs, -OBS_LIMIT, OBS_LIMIT, out=obs)
        return obs.astype(np.float32)

    @staticmethod
    def _weather(sim: FormationSim, cos_p: np.ndarray, sin_p: np.ndarray) -> np.ndarray:
        """The observe_weather entries (terms.rows.obs_weather), (B, N, 6)."""
        st = sim.state
        u, v = st.nu[..., 0], st.nu[..., 1]
        vx = cos_p * u - sin_p * v + st.current[:, None, 0]
        vy = sin_p * u + cos_p * v + st.current[:, None, 1]
        course = np.arctan2(vy, vx) - sim.ctrl("chi_d")
        ax, ay = st.wind[:, None, 0] - vx, st.wind[:, None, 1] - vy
        a_u, a_v = cos_p * ax + sin_p * ay, -sin_p * ax + cos_p * ay
        apparent = np.hypot(a_u, a_v)
        with np.errstate(invalid="ignore", divide="ignore"):
            sin_a = np.where(apparent > 0.0, -a_v / apparent, 0.0)
            cos_a = np.where(apparent > 0.0, -a_u / apparent, 0.0)
        entries = [np.hypot(vx, vy) / U_SCALE, np.sin(course), np.cos(course),
                   apparent / WIND_SCALE, sin_a, cos_a]  # fmt: skip
        return np.stack(entries, axis=-1)

    # ------------------------------------------------------------------ rewards
    def rewards(
        self,
        sim: FormationSim,
        energy_rate: np.ndarray,
        action_change: np.ndarray,
        terminated: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """Named reward terms, each (B, N); ``total`` is their sum.

        ``energy_rate`` is the mean of (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 over the
        env step; ``action_change`` (B, N, 2) the action minus the previous one;
        ``terminated`` (B,) adds the termination penalty to every agent of that env.
        """
        cfg = self.cfg

        def err(x: np.ndarray, scale: float) -> np.ndarray:
            e = np.minimum(np.abs(np.nan_to_num(x, nan=np.inf)) / scale, REWARD_CLIP)
            return e

        formation = err(sim.formation_error, REWARD_ERR_SCALE)
        u_err = sim.state.nu[..., 0] - sim.ctrl("u_d")
        terms = {
            "cross_track": -cfg.w_cross_track * err(sim.ctrl("y_e"), REWARD_ERR_SCALE),
            "along_track": -cfg.w_along_track * err(sim.ctrl("x_e"), REWARD_ERR_SCALE),
            "formation": -cfg.w_formation * formation,
            "speed": -cfg.w_speed * err(u_err, REWARD_SPEED_SCALE),
            "effort": -cfg.w_effort * np.nan_to_num(energy_rate, nan=2.0),
            "action_rate": -cfg.w_action_rate * 0.5 * np.sum(np.square(action_change), axis=-1),
            "team": -cfg.w_team
            * np.broadcast_to(formation.mean(axis=1, keepdims=True), formation.shape),
            "progress": cfg.w_progress
            * np.clip(np.nan_to_num(sim.ctrl("theta_dot")) / U_SCALE, PROGRESS_MIN, PROGRESS_MAX),
            "alive": cfg.w_alive
            * np.broadcast_to(~terminated[:, None], formation.shape).astype(np.float64),
            "termination": -cfg.termination_penalty
            * np.broadcast_to(terminated[:, None], formation.shape).astype(np.float64),
        }
        terms["total"] = sum(terms[name] for name in REWARD_TERMS)
        return terms

    # ------------------------------------------------------------------ termination
    def termination(self, sim: FormationSim) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(terminated (B,), reason code (B,) into TERMINATION_REASONS, vessel index (B,))."""
        st = sim.state
        n_envs = st.eta.shape[0]
        reason = np.zeros(n_envs, dtype=np.int64)
        vessel = np.full(n_envs, -1, dtype=np.int64)
        code = TERMINATION_REASONS.index
        checks = []
        if self.cfg.corridor is not None:
            checks.append((code("corridor"), np.abs(sim.ctrl("y_e")) > self.cfg.corridor))
        checks.append((code("spin_out"), np.abs(st.nu[..., 2]) > SPIN_OUT_RATE))
        checks.append((code("overspeed"), np.hypot(st.nu[..., 0], st.nu[..., 1]) > OVERSPEED))
        finite = (
            np.isfinite(st.eta).all(-1) & np.isfinite(st.nu).all(-1) & np.isfinite(st.mu).all(-1)
        )
        checks.append((code("non_finite"), ~finite))
        for code, bad in checks:  # later checks (more severe) win
            hit = bad.any(axis=1)
            reason[hit] = code
            vessel[hit] = np.argmax(bad[hit], axis=1)
        return reason > 0, reason, vessel
