"""One function per figure; each takes a SimResult and returns a matplotlib Figure (on the Agg
canvas, :func:`wheelslip.canvas.new_figure`: no pyplot, nothing to close).

Slips are shown in percent (user-facing); everything else in SI units. A series longer than
:data:`MAX_POINTS` is drawn from its envelope (:func:`thin`).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .canvas import DPI, new_figure, run_parallel, tight_layout
from .sim.result import SimResult

if TYPE_CHECKING:  # (matplotlib is imported where a figure is drawn: canvas.new_figure)
    from matplotlib.figure import Figure

WHEELS = ("FL", "FR", "RL", "RR")
#: One colour per wheel; left wheels wide and translucent, right wheels thin and dashed on top,
#: so a left wheel stays visible where both sides coincide (a straight run).
_STYLE = {
    "FL": dict(color="C0", ls="-", lw=2.6, alpha=0.45),
    "FR": dict(color="C1", ls="--", lw=1.1),
    "RL": dict(color="C2", ls="-", lw=2.6, alpha=0.45),
    "RR": dict(color="C3", ls="--", lw=1.1),
}
#: Slip axes end here (%); beyond it a marker and a note say how far the wheel went.
SLIP_CLIP = 100.0


#: Samples of a line beyond which it is drawn from its envelope: about two per pixel column of a
#: 10-inch figure at 110 dpi, so the eye sees the same line.
MAX_POINTS = 4000


def thin(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, ...]:
    """The samples of ``y(t)`` a line of a figure shows: all of them up to ``max_points``;
    beyond, the first, smallest, largest and last sample of each of ``max_points / 4`` equal
    spans (and every sample of the short remainder), in time order: every peak stays drawn, a
    gap (NaN) of more than a span stays a gap."""
    n = y.size
    k = 4 * n // max_points  # samples per span
    if n <= max_points or k < 5:
        return t, y
    m = n // k
    spans = y[: m * k].reshape(m, k)
    nan = np.isnan(spans)
    start = np.arange(m) * k
    idx = np.concatenate([
        start, start + k - 1,
        start + np.argmin(np.where(nan, np.inf, spans), axis=1),
        start + np.argmax(np.where(nan, -np.inf, spans), axis=1),
        np.arange(m * k, n),
    ])
    idx = np.unique(idx)
    return t[idx], y[idx]


def _line(ax, t: np.ndarray, y: np.ndarray, *fmt: str, **style) -> None:
    """``ax.plot(t, y, *fmt, **style)`` of the samples the eye can see (:func:`thin`)."""
    ax.plot(*thin(t, np.asarray(y, dtype=float)), *fmt, **style)


def _legend(ax) -> None:
    """Legend to the right of the axes, never over the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False,
              borderaxespad=0.0)


def _wheel_lines(ax, res: SimResult, prefix: str, scale: float = 1.0, wheels=WHEELS,
                 label: str = "") -> None:
    for w in wheels:
        name = f"{prefix}_{w}"
        if name in res:
            _line(ax, res.t, res[name] * scale, label=f"{label}{w}", **_STYLE[w])
    _legend(ax)
    ax.grid(True, alpha=0.3)


def _clip_slips(ax, res: SimResult, wheels, limit: float = SLIP_CLIP) -> None:
    """Limit the slip axis to +-``limit`` %; mark every sample beyond it with a triangle at the
    edge and note each wheel's extreme in the legend."""
    lo, hi = ax.get_ylim()
    if lo >= -limit and hi <= limit:
        return
    ax.set_ylim(max(lo, -limit * 1.05), min(hi, limit * 1.05))
    for w in wheels:
        if f"kappa_{w}" not in res:
            continue
        y = 100.0 * res[f"kappa_{w}"]
        for sign, marker in ((1, "^"), (-1, "v")):
            out = sign * y > limit
            if out.any():
                step = max(1, int(out.sum() // 40))
                t_out = res.t[out][::step]
                peak = float(np.max(sign * y[out])) * sign
                left = w.endswith("L")  # hollow and larger, so the right wheel's shows inside
                ax.plot(t_out, np.full(t_out.shape, sign * limit), marker, ls="none",
                        ms=9 if left else 4, mfc="none" if left else _STYLE[w]["color"],
                        color=_STYLE[w]["color"], clip_on=False,
                        label=f"{w} off scale (to {peak:+.0f} %)")
    _legend(ax)


def friction_steps(res: SimResult, tol: float = 0.02, gap_s: float = 0.1) -> list[tuple]:
    """Changes of the road friction (mean of the four wheels) larger than ``tol``:
    ``[(t_start s, mu before, mu after)]``; changes closer than ``gap_s`` are one step."""
    mus = [res[f"mu_{w}"] for w in WHEELS if f"mu_{w}" in res]
    if not mus or len(res.t) < 2:
        return []
    mu = np.mean(mus, axis=0)
    idx = np.flatnonzero(np.abs(np.diff(mu)) > 1e-4)
    steps, gap = [], max(1, int(round(gap_s / res.dt)))
    start = None
    for k, i in enumerate(idx):
        start = i if start is None else start
        if k + 1 == len(idx) or idx[k + 1] - i > gap:
            before, after = float(mu[start]), float(mu[i + 1])
            if abs(after - before) > tol:
                steps.append((float(res.t[start + 1]), before, after))
            start = None
    return steps


def mark_friction_steps(fig: Figure, res: SimResult) -> None:
    """A grey dotted line at each friction step on every panel, labelled on the first."""
    for t, before, after in friction_steps(res):
        for i, ax in enumerate(fig.axes):
            ax.axvline(t, color="0.35", lw=1.0, ls=":")
            if i == 0:
                ax.annotate(f"mu {before:.2g} -> {after:.2g}", (t, 0.0),
                            xycoords=("data", "axes fraction"), xytext=(3, 4),
                            textcoords="offset points", color="0.25", fontsize=8)


def _figure(rows: int, title: str, res: SimResult) -> tuple[Figure, np.ndarray]:
    fig = new_figure((10, 2.6 * rows + 0.6))
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)
    scen = res.meta.get("scenario", "")
    ctrl = res.meta.get("controller", "")
    fig.suptitle(f"{title}: {scen} ({ctrl})")
    axes[-1, 0].set_xlabel("time (s)")
    return fig, axes[:, 0]


def plot_speeds(res: SimResult) -> Figure:
    """Vehicle speed (true and estimated) and wheel circumferential speeds."""
    fig, (a1, a2) = _figure(2, "Speeds", res)
    _line(a1, res.t, res["vx"], "k-", lw=1.2, label="vx (true)")
    if "vx_est" in res:
        _line(a1, res.t, res["vx_est"], "C3:", lw=1.0, label="vx estimated (ECU)")
    a1.set_ylabel("speed (m/s)")
    _legend(a1)
    a1.grid(True, alpha=0.3)
    _wheel_lines(a2, res, "omega")
    a2.set_ylabel("wheel speed (rad/s)")
    tight_layout(fig)
    return fig


def plot_slips(res: SimResult, tire=None) -> Figure:
    """Longitudinal slip of every wheel (%, clipped at +-100 % with markers), the controller's
    reference where there is one, and, with ``tire``, the optimal-slip estimate against the true
    optimum at the recorded rear loads."""
    return _plot_slips(res, esc_lines(res, tire))


def esc_lines(res: SimResult, tire) -> tuple[np.ndarray, np.ndarray] | None:
    """The optimum lines of :func:`plot_slips`' estimate panel (fractions): the true optimal
    slip at the recorded rear loads and that optimum as the ECU measures it; None without
    ``tire``, without an ESC estimate or on a multi-motor car (its own slip figure)."""
    if (tire is None or "ctrl_kappa_hat" not in res or res.meta.get("motors")
            or not str(res.meta.get("controller", "")).endswith("esc")):
        return None
    from .sim.esc_truth import optimum_as_measured, true_optimal_slip

    braking = res["torque_request"] < 0
    truth = true_optimal_slip(res, tire, braking)
    return truth, optimum_as_measured(res, truth, braking)


def _plot_slips(res: SimResult, lines: tuple[np.ndarray, np.ndarray] | None) -> Figure:
    """:func:`plot_slips` with its optimum lines (:func:`esc_lines`) computed."""
    motors = res.meta.get("motors")
    if motors:
        return _plot_motor_slips(res, motors)
    fig, axes = _figure(2 if lines is None else 3, "Slip", res)
    a1, a2 = axes[0], axes[1]
    _wheel_lines(a1, res, "kappa", 100.0, wheels=("RL", "RR"))
    if "kappa_ref" in res and np.any(res["ctrl_active"] > 0.5):
        ref = np.where(res["ctrl_active"] > 0.5, res["kappa_ref"], np.nan) * 100.0
        _line(a1, res.t, ref, "k:", lw=1.2, label="reference")
        _legend(a1)
    a1.set_ylabel("rear slip (%)")
    _wheel_lines(a2, res, "kappa", 100.0, wheels=("FL", "FR"))
    a2.set_ylabel("front slip (%)")
    _clip_slips(a1, res, ("RL", "RR"))
    _clip_slips(a2, res, ("FL", "FR"))
    if lines is not None:
        a3 = axes[2]
        truth, measured = lines
        _line(a3, res.t, 100 * truth, "k-", lw=1.0, label="true optimum (rear load)")
        _line(a3, res.t, 100 * measured, "k:", lw=1.0, label="true optimum in the ECU's slip")
        _line(a3, res.t, 100 * res["ctrl_kappa_hat"], "C4-", lw=1.6, label="estimate kappa_hat")
        a3.set_ylabel("optimal slip (%)")
        a3.grid(True, alpha=0.3)
        _legend(a3)
    tight_layout(fig)
    return fig


def _plot_motor_slips(res: SimResult, motors: dict[str, list[str]]) -> Figure:
    """A multi-motor car's slips: per axle its wheels' slips and each motor's reference while
    its controller is active; below, each motor's optimal-slip estimate (%)."""
    estimate = any(f"ctrl_{m}_kappa_hat" in res for m in motors)
    fig, axes = _figure(3 if estimate else 2, "Slip", res)
    for ax, axle, wheels in ((axes[0], "rear", ("RL", "RR")), (axes[1], "front", ("FL", "FR"))):
        _wheel_lines(ax, res, "kappa", 100.0, wheels=wheels)
        for j, (m, ws) in enumerate(motors.items()):
            if set(ws) <= set(wheels) and f"ctrl_{m}_kappa_ref" in res:
                on = res[f"ctrl_{m}_active"] > 0.5
                if on.any():
                    _line(ax, res.t, np.where(on, res[f"ctrl_{m}_kappa_ref"], np.nan) * 100.0,
                          ":", color="k" if j % 2 == 0 else "0.45", lw=1.2,
                          label=f"reference {m}")
        ax.set_ylabel(f"{axle} slip (%)")
        _clip_slips(ax, res, wheels)
        _legend(ax)
    if estimate:
        a3 = axes[2]
        for j, m in enumerate(motors):
            if f"ctrl_{m}_kappa_hat" in res:
                _line(a3, res.t, 100 * res[f"ctrl_{m}_kappa_hat"], "-", color=f"C{j + 4}",
                      lw=1.4, label=f"estimate {m}")
        a3.set_ylabel("optimal slip (%)")
        a3.grid(True, alpha=0.3)
        _legend(a3)
    tight_layout(fig)
    return fig


def _per_wheel(res: SimResult, title: str, panels: tuple[tuple[str, str], ...]) -> Figure:
    """One panel per ``(channel prefix, y label)``, a line per wheel."""
    fig, axes = _figure(len(panels), title, res)
    for ax, (prefix, label) in zip(axes, panels, strict=True):
        _wheel_lines(ax, res, prefix)
        ax.set_ylabel(label)
    tight_layout(fig)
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
    motors = res.meta.get("motors")
    if motors:  # each motor's actual torque and its controller's command
        _line(a1, res.t, res["torque_request"], color="0.55", lw=1.2,
              label="driver request (motor 0 scale)")
        for j, m in enumerate(motors):
            _line(a1, res.t, res[f"motor_torque_{m}"], color=f"C{j}", lw=2.4, alpha=0.45,
                  label=f"{m} actual")
            if f"ctrl_{m}_torque_cmd" in res:
                _line(a1, res.t, res[f"ctrl_{m}_torque_cmd"], color=f"C{j}", ls="--", lw=0.9,
                      label=f"{m} command")
    else:
        for name, style, label in (  # the thin dashed command on top of the wide actual torque
            ("torque_request", dict(color="0.55", lw=1.2), "driver request"),
            ("motor_torque", dict(color="k", lw=2.6, alpha=0.45), "motor (actual)"),
            ("motor_torque_cmd", dict(color="C3", ls="--", lw=1.0), "command"),
        ):
            if name in res:
                _line(a1, res.t, res[name], label=label, **style)
    a1.set_ylabel("motor torque (N m)")
    _legend(a1)
    a1.grid(True, alpha=0.3)
    if "lsd_torque" in res:
        _line(a2, res.t, res["lsd_torque"], "k-", lw=1.0, label="LSD clutch")
    _wheel_lines(a2, res, "brake_torque", label="brake ")
    a2.set_ylabel("LSD clutch and\nbrake torques (N m)")
    tight_layout(fig)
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
    # a multi-motor car: the rear motors' layers (they hold the front motors too)
    rear = [m for m, ws in (res.meta.get("motors") or {}).items() if set(ws) <= {"RL", "RR"}]
    pre = f"ctrl_{rear[0]}_" if rear else "ctrl_"
    _line(a1, res.t, res["yaw_rate"], "k-", lw=1.0, label="yaw rate (true)")
    if f"{pre}yaw_rate_error" in res:
        _line(a1, res.t, res[f"{pre}yaw_rate_error"], "C3-", lw=1.0, label="oversteer yaw error")
    a1.set_ylabel("yaw rate (rad/s)")
    _line(a2, res.t, np.degrees(np.arctan2(res["vy"], res["vx"])), "k-", lw=1.0,
            label="body sideslip (true)")
    if f"{pre}beta_est" in res:
        _line(a2, res.t, np.degrees(res[f"{pre}beta_est"]), "C0--", lw=1.0,
              label="estimate (ECU)")
    a2.set_ylabel("sideslip (deg)")
    for j, m in enumerate(rear or [""]):
        name = f"ctrl_{m}_stability_scale" if m else "ctrl_stability_scale"
        if name in res:
            _line(a3, res.t, res[name], "-", color=f"C{j + 2}", lw=1.2,
                  label=f"torque cap {m}".strip())
    a3.set_ylim(-0.05, 1.1)
    a3.set_ylabel("torque cap (-)")
    for ax in (a1, a2, a3):
        _legend(ax)
        ax.grid(True, alpha=0.3)
    tight_layout(fig)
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
    res: SimResult, out_dir: str | Path, dpi: int = DPI, lost_control_t: float | None = None,
    tire=None,
) -> list[Path]:
    """Write the overview figures as ``<name>.png`` into ``out_dir``; returns the paths.
    Friction steps are marked on every figure; ``lost_control_t`` (s): mark the moment control
    was lost too; ``tire``: add the optimal-slip estimate against the truth to ``slips.png``.
    The figures are drawn on all cores (:func:`wheelslip.canvas.run_parallel`)."""
    return run_parallel(overview_jobs(res, out_dir, dpi, lost_control_t, tire))


def overview_jobs(
    res: SimResult, out_dir: str | Path, dpi: int = DPI, lost_control_t: float | None = None,
    tire=None,
) -> list[partial]:
    """The figures of :func:`save_overview` as jobs for :func:`wheelslip.canvas.run_parallel`
    (each draws one and returns its path), to run beside other work. What the tire gives
    (:func:`esc_lines`) is computed here: the jobs pickle and need neither the tire nor numba
    (a :class:`wheelslip.canvas.Painter` can run them)."""
    out = Path(out_dir)
    lines = esc_lines(res, tire)
    return [partial(_save_one, name, res, out / f"{name}.png", dpi, lost_control_t, lines)
            for name in OVERVIEW]


def _save_one(name: str, res: SimResult, path: Path, dpi: int, lost_control_t: float | None,
              lines: tuple[np.ndarray, np.ndarray] | None) -> Path:
    """Draw overview figure ``name`` with its marks (``lines``: :func:`esc_lines`, for the
    slips) and write it to ``path``."""
    fn = OVERVIEW[name]
    fig = _plot_slips(res, lines) if fn is plot_slips else fn(res)
    mark_friction_steps(fig, res)
    if lost_control_t is not None:
        mark_lost_control(fig, lost_control_t)
    fig.savefig(path, dpi=dpi)
    return path
