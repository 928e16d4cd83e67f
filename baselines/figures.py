"""PNG analogues of the paper's Figures 2-7 from a rollout (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path as FsPath

import numpy as np

from baselines.rollout import Trajectory

COLORS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown")


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _color(i: int) -> str:
    return COLORS[i % len(COLORS)]


def _label(i: int) -> str:
    return f"USV{i + 1}"


def fig_observer(traj: Trajectory, vessel: int = 0):
    """Fig. 2: observer estimate vs the lumped disturbance (surge, yaw) and its error."""
    plt = _plt()
    t = traj.time
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for col, (ch, unit, scale) in enumerate((("u", "kN", 1e-3), ("r", "kN m", 1e-3))):
        lumped = traj.r(f"lumped_{ch}")[:, vessel] * scale
        est = traj.r(f"hat_{ch}")[:, vessel] * scale
        ext = traj.r(f"ext_{ch}")[:, vessel] * scale
        ax = axes[0, col]
        ax.plot(t, lumped, color="0.55", lw=0.8, label="lumped disturbance (target)")
        ax.plot(t, ext, color="tab:green", lw=0.6, alpha=0.7, label="external (sea) part")
        ax.plot(t, est, color="tab:red", lw=0.8, ls="--", label="observer estimate")
        ax.set_ylabel(f"tau_e{ch} [{unit}]")
        ax.set_title(
            f"({'ac'[col]}) disturbance, {'surge' if ch == 'u' else 'yaw'} ({_label(vessel)})"
        )
        ax.legend(fontsize=7, loc="upper right")
        ax = axes[1, col]
        ax.plot(t, est - lumped, color="tab:red", lw=0.7)
        ax.set_ylabel(f"estimate error [{unit}]")
        ax.set_xlabel("t [s]")
        ax.set_title(f"({'bd'[col]}) observer error, {'surge' if ch == 'u' else 'yaw'}")
    fig.tight_layout()
    return fig


def fig_tracks(traj: Trajectory, snapshots: tuple[float, ...] = (0, 60, 120, 200, 300, 400)):
    """Fig. 3: desired paths (each vessel's offset copy) and the actual tracks."""
    plt = _plt()
    cfg = traj.config
    fig, ax = plt.subplots(figsize=(8.5, 7.5))
    s_max = float(np.max(traj.theta[-1])) + 50.0
    s = np.linspace(0.0, s_max, 3000)
    frame = "path" if cfg.gains.offset_frame == 1 else "earth"
    for i in range(cfg.n_vessels):
        ev = cfg.path.evaluate(s, cfg.offsets[i], frame)
        ax.plot(ev["x"], ev["y"], color=_color(i), ls="--", lw=1.0, alpha=0.6)
        ax.plot(
            traj.eta[:, i, 0],
            traj.eta[:, i, 1],
            color=_color(i),
            lw=1.4,
            label=f"{_label(i)} track",
        )
    for ts in snapshots:
        k = int(np.searchsorted(traj.time, ts))
        if k >= traj.time.size:
            continue
        pts = traj.eta[k, :, :2]
        ax.plot(pts[:, 0], pts[:, 1], color="0.3", lw=0.6, marker="o", ms=3)
        ax.annotate(
            f"{traj.time[k]:.0f} s", pts[0], fontsize=7, xytext=(4, 4), textcoords="offset points"
        )
    for s_kink, _ in cfg.path.kinks():
        for i in range(cfg.n_vessels):
            ev = cfg.path.evaluate(s_kink, cfg.offsets[i], frame)
            ax.plot(ev["x"], ev["y"], marker="x", color="k", ms=7)
    ax.plot([], [], color="0.4", ls="--", label="desired paths")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Formation tracks (dashed: desired paths; x: kink; grey: formation snapshots)")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _per_vessel(traj: Trajectory, series: list[tuple[str, np.ndarray, str]], title: str):
    plt = _plt()
    fig, axes = plt.subplots(
        len(series), 1, figsize=(10, 3.0 * len(series)), sharex=True, squeeze=False
    )
    for ax, (label, data, letter) in zip(axes[:, 0], series, strict=True):
        for i in range(traj.config.n_vessels):
            ax.plot(traj.time, data[:, i], color=_color(i), lw=0.8, label=_label(i))
        ax.set_ylabel(label)
        ax.set_title(f"({letter}) {label}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=traj.config.n_vessels)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig_errors(traj: Trajectory):
    """Fig. 4: along-track (longitudinal) and cross-track (lateral) errors."""
    return _per_vessel(
        traj,
        [("x_e [m]", traj.c("x_e"), "a"), ("y_e [m]", traj.c("y_e"), "b")],
        "Path-following errors",
    )


def fig_inputs(traj: Trajectory):
    """Fig. 5: applied yaw moment and surge force."""
    return _per_vessel(
        traj,
        [
            ("tau_r [kN m]", traj.r("tau_r") * 1e-3, "a"),
            ("tau_u [kN]", traj.r("tau_u") * 1e-3, "b"),
        ],
        "Control inputs",
    )


def fig_heading(traj: Trajectory):
    """Fig. 6: heading psi (solid) and LOS desired heading psi_d (dashed), in degrees."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4))
    for i in range(traj.config.n_vessels):
        psi = np.degrees(np.unwrap(traj.eta[:, i, 2]))
        psi_d = psi - np.degrees(traj.c("psi_t")[:, i])
        ax.plot(traj.time, psi_d, color=_color(i), lw=0.8, ls="--", alpha=0.7)
        ax.plot(traj.time, psi, color=_color(i), lw=1.0, label=_label(i))
    ax.plot([], [], color="0.4", ls="--", label="desired heading")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("heading [deg]")
    ax.set_title("Heading angles")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_speed(traj: Trajectory):
    """Fig. 7: surge speed u and its set point."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 1]})
    for ax, t_max in zip(axes, (None, 10.0), strict=True):
        mask = slice(None) if t_max is None else traj.time <= t_max
        for i in range(traj.config.n_vessels):
            ax.plot(traj.time[mask], traj.nu[mask, i, 0], color=_color(i), lw=0.9, label=_label(i))
        ax.plot(traj.time[mask], traj.c("u_d")[mask, 0], color="k", ls=":", lw=1.0, label="u_d")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("surge speed u [m/s]")
    axes[0].set_title("Surge speed")
    axes[1].set_title("first 10 s")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


FIGURES = {
    "fig2_observer.png": fig_observer,
    "fig3_tracks.png": fig_tracks,
    "fig4_errors.png": fig_errors,
    "fig5_inputs.png": fig_inputs,
    "fig6_heading.png": fig_heading,
    "fig7_speed.png": fig_speed,
}


def save_figures(traj: Trajectory, out: FsPath, dpi: int = 110) -> list[FsPath]:
    """Write every figure of :data:`FIGURES` into ``out``; returns the file paths."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in FIGURES.items():
        fig = make(traj)
        fig.savefig(out / name, dpi=dpi)
        plt.close(fig)
        written.append(out / name)
    return written
