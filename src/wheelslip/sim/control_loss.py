"""Loss of control, from the simulated truth: spins, wheels spun up or locked, a stuck estimate.

* ``spin``: the body's sideslip ``|atan2(v_y, v_x)|`` exceeded ``SPIN_SIDESLIP`` (the car heads
  away from its path) at a speed above ``MIN_SPEED``, or the car ended up travelling backwards.
* ``lost_control``: ``spin``, or a driven wheel (the rear ones; on a car with more than one
  motor every wheel a motor drives) beyond ``+-SLIP_LIMIT`` of slip (spun up or locked)
  for longer than ``SLIP_TIME`` above ``MIN_SPEED``; below it (a launch) when it also slips
  faster than ``SPIN_SLIP_SPEED`` (a spinning axle at walking pace, not the few cm/s of slip a
  launch needs).
* ``yaw_rate_error_max``: the largest ``|r - r_ref|`` above ``MIN_SPEED``, where ``r_ref`` is the
  steady-state yaw rate the steering and speed ask for
  (:func:`wheelslip.control.stability.yaw_rate_reference`, the car's wheelbase and the stability
  layer's understeer gradient) within what the road's friction allows (``mu g / v_x``).
* ``kappa_hat_at_bound_s``: time the optimal-slip estimate spent at an end of its search range.
* ``lost_control_t``: when control was first lost (s), None if never; ``lost_control_cause``:
  what happened first.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.stability import yaw_rate_reference
from ..slip import iso_to_driving
from ..vehicle.layout import WHEELS
from .esc_truth import stack_name
from .result import SimResult
from .series import REAR, paper_kappa, segments

SPIN_SIDESLIP = math.radians(15.0)  #: body sideslip beyond which the car has spun (rad)
SLIP_LIMIT = 0.5  #: rear slip magnitude of a spun-up or locked wheel (-)
SLIP_TIME = 0.2  #: how long it must last to count (s)
MIN_SPEED = 5.0  #: below this speed none of these are judged (m/s), but a spun wheel:
SPIN_SLIP_SPEED = 1.0  #: below MIN_SPEED a wheel is spun up when it also slips this fast (m/s)
LAUNCH_SPEED = 0.2  #: and the car moves at least this fast (m/s)
_G = 9.81


def _first_run(mask: np.ndarray, n: int) -> int | None:
    """Index at which ``mask`` has first been true for ``n`` samples in a row."""
    for a, b in segments(mask):
        if b - a >= n:
            return int(a + n - 1)
    return None


def driven_wheels(res: SimResult) -> tuple[str, ...]:
    """The wheels a motor drives: the rear ones, or on a car with more than one motor every
    wheel of ``meta["motors"]``, in the order FL, FR, RL, RR."""
    motors = res.meta.get("motors")
    if not motors:
        return REAR
    used = {w for ws in motors.values() for w in ws}
    return tuple(w for w in WHEELS if w in used)


def loss_of_control_metrics(res: SimResult, cfg: Any = None) -> dict[str, Any]:
    """The metrics of the module docstring (``cfg``: the run's Config, for the yaw reference and
    the estimator's range; without it the yaw-rate error and the bound time are left out)."""
    vx, vy = res["vx"], res["vy"]
    moving = np.hypot(vx, vy) > MIN_SPEED
    beta = np.arctan2(vy, vx)
    spun = moving & (np.abs(beta) > SPIN_SIDESLIP)
    backwards = vx < -1.0
    n_slip = max(1, int(round(SLIP_TIME / res.dt)))
    driven = driven_wheels(res)
    rear = np.column_stack([paper_kappa(res, w) for w in driven])
    # below MIN_SPEED (a launch) a spun wheel is one that also slips faster than SPIN_SLIP_SPEED
    slip_speed = np.column_stack([res[f"omega_{w}"] * res[f"re_{w}"] - vx for w in driven])
    spun_slow = (np.abs(rear) > SLIP_LIMIT) & (np.abs(slip_speed) > SPIN_SLIP_SPEED)
    slipping = np.any(np.abs(rear) > SLIP_LIMIT, axis=1) & moving
    slipping |= np.any(spun_slow, axis=1) & (np.abs(vx) > LAUNCH_SPEED)
    firsts = [(float(res.t[i]), cause) for i, cause in (
        (_first_run(spun, 1), "spin"), (_first_run(backwards, 1), "travelling backwards"),
        (_first_run(slipping, n_slip),
         "rear wheel spun up or locked" if driven == REAR else "driven wheel spun up or locked"),
    ) if i is not None]
    first = min(firsts) if firsts else (None, None)
    out: dict[str, Any] = {
        "spin": bool(spun.any() or backwards.any()),
        "lost_control": bool(firsts),
        "lost_control_t": first[0],
        "lost_control_cause": first[1],
        "sideslip_max_deg": float(np.degrees(np.abs(beta[moving]).max())) if moving.any() else 0.0,
    }
    if cfg is None:
        return out
    body = cfg.vehicle.body
    k_us = cfg.controller.stability.understeer_gradient
    # the stack's scalar formula (the one source, translated to C) broadcasts over arrays
    r_ref = yaw_rate_reference(vx, res["steering"], body.wheelbase, k_us)  # type: ignore[arg-type]
    mu = 0.25 * sum(res[f"mu_{w}"] for w in ("FL", "FR", "RL", "RR"))
    r_max = mu * _G / np.maximum(np.abs(vx), MIN_SPEED)
    err = np.abs(res["yaw_rate"] - np.clip(r_ref, -r_max, r_max))
    out["yaw_rate_error_max"] = float(err[moving].max()) if moving.any() else 0.0
    if "ctrl_kappa_hat" in res:
        ctrl = stack_name(res)
        est = cfg.controller.esc if ctrl.endswith("esc") else (
            cfg.controller.smc if ctrl.endswith("smc") else None)
        if est is not None:
            hat = res["ctrl_kappa_hat"]
            lo, hi = est.kappa_min, est.kappa_max
            if getattr(est, "symmetric_slip", False):  # ISO range, shown as the driving slip
                drive = res["kappa_ref"] >= 0.0
                lo = np.where(drive, iso_to_driving(lo), lo)
                hi = np.where(drive, iso_to_driving(hi), hi)
            at = (hat <= lo + 1e-9) | (hat >= hi - 1e-9)
            out["kappa_hat_at_bound_s"] = float(at.sum() * res.dt)
    return out
