"""The ECU's inputs from recorded channels: one :class:`~wheelslip.signals.Measurement` per
controller sample, built exactly as the simulator hands them to the controller."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..signals import Measurement

#: The channels a controller reads (SI units): wheel speeds (rad/s), accelerations (m/s^2),
#: yaw rate (rad/s), driver's torque request (N m), brake pedal (-), steering (rad).
ECU_INPUTS = (
    "meas_omega_FL", "meas_omega_FR", "meas_omega_RL", "meas_omega_RR",
    "meas_ax", "meas_ay", "meas_yaw_rate", "torque_request", "brake_pedal", "steering",
)
#: The channels of sensors a car may lack (m/s): read where recorded, NaN (no reading) else.
OPTIONAL_ECU_INPUTS = ("meas_ground_speed",)


def measurements_from(
    t: np.ndarray, ch: Mapping[str, np.ndarray], wheel_radius: float
) -> list[Measurement]:
    """One Measurement per sample of ``t`` (s) from the :data:`ECU_INPUTS` channels ``ch``.

    ``vx_est`` is the sensors' front-wheel speed ``wheel_radius * 0.5 * (omega_FL + omega_FR)``
    (m/s; ``wheel_radius`` in m), not a recorded ``vx_est`` channel (that is the controller's own
    estimate). NaNs are passed on: the controller's bad-input path handles them. The
    :data:`OPTIONAL_ECU_INPUTS` are read where ``ch`` has them.
    """
    w = np.stack([np.asarray(ch[f"meas_omega_{p}"], float) for p in ("FL", "FR", "RL", "RR")],
                 axis=1)
    vx_front = [wheel_radius * 0.5 * (float(a) + float(b))
                for a, b in zip(w[:, 0], w[:, 1], strict=True)]
    ax, ay, r = (np.asarray(ch[n], float) for n in ("meas_ax", "meas_ay", "meas_yaw_rate"))
    req, brake, steer = (np.asarray(ch[n], float) for n in ("torque_request", "brake_pedal",
                                                             "steering"))
    g = ch.get("meas_ground_speed")
    ground = np.full(len(t), np.nan) if g is None else np.asarray(g, float)
    return [
        Measurement(
            t=float(t[k]),
            wheel_speed=w[k].copy(),
            ax=float(ax[k]),
            ay=float(ay[k]),
            yaw_rate=float(r[k]),
            vx_est=vx_front[k],
            torque_request=float(req[k]),
            brake_pedal=float(brake[k]),
            steering=float(steer[k]),
            ground_speed=float(ground[k]),
        )
        for k in range(len(t))
    ]


def sample_and_hold(
    t_log: np.ndarray, values: np.ndarray, grid: np.ndarray, stale_after: float
) -> np.ndarray:
    """``values`` (stamped ``t_log``, s, ascending) seen at the times ``grid`` (s) as the ECU sees
    them: the latest sample at or before each grid time; NaN before the first sample and where
    the latest is older than ``stale_after`` (s). Stamps within 1e-9 s after a grid time count
    as at it (timestamps written with rounding)."""
    idx = np.searchsorted(t_log, grid + 1e-9, side="right") - 1
    ok = idx >= 0
    out = np.full(grid.shape, np.nan)
    j = idx[ok]
    v = values[j].astype(float)
    v[(grid[ok] - t_log[j]) > stale_after] = np.nan
    out[ok] = v
    return out
