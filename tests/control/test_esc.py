"""ESC on static maps with phase lag, HPF, saturation, hold; lateral map; sliding-mode search."""

import math
from collections import deque

import numpy as np
import pytest
import scipy.signal

from wheelslip.control.config import ESCConfig, SMCConfig
from wheelslip.control.esc import ExtremumSeeker, highpass_coefficients
from wheelslip.control.lateral import lateral_map, lateral_scale
from wheelslip.control.sliding_mode import SMCState, smc_params, smc_reset, smc_update
from wheelslip.errors import ControllerError

from .models import TS, magic_formula, mf_B_for_peak


def test_highpass_is_second_order_with_bandwidth_omega_p():
    b0, b1, b2, a1, a2 = highpass_coefficients(1.0, TS)
    w, h = scipy.signal.freqz([b0, b1, b2], [1.0, a1, a2], worN=[0.0, 1.0, 0.01], fs=1 / TS)
    assert abs(h[0]) < 1e-12  # DC removed
    assert abs(h[1]) == pytest.approx(1 / math.sqrt(2), rel=1e-3)  # -3 dB at omega_p
    assert abs(h[2]) == pytest.approx((0.01 / 1.0) ** 2, rel=0.02)  # 40 dB/decade



def test_highpass_equals_scipy_butter_bit_for_bit():
    """The hand-written design gives scipy.signal.butter's coefficients to the bit, over
    cutoffs up to Nyquist and the sample times a configuration can have."""
    from wheelslip.control.esc import _butter2_highpass

    rng = np.random.default_rng(3)
    for ts in (0.001, 0.0025, 0.004, 0.005, 0.01):
        for f in [0.05, 0.2, 1.0, 2.0, 10.0, *rng.uniform(1e-3, 0.499 / ts, 400)]:
            b, a = scipy.signal.butter(2, f, btype="highpass", fs=1.0 / ts)
            b2, a2 = _butter2_highpass(f, 1.0 / ts)
            assert b2.dtype == b.dtype and a2.dtype == a.dtype
            assert np.array_equal(b2, b) and np.array_equal(a2, a), (ts, f)

#: the paper's ESC exactly (but the gain, given per test)
PAPER = {"robust": False, "symmetric_slip": False, "amplitude_ratio": 0.0,
         "direction_coupling": 1.0, "coupling_time": 0.0, "speed_slope_rate": 0.0,
         "dither_bias": 0.0, "normalised_gain": 0.0}


def _static_map_run(k_peak, T=40.0, lag=0.03, delay_steps=8, kappa0=0.03, gain=60.0, ymax=3.0,
                    **cfg):
    """Slip follows kappa_ref through a first-order lag; a_x = map(slip), both measured late."""
    B = mf_B_for_peak(k_peak)
    esc = ExtremumSeeker(ESCConfig(kappa_init=kappa0, gain=gain, **(cfg or PAPER)), TS)
    slip = kappa0
    buf = deque([(kappa0, ymax * magic_formula(kappa0, B))] * (delay_steps + 1),
                maxlen=delay_steps + 1)
    hist = []
    for _ in range(int(T / TS)):
        k_meas, a_meas = buf[0]
        kref = esc.step(k_meas, a_meas)
        slip += TS / lag * (kref - slip)
        buf.append((slip, ymax * magic_formula(slip, B)))
        hist.append(esc.kappa_hat)
    return np.array(hist)


@pytest.mark.parametrize("robust", [False, True])
@pytest.mark.parametrize("k_peak", [0.044, 0.08, 0.025])
def test_converges_to_the_maximum_of_a_static_map_with_phase_lag(k_peak, robust):
    """The paper's ESC and the robust one (gate, rate limit; map in the input's slip) alike."""
    hist = _static_map_run(k_peak, **({"robust": True, "symmetric_slip": False} if robust else {}))
    # a 40 ms delay + 30 ms lag is ~25 deg of phase at 1 Hz: the slip-based gradient is unaffected
    assert abs(hist[-1] - k_peak) < 0.0025
    assert abs(np.mean(hist[-2000:]) - k_peak) < 0.0025


def test_gain_boost_climbs_faster_and_settles_on_the_same_maximum():
    """Far from the peak the gradient is consistent and the boosted gain takes larger steps; at
    the peak the gradient averages out and the step is the plain gain's again."""
    robust = {"robust": True, "symmetric_slip": False, "rate_max": 0.05}
    plain = _static_map_run(0.08, T=120.0, gain=25.0, gain_boost=1.0, **robust)
    boost = _static_map_run(0.08, gain=25.0, gain_boost=6.0, **robust)

    def first_within(h, band=0.005):
        return int(np.flatnonzero(np.abs(h - 0.08) < band)[0])

    assert first_within(boost) < 0.6 * first_within(plain)
    assert abs(np.mean(boost[-2000:]) - 0.08) < 0.0025
    assert abs(np.mean(boost[-2000:]) - np.mean(plain[-2000:])) < 0.001


def _classical_run(k_peak, delay_steps, T=40.0, gain=42.0, lag=0.01):
    """Classical ESC for comparison: xi = HPF(a_x) * a sin(omega t + phi), with phi the high-pass's
    own phase at omega_p (compensated), but blind to the plant/measurement lag theta."""
    B = mf_B_for_peak(k_peak)
    b0, b1, b2, a1, a2 = highpass_coefficients(1.0, TS)
    _, h1 = scipy.signal.freqz([b0, b1, b2], [1.0, a1, a2], worN=[1.0], fs=1 / TS)
    phi = float(np.angle(h1[0]))
    a0 = 3.0 * magic_formula(0.03, B)
    z1, z2 = -b0 * a0, b2 * a0
    khat, slip, ph = 0.03, 0.03, 0.0
    buf = deque([a0] * (delay_steps + 1), maxlen=delay_steps + 1)
    for _ in range(int(T / TS)):
        a = buf[0]
        h = b0 * a + z1
        z1, z2 = b1 * a - a1 * h + z2, b2 * a - a2 * h
        khat = min(max(khat + TS * gain * h * 0.005 * math.sin(ph + phi), 0.01), 0.15)
        ph += 2 * math.pi * TS
        slip += TS / lag * (khat + 0.005 * math.sin(ph) - slip)
        buf.append(3.0 * magic_formula(slip, B))
    return khat


def test_large_phase_lag_breaks_classical_demodulation_but_not_the_slip_high_pass():
    """Why the paper multiplies by HPF(estimated slip): with a 270 ms delay (~100 deg at 1 Hz)
    the classical HPF(a_x) * sin(omega t) estimate has the wrong sign and runs away from the
    optimum; the paper's estimate, whose two factors share the delay, still converges."""
    hist = _static_map_run(0.06, T=40.0, delay_steps=54, lag=0.01)
    assert abs(hist[-1] - 0.06) < 0.0025
    # gain 42 gives the same integration rate as the paper's estimate with gain 60:
    # 42 a (a A / 2) = 60 a^2 A^2 / 2 with A = |H(j omega_p)| = 1/sqrt(2)
    k_classic_nodelay = _classical_run(0.06, delay_steps=0, gain=42.0)
    assert abs(k_classic_nodelay - 0.06) < 0.0025  # the comparison itself works without delay
    k_classic = _classical_run(0.06, delay_steps=54, gain=42.0)
    assert abs(k_classic - 0.06) > 0.02


def test_saturates_to_the_configured_range():
    # monotone map (peak beyond the range): kappa_hat ends at kappa_max
    hist = _static_map_run(0.5, T=30.0, gain=400.0)
    assert hist.max() == pytest.approx(0.15)
    assert hist[-1] == pytest.approx(0.15)
    # peak below the range: ends at kappa_min
    hist = _static_map_run(0.004, T=30.0, gain=400.0, kappa0=0.02)
    assert hist[-1] == pytest.approx(0.01)
    assert hist.min() >= 0.01


def test_robust_estimate_at_a_bound_falls_back_to_the_prior():
    """A monotone map drives the estimate to kappa_max; after bound_time there it returns to
    kappa_init instead of sticking (the paper's ESC stays at the bound: test above)."""
    hist = _static_map_run(0.5, T=10.0, gain=400.0, robust=True, symmetric_slip=False)
    at = hist == 0.15
    assert at.any() and (~at[-200:]).any()
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate(([0], at.astype(int), [0]))) != 0))[::2]
    assert runs.max() <= int(round(0.5 / TS))  # never longer than bound_time at the bound
    assert np.isclose(hist, 0.03).sum() > 0  # it fell back to the prior


def test_robust_gate_rejects_a_step_the_dither_cannot_explain():
    """A friction-like step in a_x and slip freezes the robust estimate (hold for reject_hold)
    while the paper's integrator jumps."""
    out = {}
    for name, cfg in (("paper", PAPER), ("robust", {"symmetric_slip": False})):
        esc = ExtremumSeeker(ESCConfig(**cfg), TS)
        for k in range(400):
            esc.step(0.03 + 0.005 * math.sin(2 * math.pi * k * TS), 3.0, enable=True)
        before = esc.kappa_hat
        for _ in range(100):  # slip falls by 2 pp and a_x rises by 1.2 m/s^2: grip came back
            esc.step(0.01, 4.2, enable=True)
        out[name] = abs(esc.kappa_hat - before)
    assert out["robust"] == 0.0
    assert out["paper"] > 0.002


def test_amplitude_ratio_scales_the_dither_with_the_estimate():
    """With amplitude_ratio the dither is that share of kappa_hat, never below amplitude."""
    for kappa0, expected in ((0.08, 0.1 * 0.08), (0.03, 0.005)):
        cfg = {**PAPER, "amplitude_ratio": 0.1}
        esc = ExtremumSeeker(ESCConfig(**cfg, kappa_init=kappa0, gain=0.0), TS)
        out = np.array([esc.step(kappa0, 3.0) for _ in range(int(2.0 / TS))])
        assert np.max(out) - kappa0 == pytest.approx(expected, rel=1e-3)
        assert kappa0 - np.min(out) == pytest.approx(expected, rel=1e-3)


def test_a_learned_direction_no_longer_follows_the_other():
    """coupling_time: the braking estimate follows traction updates fully until braking has
    adapted that long itself; then traction updates leave it alone (direction_coupling 0)."""
    cfg = ESCConfig(kappa_init=0.03, coupling_time=1.0, symmetric_slip=False, robust=False)
    esc = ExtremumSeeker(cfg, TS)

    def event(braking: bool, slope: float, seconds: float) -> None:
        for i in range(int(seconds / TS)):  # a_x rising with slip: a positive gradient
            k = esc.state.kappa_hat + 0.005 * math.sin(2 * math.pi * 1.5 * i * TS)
            esc.step(k, slope * k, enable=True, braking=braking)

    event(False, 10.0, 2.0)
    drive = esc.state.hat_drive
    assert drive > 0.032 and esc.state.hat_brake == drive  # braking has not learned: it follows
    event(True, -10.0, 2.0)  # braking learns (gradient negative: its estimate falls)
    brake = esc.state.hat_brake
    assert brake < drive and esc.state.hat_drive == drive  # traction had learned: it stays
    event(False, 10.0, 1.0)
    assert drive < esc.state.hat_drive < cfg.kappa_max and esc.state.hat_brake == brake


def test_a_slope_over_speed_tracks_an_optimum_that_moves_with_speed():
    """Ramps 20 -> 60 m/s on a static map whose peak moves 4.0 -> 4.8 % with speed: one value
    for all speeds lags the peak at the ends of each ramp; the learned slope follows it."""
    def late_error(rate: float) -> float:
        esc = ExtremumSeeker(ESCConfig(kappa_init=0.044, speed_slope_rate=rate,
                                       symmetric_slip=False), TS)
        slip, errs = 0.044, []
        for i in range(int(240.0 / TS)):
            v = 20.0 + 40.0 * ((i * TS) % 12.0) / 12.0  # 12 s ramps
            k_peak = 0.044 + 0.004 * (v - 40.0) / 20.0
            kref = esc.step(slip, 3.0 * magic_formula(slip, mf_B_for_peak(k_peak)), vx=v)
            slip += TS / 0.02 * (kref - slip)
            if i * TS > 120.0 and (i * TS) % 12.0 > 11.0:  # the last second of late ramps
                errs.append(esc.kappa_hat - k_peak)
        return float(np.max(np.abs(errs)))

    flat, sloped = late_error(0.0), late_error(0.1)
    assert sloped < 0.7 * flat  # measured 0.062 against 0.109 pp
    assert sloped < 0.0008


def test_symmetric_estimate_converts_per_direction():
    """With symmetric_slip the estimate is an ISO slip: reported as k / (1 + k) in traction and
    as k in braking, one estimate for both."""
    esc = ExtremumSeeker(ESCConfig(kappa_init=0.05), TS)
    esc.step(0.04, 3.0, enable=False, braking=False)
    assert esc.kappa_hat == pytest.approx(0.05 / 1.05, rel=1e-15)
    esc.step(0.04, 3.0, enable=False, braking=True)
    assert esc.kappa_hat == 0.05


def test_estimate_is_held_while_inactive():
    esc = ExtremumSeeker(ESCConfig(**PAPER), TS)
    rng = np.random.default_rng(0)
    for _ in range(400):
        out = esc.step(float(rng.normal(0.05, 0.01)), float(rng.normal(3.0, 1.0)), enable=False)
        assert out == 0.03  # no perturbation, no integration
    assert esc.kappa_hat == 0.03
    out = [esc.step(0.03, 1.0, enable=True) for _ in range(100)]
    assert max(out) > 0.03 + 0.004  # dither on when enabled (amplitude 0.5 %)


ROBUST = {"robust": True, "symmetric_slip": False, "speed_slope_rate": 0.0}


def _time_within(hist: np.ndarray, k_peak: float, share: float = 0.1) -> float:
    """Seconds until the estimate first comes within ``share`` of ``k_peak``."""
    return float(np.flatnonzero(np.abs(hist - k_peak) < share * k_peak)[0] * TS)


def test_normalised_gain_converges_alike_on_any_grip():
    """The normalised gradient (kappa dF/dkappa / F) does not scale with the force level, the
    plain one does: on a map of half or twice the force the plain ESC takes 3.3 times as long
    from its slowest to its fastest, the normalised one the same time."""
    grips = (1.5, 3.0, 6.0)
    norm = [_time_within(_static_map_run(0.044, ymax=y, **ROBUST), 0.044) for y in grips]
    plain = [_time_within(_static_map_run(0.044, ymax=y, gain=25.0, normalised_gain=0.0,
                                          **ROBUST), 0.044) for y in grips]
    assert max(norm) < 1.2 * min(norm)  # measured 0.73-0.79 s
    assert max(plain) > 2.5 * min(plain)  # measured 1.14-3.78 s
    assert max(norm) < 1.0


def test_normalised_gain_climbs_to_a_far_optimum_quickly():
    """From 3 % to a peak at 8.8 %: within 10 % of it in 1.7 s (the plain gain 25: 3.7 s)."""
    norm = _time_within(_static_map_run(0.088, **ROBUST), 0.088)
    plain = _time_within(_static_map_run(0.088, gain=25.0, normalised_gain=0.0, **ROBUST), 0.088)
    assert norm < 2.0 and norm < 0.6 * plain


@pytest.mark.parametrize("k_peak", [0.044, 0.08])
def test_dither_bias_centres_the_estimate_on_the_peak(k_peak):
    """A dither of amplitude a puts the zero of the demodulated gradient about a^2 / (2 kappa)
    beyond the peak (a = 16 % of the estimate: +0.06 pp at 4.4 %, +0.11 pp at 8 %); centred that
    far above the estimate, the estimate settles on the peak (measured within 0.016 pp),
    with 40 ms of delay and 30 ms of lag as without."""
    for delay in (0, 8):
        plain = _static_map_run(k_peak, T=60.0, delay_steps=delay, dither_bias=0.0, **ROBUST)
        centred = _static_map_run(k_peak, T=60.0, delay_steps=delay, **ROBUST)
        offset = np.mean(plain[-4000:]) - k_peak
        assert offset > 0.5 * (0.16 * k_peak) ** 2 / (2.0 * k_peak)
        assert abs(np.mean(centred[-4000:]) - k_peak) < 0.0002


def test_a_saturated_torque_rejects_the_samples():
    """``free=False`` (the torque at a limit cannot follow the perturbation): the estimate holds,
    then for reject_hold more, then adapts again."""
    cfg = ESCConfig(**ROBUST, kappa_init=0.03, reject_hold=0.5)
    esc = ExtremumSeeker(cfg, TS)

    def run(seconds: float, free: bool) -> float:
        for i in range(int(seconds / TS)):  # a_x rising with slip: a positive gradient
            k = esc.state.kappa_hat + 0.005 * math.sin(2 * math.pi * 1.5 * i * TS)
            esc.step(k, 60.0 * k, free=free)
        return esc.kappa_hat

    start = run(1.0, True)
    assert run(1.0, False) == start
    assert run(0.45, True) == start  # the hold after the last saturated sample
    assert run(1.0, True) > start + 0.002


def test_bad_frequency_is_refused():
    with pytest.raises(ControllerError, match="esc.frequency"):
        highpass_coefficients(150.0, TS)


def test_lateral_map_is_the_papers_piecewise_affine_map():
    assert lateral_map(0.05, 0.0, 4.0, 12.0) == 0.05
    assert lateral_map(0.05, -3.9, 4.0, 12.0) == 0.05
    assert lateral_map(0.05, 8.0, 4.0, 12.0) == pytest.approx(0.025)
    assert lateral_map(0.05, -12.5, 4.0, 12.0) == 0.0
    ay = np.linspace(-15, 15, 3001)
    s = np.array([lateral_scale(a, 4.0, 12.0) for a in ay])
    assert np.all(np.abs(np.diff(s)) <= (ay[1] - ay[0]) / 8.0 + 1e-12)  # continuous, slope 1/8
    np.testing.assert_allclose(s, s[::-1])  # even in a_y


def _smc_run(k_peak, T=20.0, cfg=None):
    B = mf_B_for_peak(k_peak)
    p = smc_params(cfg or SMCConfig(), TS)
    st = SMCState()
    y = 6.0 * magic_formula(p.kappa_init, B)
    smc_reset(st, y, p)
    slip, hist = p.kappa_init, []
    for _ in range(int(T / TS)):
        kref = smc_update(st, y, p)
        slip += TS / 0.02 * (kref - slip)
        y = 6.0 * magic_formula(slip, B)
        hist.append(st.kappa_hat)
    return np.array(hist)


@pytest.mark.parametrize("k_peak", [0.044, 0.08])
def test_sliding_mode_search_climbs_to_the_maximum_and_chatters_there(k_peak):
    hist = _smc_run(k_peak)
    tail = hist[-1000:]
    assert abs(np.mean(tail) - k_peak) < 0.01
    assert np.ptp(tail) > 0.0  # it keeps searching (chatter)


def test_sliding_mode_reset_restarts_the_event():
    p = smc_params(SMCConfig(kappa_init=0.04), TS)
    st = SMCState(rho=12.0, kappa_hat=0.1)
    smc_reset(st, 2.5, p)
    assert (st.rho, st.kappa_hat) == (2.5, 0.04)
