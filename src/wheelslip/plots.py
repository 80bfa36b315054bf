"""One function per figure; each takes a SimResult and returns a matplotlib Figure.

Slips are shown in percent (user-facing); everything else in SI units.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files, not windows: works on a headless machine
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .sim.result import SimResult  # noqa: E402

WHEELS = ("FL", "FR", "RL", "RR")
_STYLE = {"FL": "C0--", "FR": "C1--", "RL": "C0-", "RR": "C1-"}


def _wheel_lines(ax, res: SimResult, prefix: str, scale: float = 1.0, wheels=WHEELS) -> None:
    for w in wheels:
        name = f"{prefix}_{w}"
        if name in res:
            ax.plot(res.t, res[name] * scale, _STYLE[w], lw=1.0, label=w)
    ax.legend(loc="best", fontsize=8, ncol=4)
    ax.grid(True, alpha=0.3)


def _figure(rows: int, title: str, res: SimResult) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows + 0.6), sharex=True, squeeze=False)
    scen = res.meta.get("scenario", "")
    ctrl = res.meta.get("controller", "")
    fig.suptitle(f"{title}: {scen} ({ctrl})")
    axes[-1, 0].set_xlabel("time (s)")
    return fig, axes[:, 0]


def plot_speeds(res: SimResult) -> Figure:
    """Vehicle speed (true and estimated) and wheel circumferential speeds."""
    fig, (a1, a2) = _figure(2, "Speeds", res)
    a1.plot(res.t, res["vx"], "k-", lw=1.2, label="vx (true)")
    if "vx_est" in res:
        a1.plot(res.t, res["vx_est"], "C3:", lw=1.0, label="vx estimated (ECU)")
    a1.set_ylabel("speed (m/s)")
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    _wheel_lines(a2, res, "omega")
    a2.set_ylabel("wheel speed (rad/s)")
    fig.tight_layout()
    return fig


def plot_slips(res: SimResult) -> Figure:
    """Longitudinal slip of every wheel (%), with the controller's reference where there is one."""
    fig, (a1, a2) = _figure(2, "Slip", res)
    _wheel_lines(a1, res, "kappa", 100.0, wheels=("RL", "RR"))
    if "kappa_ref" in res and np.any(res["ctrl_active"] > 0.5):
        ref = np.where(res["ctrl_active"] > 0.5, res["kappa_ref"], np.nan) * 100.0
        a1.plot(res.t, ref, "k:", lw=1.2, label="reference")
        a1.legend(fontsize=8, ncol=3)
    a1.set_ylabel("rear slip (%)")
    _wheel_lines(a2, res, "kappa", 100.0, wheels=("FL", "FR"))
    a2.set_ylabel("front slip (%)")
    for ax in (a1, a2):
        lo, hi = ax.get_ylim()
        ax.set_ylim(max(lo, -105.0), min(hi, 105.0))
    fig.tight_layout()
    return fig


def _per_wheel(res: SimResult, title: str, panels: tuple[tuple[str, str], ...]) -> Figure:
    """One panel per ``(channel prefix, y label)``, a line per wheel."""
    fig, axes = _figure(len(panels), title, res)
    for ax, (prefix, label) in zip(axes, panels, strict=True):
        _wheel_lines(ax, res, prefix)
        ax.set_ylabel(label)
    fig.tight_layout()
    return fig


def plot_forces(res: SimResult) -> Figure:
    """Longitudinal and lateral tire forces (N)."""
    return _per_wheel(res, "Tire forces", (("fx", "Fx (N)"), ("fy", "Fy (N)")))


def plot_loads(res: SimResult) -> Figure:
    """Vertical wheel loads (N)."""
    return _per_wheel(res, "Vertical loads", (("fz", "Fz (N)"),))


def plot_torques(res: SimResult) -> Figure:
    """Motor torque (request, command, actual), LSD clutch torque and brake torques (N m)."""
    fig, (a1, a2) = _figure(2, "Torques", res)
    for name, style, label in (
        ("torque_request", "C7-", "driver request"),
        ("motor_torque_cmd", "C3--", "command"),
        ("motor_torque", "k-", "motor (actual)"),
    ):
        if name in res:
            a1.plot(res.t, res[name], style, lw=1.0, label=label)
    a1.set_ylabel("motor torque (N m)")
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    if "lsd_torque" in res:
        a2.plot(res.t, res["lsd_torque"], "C2-", lw=1.0, label="LSD clutch")
    _wheel_lines(a2, res, "brake_torque")
    a2.set_ylabel("torque (N m)")
    fig.tight_layout()
    return fig


def plot_friction(res: SimResult) -> Figure:
    """Road friction coefficient seen by each wheel (-)."""
    fig = _per_wheel(res, "Road friction", (("mu", "mu (-)"),))
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, 0.0), max(hi, 1.1))
    return fig


def plot_stability(res: SimResult) -> Figure:
    """Yaw rate and body sideslip (truth and the stability layer's estimate), and the layer's
    torque cap (1 = no intervention)."""
    fig, (a1, a2, a3) = _figure(3, "Stability", res)
    a1.plot(res.t, res["yaw_rate"], "k-", lw=1.0, label="yaw rate (true)")
    if "ctrl_yaw_rate_error" in res:
        a1.plot(res.t, res["ctrl_yaw_rate_error"], "C3-", lw=1.0, label="oversteer yaw error")
    a1.set_ylabel("yaw rate (rad/s)")
    a2.plot(res.t, np.degrees(np.arctan2(res["vy"], res["vx"])), "k-", lw=1.0,
            label="body sideslip (true)")  # fmt: skip
    if "ctrl_beta_est" in res:
        a2.plot(res.t, np.degrees(res["ctrl_beta_est"]), "C0--", lw=1.0, label="estimate (ECU)")
    a2.set_ylabel("sideslip (deg)")
    if "ctrl_stability_scale" in res:
        a3.plot(res.t, res["ctrl_stability_scale"], "C2-", lw=1.2, label="torque cap")
    a3.set_ylim(-0.05, 1.1)
    a3.set_ylabel("torque cap (-)")
    for ax in (a1, a2, a3):
        ax.legend(fontsize=8, loc="best")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def mark_lost_control(fig: Figure, t: float) -> None:
    """A red line at time ``t`` (s) on every panel, labelled on the first."""
    for i, ax in enumerate(fig.axes):
        ax.axvline(t, color="red", lw=1.5, alpha=0.8)
        if i == 0:
            ax.annotate(f"control lost {t:.2f} s", (t, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(4, -12), textcoords="offset points", color="red", fontsize=9)


OVERVIEW = {
    "speeds": plot_speeds,
    "slips": plot_slips,
    "forces": plot_forces,
    "loads": plot_loads,
    "torques": plot_torques,
    "friction": plot_friction,
    "stability": plot_stability,
}


def save_overview(
    res: SimResult, out_dir: str | Path, dpi: int = 110, lost_control_t: float | None = None
) -> list[Path]:
    """Write the overview figures as ``<name>.png`` into ``out_dir``; returns the paths.
    ``lost_control_t`` (s): mark the moment control was lost on every figure."""
    out = Path(out_dir)
    paths = []
    for name, fn in OVERVIEW.items():
        fig = fn(res)
        if lost_control_t is not None:
            mark_lost_control(fig, lost_control_t)
        path = out / f"{name}.png"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths
