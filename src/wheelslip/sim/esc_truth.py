"""ESC figures against ground truth: the true optimal slip at the rear wheels' actual load.

The truth comes from the tire model itself (:func:`wheelslip.tire.optimal_slip`) at the recorded
rear loads (downforce and load transfer included), road friction and slip angle; in traction it is
the paper's driving slip, in braking the magnitude of the braking slip, since the ESC works with
one positive estimate and reverses the sign in braking.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..rules import ESC_BAND
from ..tire import optimal_slip
from .result import SimResult
from .series import REAR, paper_kappa, segments

END_WINDOW = 0.5  #: end part of an event over which the estimate is judged (s)
SETTLED_EVENT = 5  #: events before this one count as convergence in esc_event_end_error_max
_GRID = 48  #: load grid points for interpolating the truth


def _mean(per_wheel: list[np.ndarray]) -> np.ndarray:
    """The per-sample mean of one series per wheel (for two wheels exactly ``0.5 (a + b)``)."""
    return np.asarray(sum(per_wheel), dtype=float) / len(per_wheel)


def true_optimal_slip(res: SimResult, tire, braking: np.ndarray,
                      wheels: tuple[str, ...] = REAR) -> np.ndarray:
    """Optimal slip magnitude (paper definitions, fraction) per sample at the mean load and
    friction of ``wheels`` (the rear axle's, or the wheels one motor drives).

    Evaluated on a load grid per (friction, mode) and interpolated: the optimum varies smoothly
    with load, and a grid of 48 loads keeps the cost independent of the run length.
    """
    fz = _mean([res[f"fz_{w}"] for w in wheels])
    mu = _mean([res[f"mu_{w}"] for w in wheels])
    out = np.full(fz.shape, np.nan)
    ok = fz > 1.0
    if not ok.any():
        return out
    grid = np.linspace(fz[ok].min() * 0.999, fz[ok].max() * 1.001 + 1.0, _GRID)
    for mu_v in np.unique(np.round(mu[ok], 4)):
        for brk in (False, True):
            sel = ok & (np.round(mu, 4) == mu_v) & (braking == brk)
            if not sel.any():
                continue
            k = np.abs(optimal_slip(tire, grid, mu=mu_v, braking=brk).kappa_paper)
            out[sel] = np.interp(fz[sel], grid, k)
    return out


def slip_measurement_bias(res: SimResult, pre: str = "ctrl_",
                          wheels: tuple[str, ...] = REAR) -> np.ndarray | None:
    """Per sample, the slip the controller measured minus the true slip of its wheels (paper's
    signed definitions, fraction; ``pre``: the controller's channels, ``ctrl_<motor>_`` for one
    motor of several); None when the run did not record the controller's slip.

    The ECU computes slip from wheel speeds with one fixed radius and the free front wheels as the
    ground speed, so it reads the rear-axle load's rolling radius and the front tires' rolling-
    resistance slip as slip (+0.16 pp at 59 m/s in traction on the default car)."""
    if f"{pre}kappa_est" not in res:
        return None
    true = _mean([paper_kappa(res, w) for w in wheels])
    return res[f"{pre}kappa_est"] - true


def _magnitude_sign(braking: np.ndarray) -> np.ndarray:
    """+1 in traction, -1 in braking: a signed slip bias as a change of the estimate's magnitude."""
    return np.where(braking, -1.0, 1.0)


def optimum_as_measured(res: SimResult, truth: np.ndarray, braking: np.ndarray) -> np.ndarray:
    """``truth`` (optimal slip magnitude per sample) as the ECU would read it: plus the slip
    bias (:func:`slip_measurement_bias`, moving mean over ``END_WINDOW``), sign-reversed in
    braking; ``truth`` itself when the run did not record the controller's slip."""
    bias = slip_measurement_bias(res)
    if bias is None:
        return truth
    win = max(1, int(round(END_WINDOW / res.dt)))
    smooth = np.convolve(bias, np.full(win, 1.0 / win), mode="same")
    return truth + _magnitude_sign(braking) * smooth


def stack_name(res: SimResult) -> str:
    """The built-in controller the run's controller is (``meta["stack"]``, e.g. ``mpc-esc`` for
    a wheelslip FMU of it), else the recorded controller name."""
    return str(res.meta.get("stack") or res.meta.get("controller", ""))


def estimator_enabled(res: SimResult, pre: str = "ctrl_") -> np.ndarray | None:
    """Samples where the run's optimal-slip estimator adapts: the ESC's own enable flag, or the
    slip controller being active for the sliding-mode estimator; None for fixed references."""
    ctrl = stack_name(res)
    if ctrl.endswith("esc") and f"{pre}esc_enabled" in res:
        return res[f"{pre}esc_enabled"] > 0.5
    if ctrl.endswith("smc") and f"{pre}active" in res:
        return res[f"{pre}active"] > 0.5
    return None


#: The ESC figures a multi-motor car's run reports per motor (suffix ``_<motor>``).
PER_MOTOR_ESC = ("esc_error_final", "esc_event_end_error_max", "esc_events_to_0p25",
                 "esc_time_within_0p25", "kappa_opt_true", "kappa_hat_final",
                 "esc_event_end_errors")


def per_motor_esc_metrics(res: SimResult, cfg: Any, motors: dict[str, list[str]]
                          ) -> dict[str, Any]:
    """:func:`esc_metrics` of each motor's estimator against the optimum at its own wheels'
    load and friction, :data:`PER_MOTOR_ESC` suffixed with its name; the plain names are the
    motor's whose event-end errors are the largest (RMS): the car is as good as its worst
    wheel."""
    own = {name: esc_metrics(res, cfg, f"ctrl_{name}_", tuple(wheels))
           for name, wheels in motors.items()}

    def rms(m: dict[str, Any]) -> float:
        errs = m.get("esc_event_end_errors")
        return float(np.sqrt(np.mean(np.square(errs)))) if errs else -1.0

    worst = max(own.values(), key=rms)  # the first of equals, as motors are ordered
    return {**worst, **{f"{k}_{name}": m[k] for name, m in own.items()
                        for k in PER_MOTOR_ESC if k in m}}


def esc_metrics(res: SimResult, cfg: Any, pre: str = "ctrl_",
                wheels: tuple[str, ...] = REAR) -> dict[str, Any]:
    """The estimator against the truth, judged at the end of each event in which it adapts.

    One estimate serves traction and braking (the paper's symmetric-tire assumption) while the
    true optima differ by the slip definitions, so the estimate is judged where an event has let
    it settle: the mean error over the last ``END_WINDOW`` of every adapting event (a traction or
    braking phase). ``esc_time_within_0p25`` is the end time of the first event from which every
    later event ends within 0.25 % (None if the last does not); ``esc_events_to_0p25`` counts the
    events up to and including it; ``esc_fraction_within_0p25`` is the share of all adapting
    samples within the band. ``kappa_opt_true`` is the truth over the last event's end window.

    The estimate is a slip *as the ECU measures it*, so each event's error is taken against the
    true optimum in those coordinates: the tire's optimum plus the event's measured slip bias
    (:func:`slip_measurement_bias`, mean over the same window; sign-reversed in braking, where the
    estimate is a magnitude). That judges the estimator, not the wheel-speed sensor: an estimate
    with zero error puts the tire at its optimum. ``esc_event_end_errors_raw`` keeps the plain
    difference to the tire's optimum, ``esc_event_slip_bias`` the bias per event;
    ``esc_event_end_error_max`` is the largest error magnitude from the ``SETTLED_EVENT``-th event
    on (None with fewer events). ``esc_event_start_errors`` is the same error over the first
    ``END_WINDOW`` of every event: what the estimate carried over from the previous events.
    """
    on = estimator_enabled(res, pre)
    if on is None:
        return {}
    out: dict[str, Any] = {"esc_active_time_s": float(on.sum() * res.dt)}
    if not on.any():
        return out
    braking = res["torque_request"] < 0
    truth = true_optimal_slip(res, cfg.make_tire(), braking, wheels)
    hat = res[f"{pre}kappa_hat"]
    bias = slip_measurement_bias(res, pre, wheels)
    sign = _magnitude_sign(braking)
    win = max(1, int(round(END_WINDOW / res.dt)))
    def raw_and_bias(w: slice) -> tuple[float, float]:
        """The estimate minus the tire's optimum, and the slip bias, over the samples ``w``."""
        b = 0.0 if bias is None else float(np.mean(sign[w] * bias[w]))
        return float(np.mean(hat[w]) - np.nanmean(truth[w])), b

    ends, errs, raws, biases, starts = [], [], [], [], []
    for a, b in segments(on):
        ends.append(float(res.t[b - 1]))
        raw, b_end = raw_and_bias(slice(max(a, b - win), b))
        raws.append(raw)
        biases.append(b_end)
        errs.append(raw - b_end)
        raw, b_start = raw_and_bias(slice(a, min(b, a + win)))
        starts.append(raw - b_start)
    within = np.abs(np.array(errs)) <= ESC_BAND
    last_w = slice(max(segments(on)[-1][0], segments(on)[-1][1] - win), segments(on)[-1][1])
    idx = np.flatnonzero(on)
    out["kappa_opt_true"] = float(np.nanmean(truth[last_w]))
    out["kappa_hat_final"] = float(hat[idx[-1]])
    out["kappa_hat_start"] = float(hat[0])
    out["esc_error_final"] = errs[-1]
    out["esc_event_end_errors"] = [round(e, 6) for e in errs]
    out["esc_event_end_errors_raw"] = [round(e, 6) for e in raws]
    out["esc_event_slip_bias"] = [round(e, 6) for e in biases]
    out["esc_event_start_errors"] = [round(e, 6) for e in starts]
    late = np.abs(np.array(errs[SETTLED_EVENT - 1:]))
    out["esc_event_end_error_max"] = float(late.max()) if late.size else None
    out["esc_fraction_within_0p25"] = float(np.mean(np.abs(hat[idx] - truth[idx]) <= ESC_BAND))
    if within[-1]:
        first = int(np.flatnonzero(~within)[-1] + 1) if (~within).any() else 0
        out["esc_time_within_0p25"] = ends[first]
        out["esc_events_to_0p25"] = first + 1
    else:
        out["esc_time_within_0p25"] = None
        out["esc_events_to_0p25"] = None
    return out
