"""Figures of merit of one run, computed from a SimResult (slips as fractions, SI units).

Slip-control figures are computed on the driven (rear) wheels while the slip controller is
active; the slip is the paper's signed definition (driving slip in traction, braking slip when the
wheel is slower than the road) so it compares directly with ``kappa_ref``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .control_loss import loss_of_control_metrics
from .esc_truth import esc_metrics, per_motor_esc_metrics
from .result import SimResult
from .series import REAR, paper_kappa, segments

__all__ = ["REAR", "paper_kappa", "segments", "compute_metrics", "summary_line"]
#: Band around the reference used for the settling time (fraction of slip).
SETTLE_BAND = 0.005
#: Window after an event in which an overshoot is looked for (s).
OVERSHOOT_WINDOW = 1.0


def _integral(y: np.ndarray, dt: float) -> float:
    return float(np.sum(y[:-1]) * dt) if y.size > 1 else 0.0


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def basic_metrics(res: SimResult) -> dict[str, Any]:
    """Speeds, distance, peak slips and accelerations, energy flows; every scenario has these."""
    dt = res.dt
    vx = res["vx"]
    out: dict[str, Any] = {
        "duration_s": float(res.t[-1]),
        "distance_m": float(res["x"][-1] - res["x"][0]),
        "v_start_mps": float(vx[0]),
        "v_end_mps": float(vx[-1]),
        "v_max_mps": float(vx.max()),
        "ax_max_mps2": float(res["ax"].max()),
        "ax_min_mps2": float(res["ax"].min()),
        "ay_abs_max_mps2": float(np.abs(res["ay"]).max()),
    }
    moving = vx > 1.0
    for w in ("FL", "FR", "RL", "RR"):
        k = res[f"kappa_{w}"]
        out[f"kappa_max_{w}"] = float(k[moving].max()) if moving.any() else 0.0
        out[f"kappa_min_{w}"] = float(k[moving].min()) if moving.any() else 0.0
    rear = np.column_stack([res[f"kappa_{w}"] for w in REAR])
    out["time_rear_spinning_s"] = float(np.sum(np.any(rear > 0.2, axis=1) & moving) * dt)
    out["time_wheel_locked_s"] = float(
        np.sum(np.any(res.wheels("kappa") < -0.5, axis=1) & moving) * dt
    )
    p = res["power_motor"]
    out["drive_energy_J"] = _integral(np.maximum(p, 0.0), dt)
    out["regen_energy_J"] = _integral(np.maximum(-p, 0.0), dt)
    out["slip_energy_J"] = _integral(np.abs(res.wheels("power_slip")).sum(axis=1), dt)
    brake = (res["torque_request"] < 0) | (res["brake_pedal"] > 0)
    if brake.any():
        out["braking_distance_m"] = float(np.sum(vx[brake]) * dt)
        out["braking_speed_lost_mps"] = float(sum(vx[a] - vx[b - 1] for a, b in segments(brake)))
    stop = np.flatnonzero(vx < 0.05)
    if stop.size and vx[0] > 1.0:
        out["time_to_stop_s"] = float(res.t[stop[0]])
    return out


def acceleration_times(res: SimResult, v_from: float = 20.0, v_to: float = 60.0) -> list[float]:
    """Durations (s) of every climb from ``v_from`` to ``v_to`` (m/s) of the logged speed
    (``vx_est``, what the dashboard and the data logger show; the true ``vx`` if absent)."""
    vx, t = (res["vx_est"] if "vx_est" in res else res["vx"]), res.t
    times, start = [], None
    for i in range(1, vx.size):
        if vx[i - 1] <= v_from < vx[i]:
            start = t[i - 1]
        elif start is not None and vx[i - 1] < v_to <= vx[i]:
            times.append(float(t[i] - start))
            start = None
        elif start is not None and vx[i] < v_from:
            start = None
    return times


def settling_band(res: SimResult, pre: str = "ctrl_", ref: np.ndarray | None = None
                  ) -> np.ndarray:
    """Per sample, the tracking error (fraction of slip) within which the loop counts as settled.

    ``SETTLE_BAND`` around the reference; while an extremum-seeking estimator perturbs the
    reference, widened by the perturbation's amplitude (read from the run: the largest gap
    between the reference and the estimate with the reference's sign). The perturbation is an
    excitation the loop is meant to follow, not a transient: a loop that follows a 1.5 Hz dither
    with some lag has settled all the same.
    """
    band = np.full(res.t.shape, SETTLE_BAND)
    if f"{pre}esc_enabled" in res and f"{pre}kappa_hat" in res:
        on = res[f"{pre}esc_enabled"] > 0.5
        if on.any():
            ref = res["kappa_ref"] if ref is None else ref
            amp = float(np.max(np.abs(ref[on] - np.sign(ref[on]) * res[f"{pre}kappa_hat"][on])))
            band[on] += amp
    return band


def slip_control_metrics(res: SimResult, motor: str | None = None,
                         wheels: tuple[str, ...] = REAR) -> dict[str, Any]:
    """Tracking error, overshoots, settling, torque-rate RMS while the slip controller is
    active: of the rear wheels' controller, or of a multi-motor car's ``motor`` driving
    ``wheels`` (its channels ``ctrl_<motor>_active``, ``..._kappa_ref``, ``motor_torque_<motor>``
    and its estimate ``ctrl_<motor>_kappa_hat``)."""
    pre = "ctrl_" if motor is None else f"ctrl_{motor}_"
    active = res[f"{pre}active"] > 0.5
    out: dict[str, Any] = {"active_time_s": float(active.sum() * res.dt)}
    if not active.any():
        return out
    ref = res["kappa_ref" if motor is None else f"{pre}kappa_ref"]
    kap = np.column_stack([paper_kappa(res, w) for w in wheels])
    err = kap - ref[:, None]
    out["slip_rms_error"] = float(np.sqrt(np.mean(err[active] ** 2)))
    sign = np.sign(ref)  # overshoot means more slip than asked for, in the direction of the ref
    excess = err * sign[:, None]
    win = int(round(OVERSHOOT_WINDOW / res.dt))
    segs = segments(active)
    onsets = [a for a, _ in segs]
    a0 = onsets[0]
    mu = res["mu_RL"]
    changes = np.flatnonzero(np.abs(np.diff(mu)) > 1e-6) + 1
    # every activation (a launch, a direction flip, the return after a hand-back or a hold):
    # the largest excess over the reference within OVERSHOOT_WINDOW of it, over its own active
    # stretch and before the next friction change (whose response is overshoot_mu_change_pp)
    per_onset = []
    for a, b in segs:
        later = changes[changes > a]
        end = min(a + win, b, int(later[0]) if later.size else b)
        per_onset.append(float(max(0.0, excess[a:end].max()) * 100.0))
    out["overshoot_onsets_pp"] = [round(x, 4) for x in per_onset]
    out["overshoot_onset_pp"] = max(per_onset)
    # the paper's figure: the first activation, over the whole window whoever has the torque
    out["overshoot_first_onset_pp"] = float(max(0.0, excess[a0 : a0 + win].max()) * 100.0)
    out["slip_peak_pp"] = float(max(0.0, excess[active].max()) * 100.0)
    settle = None
    seg_end = segments(active)[0][1]
    band = settling_band(res, pre, ref)[a0:seg_end]
    inside = np.all(np.abs(err[a0:seg_end]) <= band[:, None], axis=1)
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] + 1 < inside.size:
        settle = float((outside[-1] + 1) * res.dt)
    out["settling_time_s"] = settle
    events = [int(c) for c in changes if active[c]]
    # group ramps into single events
    firsts = [e for i, e in enumerate(events) if i == 0 or e - events[i - 1] > 1]
    if firsts:
        out["overshoot_mu_change_pp"] = float(
            max(max(0.0, excess[e : e + win].max()) for e in firsts) * 100.0
        )
    cmd = res["motor_torque_cmd" if motor is None else f"{pre}torque_cmd"]
    rate = np.diff(cmd) / res.dt
    act_pairs = active[1:] & active[:-1]
    out["torque_rate_rms_Nmps"] = (
        float(np.sqrt(np.mean(rate[act_pairs] ** 2))) if act_pairs.any() else 0.0
    )
    return out


#: The figures a multi-motor car's run reports per motor (suffix ``_<motor>``), the largest as
#: the car's own.
PER_MOTOR = ("slip_rms_error", "overshoot_onset_pp", "slip_peak_pp", "overshoot_mu_change_pp",
             "settling_time_s", "torque_rate_rms_Nmps", "active_time_s")


def per_motor_metrics(res: SimResult, motors: dict[str, list[str]]) -> dict[str, Any]:
    """:func:`slip_control_metrics` of each motor (``motors``: name -> the wheels it drives),
    suffixed with its name, and the largest over the motors under the plain names (the car is
    as good as its worst wheel)."""
    out: dict[str, Any] = {}
    for name, wheels in motors.items():
        m = slip_control_metrics(res, name, tuple(wheels))
        for k in PER_MOTOR:
            if m.get(k) is not None:
                out[f"{k}_{name}"] = m[k]
                out[k] = max(out.get(k, m[k]), m[k])
    return out


def compute_metrics(res: SimResult, cfg: Any = None) -> dict[str, Any]:
    """All metrics that apply to this run (slip-control and ESC figures when present)."""
    out = basic_metrics(res)
    acc = acceleration_times(res)
    if acc:
        out["accel_time_20_60_s"] = acc
        out["accel_time_20_60_mean_s"] = float(np.mean(acc))
    motors = res.meta.get("motors")
    if motors:  # one slip controller per motor: each one's figures, the worst as the car's
        out.update(per_motor_metrics(res, motors))
        if cfg is not None:
            out.update(per_motor_esc_metrics(res, cfg, motors))
    else:
        out.update(slip_control_metrics(res))
        if cfg is not None and "ctrl_kappa_hat" in res:  # an optimal-slip estimator ran
            out.update(esc_metrics(res, cfg))
    out.update(loss_of_control_metrics(res, cfg))
    return {k: (_finite(v) if isinstance(v, float) else v) for k, v in out.items()}


def summary_line(res: SimResult, m: dict[str, Any]) -> str:
    """One line for the terminal; it starts with a warning when control was lost."""
    parts = []
    if m.get("lost_control"):
        spin = ", then spins" if m.get("spin") and m["lost_control_cause"] != "spin" else ""
        parts.append(f"LOST CONTROL ({m['lost_control_cause']} at {m['lost_control_t']:.2f} s"
                     f"{spin}):")
    parts += [
        f"{res.meta.get('scenario')} [{res.meta.get('controller')}] {m['duration_s']:.1f} s:",
        f"v {m['v_start_mps']:.1f} -> {m['v_end_mps']:.1f} m/s,",
        f"{m['distance_m']:.0f} m,",
        f"rear slip {100 * m['kappa_min_RL']:.1f}..{100 * m['kappa_max_RL']:.1f} %,",
        f"slip loss {m['slip_energy_J'] / 1e3:.1f} kJ",
    ]
    if "slip_rms_error" in m:
        parts.append(f", slip RMS error {100 * m['slip_rms_error']:.2f} pp")
    if m.get("kappa_hat_final") is not None:
        parts.append(f", kappa_hat {100 * m['kappa_hat_final']:.2f} % "
                     f"(true {100 * m['kappa_opt_true']:.2f} %)")
    return " ".join(parts)
