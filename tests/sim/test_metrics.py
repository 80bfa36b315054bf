"""Metrics on synthetic results with hand-computed answers."""

import numpy as np
import pytest

from wheelslip.sim.metrics import acceleration_times, slip_control_metrics
from wheelslip.sim.result import SimResult
from wheelslip.slip import driving_to_iso


def _result(kappa_paper_rear, ref, active, mu, cmd, dt=0.005):
    n = len(ref)
    k_iso = np.where(
        kappa_paper_rear > 0, driving_to_iso(np.maximum(kappa_paper_rear, 0)), kappa_paper_rear
    )
    ch = {
        "kappa_RL": k_iso,
        "kappa_RR": k_iso,
        "kappa_ref": ref,
        "ctrl_active": active,
        "mu_RL": mu,
        "motor_torque_cmd": cmd,
    }
    return SimResult(t=np.arange(n) * dt, channels=ch)


def test_overshoot_rms_settling_and_torque_rate():
    n = 1000
    t = np.arange(n) * 0.005
    ref = np.full(n, 0.044)
    active = np.ones(n)
    kap = 0.044 + 0.02 * np.exp(-t / 0.1) * (t < 1.0)  # +2 pp at onset, decaying
    mu = np.where(t < 3.0, 0.6, 0.4)
    kap = kap + np.where((t >= 3.0) & (t < 3.2), 0.01, 0.0)  # +1 pp after the friction change
    cmd = 100.0 * t  # 100 N m/s ramp
    m = slip_control_metrics(_result(kap, ref, active, mu, cmd))
    assert m["overshoot_onset_pp"] == pytest.approx(2.0, rel=1e-6)
    assert m["overshoot_mu_change_pp"] == pytest.approx(1.0, rel=1e-6)
    assert m["torque_rate_rms_Nmps"] == pytest.approx(100.0, rel=1e-9)
    # settles (error <= 0.5 pp) when 0.02 exp(-t/0.1) <= 0.005, t = 0.1 ln 4, but the friction
    # change at 3 s leaves the band again: settling is the last entry into the band
    assert m["settling_time_s"] == pytest.approx(3.2, abs=0.006)
    err = kap - ref
    assert m["slip_rms_error"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-6)


def test_braking_overshoot_counts_more_negative_slip():
    n = 400
    ref = np.full(n, -0.046)
    kap = np.full(n, -0.046)
    kap[10:20] = -0.07
    m = slip_control_metrics(_result(kap, ref, np.ones(n), np.full(n, 0.6), np.zeros(n)))
    assert m["overshoot_onset_pp"] == pytest.approx(2.4, rel=1e-6)


def test_overshoot_covers_every_activation_and_the_peak_any_excess():
    n = 1200
    t = np.arange(n) * 0.005
    ref = np.where(t < 3.0, 0.05, -0.05)  # traction, then braking (a direction flip at 3 s)
    active = np.where((t < 2.0) | (t >= 3.0), 1.0, 0.0)
    kap = ref.copy()
    kap[10:20] += 0.01  # +1 pp at the first onset
    kap[620:630] -= 0.04  # 4 pp more braking slip just after the second onset (3.1 s)
    kap[900:905] -= 0.06  # 6 pp more, 1.5 s after that onset: outside every onset's window
    kap[450:460] += 0.09  # while control is off (the driver's): not counted
    m = slip_control_metrics(_result(kap, ref, active, np.full(n, 0.6), np.zeros(n)))
    assert m["overshoot_onsets_pp"] == pytest.approx([1.0, 4.0], rel=1e-6)
    assert m["overshoot_onset_pp"] == pytest.approx(4.0, rel=1e-6)
    assert m["overshoot_first_onset_pp"] == pytest.approx(1.0, rel=1e-6)
    assert m["slip_peak_pp"] == pytest.approx(6.0, rel=1e-6)


def test_acceleration_times_between_speeds():
    t = np.arange(0, 30, 0.005)
    v = 20 + 4.0 * np.mod(t, 15.0)  # 20 -> 80 every 15 s: 20 -> 60 takes 10 s
    res = SimResult(t=t, channels={"vx": v})
    times = acceleration_times(res)
    assert len(times) == 2 and times[0] == pytest.approx(10.0, abs=0.01)


def test_settling_ignores_the_lag_on_an_esc_perturbation():
    """A loop that follows a 1.5 Hz, 0.5 % perturbation with a 0.6 pp lag error has settled once
    the onset transient is over; without the ESC's channels the same error leaves the band every
    period."""
    n = 1000
    t = np.arange(n) * 0.005
    esc = (t >= 1.0).astype(float)
    hat = np.full(n, 0.044)
    ref = hat + 0.005 * np.sin(2 * np.pi * 1.5 * (t - 1.0)) * esc
    kap = hat + 0.02 * np.exp(-t / 0.1) + 0.006 * np.sin(2 * np.pi * 1.5 * (t - 1.0) - 1.0) * esc
    res = _result(kap, ref, np.ones(n), np.full(n, 0.6), np.zeros(n))
    assert slip_control_metrics(res)["settling_time_s"] > 4.5  # leaves the 0.5 pp band to the end
    res.channels.update({"ctrl_esc_enabled": esc, "ctrl_kappa_hat": hat})
    # enters the band when 0.02 exp(-t/0.1) = 0.005 (t = 0.1 ln 4) and stays in it
    assert slip_control_metrics(res)["settling_time_s"] == pytest.approx(0.1 * np.log(4), abs=0.006)
