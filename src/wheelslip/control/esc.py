"""Extremum seeking of the optimal slip magnitude (paper section 'Extremum Seeking Control').

Per sample (all magnitudes positive; the stack reverses the sign in braking)::

    kappa_ref = kappa_hat + a sin(omega_p t)                      (perturbation)
    zeta      = H(a_x)            (H: 2nd-order high-pass, bandwidth omega_p)
    xi        = H(kappa_tilde) * zeta                             (gradient estimate)
    kappa_hat <- sat_[kappa_min, kappa_max](kappa_hat + Ts k xi)  (saturating integrator)

``kappa_tilde`` is the slip estimated from the wheel speeds; because it is measured with the same
delays as ``a_x``, the product is ``P(t) dg/dkappa`` with ``P(t) >= 0`` whatever the phase lag.
``H`` is a Butterworth high-pass (scipy.signal.butter, bilinear transform) run as a biquad in
plain floats. The filters run every sample; the integrator and the perturbation only while enabled,
so ``kappa_hat`` is held while inactive.

Beyond the paper (``PAPER_SCHEME`` in :mod:`wheelslip.setup.stacks` turns it all off): the estimates
are ISO slips, one per direction once each has learned (``coupling_time``), each with a slope
over vehicle speed (``speed_slope_rate``); gradient samples the perturbation cannot explain are
rejected, the gradient is normalised (``normalised_gain``) and the gain grows while it is
consistent (``gain_boost``), the estimate's rate is limited, an estimate stuck at a bound returns to
the prior, the dither grows with the estimate (``amplitude_ratio``) and is centred so that its own
offset does not enter the estimate (``dither_bias``) (:func:`esc_update`; docs/controllers.md has
the measured effect).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ControllerError
from ..slip import driving_to_iso_scalar, iso_to_driving_scalar
from .params import from_config, param
from .state import kept, reset_from, reset_slots
from .supervisor import INT32_MAX, samples_until


@dataclass(slots=True)
class ESCParams:
    """Run-time ESC parameters (compiled from ESCConfig and Ts; :mod:`.params`)."""

    C_PREFIX: ClassVar[str] = "ESC_"
    Ts: float = param("sample time (s)")
    dphase: float = param("perturbation phase step omega_p Ts (rad)")
    amplitude: float = param("perturbation amplitude, or its floor (-)", cfg="esc.amplitude")
    amplitude_ratio: float = param(
        "perturbation amplitude per unit of the estimate, 0 = fixed (-)", cfg="esc.amplitude_ratio")
    gain: float = param("integrator gain", cfg="esc.gain")
    norm_gain: float = param("gain on the normalised gradient, 0 = ESC_GAIN (1/s)",
                             cfg="esc.normalised_gain")
    dither_bias: float = param(
        "perturbation centred this share of amplitude^2 / estimate above the estimate (-)",
        cfg="esc.dither_bias")
    kappa_min: float = param(cfg="esc.kappa_min", c=None)  # the C setters' s->kappa_min
    kappa_max: float = param(cfg="esc.kappa_max", c=None)
    b0: float = param("high-pass numerator b0")
    b1: float = param("high-pass numerator b1")
    b2: float = param("high-pass numerator b2")
    a1: float = param("high-pass denominator a1 (a0 = 1)")
    a2: float = param("high-pass denominator a2")
    delay: float = param("ESC runs after control is active for (s)", cfg="esc.activation_delay")
    delay_samples: int = param(
        "first n with (((0 + Ts) + Ts) ... n times) >= ESC_DELAY in double")
    ay: float = param(cfg="esc.ay_threshold")
    brake: float = param(cfg="esc.brake_threshold")
    symmetric: bool = param("1: estimates in ISO slip", cfg="esc.symmetric_slip")
    coupling: float = param("share of an update given to the other direction (-)",
                            cfg="esc.direction_coupling")
    robust: bool = param("1: gate, rate limit, bound fallback", cfg="esc.robust")
    gate_slip: float = param("|H(kappa)| above this times the amplitude rejects the sample (-)",
                             cfg="esc.gate_slip")
    gate_a2: float = param("H(a_x)^2 above this x its mean square rejects (-)")
    floor2: float = param("smallest mean square of H(a_x) in the gate (m^2/s^4)")
    ms_rate: float = param("Ts / tau of the mean square of H(a_x) (-)")
    hold_samples: int = param("samples rejected after a gate violation")
    dk_max: float = param("largest change of the estimate per sample (-)")
    bound_samples: int = param("samples at a bound before the fallback")
    prior: float = param("ESC estimate after reset (-)", cfg="esc.kappa_init",
                         c="ESC_KAPPA_INIT")
    boost: float = param("gain factor for a consistent gradient, 1 = off (-)",
                         cfg="esc.gain_boost")
    snr_rate: float = param("Ts / tau of the gradient's mean and mean square (-)")
    learn_samples: int = param(
        "own adapting samples after which a direction no longer follows the other")
    learn_step: float = param("fall of the followed share per sample (-)")
    slope_rate: float = param("share of a step given to the slope over speed (-)",
                              cfg="esc.speed_slope_rate")
    v_ref: float = param("speed of the estimates at zero slope term (m/s)",
                         cfg="esc.speed_reference")
    inv_v_scale: float = param("1 / speed of one unit of slope (s/m)")


@dataclass(slots=True)
class ESCState:
    """ESC memory: estimates (per direction), perturbation phase, biquad states (direct form II
    transposed) and the gate. Field defaults are the reset values (:mod:`.state`)."""

    on: bool = kept(True)  #: run-time switch: False holds kappa_hat (the C setter's; not reset)
    kappa_hat: float = reset_from("prior", 0.03)  #: estimate in use, paper slip of its direction
    hat_drive: float = reset_from("prior", 0.03)  #: traction estimate (ISO slip if ``symmetric``)
    hat_brake: float = reset_from("prior", 0.03)  #: braking estimate (-)
    hold: int = 0  #: samples left in which gradient samples are rejected
    n_bound: int = 0  #: consecutive adapting samples at a bound
    ha_ms: float = 0.0  #: running mean square of H(a_x) over accepted samples (m^2/s^4)
    phase: float = 0.0
    k_z1: float = 0.0
    k_z2: float = 0.0
    a_z1: float = 0.0
    a_z2: float = 0.0
    xi: float = 0.0
    xi_m: float = 0.0  #: running mean of the accepted gradient samples (as xi)
    xi_ms: float = 0.0  #: their running mean square
    perf_m: float = 0.0  #: running mean of the performance signal over accepted samples (m/s^2)
    hk2_m: float = 0.0  #: running mean square of H(kappa) over accepted samples (-)
    slope_drive: float = 0.0  #: traction estimate's change per speed_scale of speed (-)
    slope_brake: float = 0.0  #: braking estimate's change per speed_scale of speed (-)
    x_last: float = 0.0  #: speed coordinate of the last adapting sample (-)
    n_drive: int = 0  #: adapting samples of the traction estimate (capped at learn_samples)
    n_brake: int = 0  #: adapting samples of the braking estimate
    enabled: bool = False
    primed: bool = False  #: filters initialised at steady state for the first input


def highpass_coefficients(frequency: float, Ts: float) -> tuple[float, float, float, float, float]:
    """``(b0, b1, b2, a1, a2)``: 2nd-order Butterworth high-pass, cutoff ``frequency`` (Hz)."""
    if not (0.0 < frequency < 0.5 / Ts):
        raise ControllerError(
            f"esc.frequency: expected 0 < f < Nyquist ({0.5 / Ts} Hz), got {frequency}"
        )
    b, a = _butter2_highpass(frequency, 1.0 / Ts)
    return float(b[0]), float(b[1]), float(b[2]), float(a[1]), float(a[2])


def _butter2_highpass(frequency: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.butter(2, frequency, btype="highpass", fs=fs)``, the same operations in
    the same order (prototype poles, high-pass inversion, bilinear transform, polynomials), so
    the same bits (tested against scipy). Written here because importing scipy.signal takes
    0.6-1 s, most of a ``simulate`` command's wall time without plots."""
    wn = np.asarray(frequency, dtype=np.float64) / (fs / 2)
    wo = float(2 * 2.0 * np.tan(np.pi * wn / 2.0))  # pre-warped for the bilinear transform at fs 2
    p = -np.exp(1j * np.pi * np.arange(-1, 2, 2, dtype=np.float64) / (2 * 2))  # 2nd-order poles
    z_hp, p_hp = np.zeros(2), wo / p  # high-pass: the prototype's zeros at infinity to 0
    k_hp = 1.0 * np.real(np.prod(-np.asarray([], dtype=np.float64)) / np.prod(-p))
    fs2 = 2.0 * 2.0
    z_z, p_z = (fs2 + z_hp) / (fs2 - z_hp), (fs2 + p_hp) / (fs2 - p_hp)
    k_z = k_hp * np.real(np.prod(fs2 - z_hp) / np.prod(fs2 - p_hp))
    return np.multiply(np.asarray(k_z, dtype=np.float64), _poly(z_z)), _poly(p_z)


def _poly(roots: np.ndarray) -> np.ndarray:
    """Polynomial coefficients of ``roots`` as scipy's filter design forms them (real if the
    roots are conjugate pairs)."""
    a = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for r in roots:
        a = np.convolve(a, np.stack((one, -r)), mode="full")
    if np.iscomplexobj(a):
        c = np.asarray(roots, dtype=np.complex128)
        if np.all(np.sort(np.imag(c)) == np.sort(np.imag(np.conj(c)))):
            a = np.real(a).copy()
    return a


X_MAX = 2.0  #: the slope extrapolates at most this many speed_scale from v_ref (-)
#: The normalised gain divides by the mean performance signal, at least this (m/s^2): at launch or
#: at top speed, where drag eats the drive force, a_x alone would make the gain unbounded.
PERF_FLOOR = 1.0
#: ... and by the mean square of H(kappa), at least this share of the amplitude squared (-): a
#: sinusoid of amplitude a through the high-pass at its cutoff has a mean square of a^2 / 4.
H2_FLOOR = 0.125


def esc_params(cfg, Ts: float) -> ESCParams:
    """Compile ESCParams from an :class:`~wheelslip.control.config.ESCConfig`."""
    b0, b1, b2, a1, a2 = highpass_coefficients(cfg.frequency, Ts)
    learn = int(round(cfg.coupling_time / Ts))
    return from_config(
        ESCParams, {"esc": cfg}, Ts=Ts, dphase=2.0 * math.pi * cfg.frequency * Ts,
        b0=b0, b1=b1, b2=b2, a1=a1, a2=a2, delay_samples=samples_until(cfg.activation_delay, Ts),
        gate_a2=cfg.gate_ax**2, floor2=cfg.gate_ax_floor**2,
        ms_rate=Ts / cfg.gate_ax_time_constant, hold_samples=int(round(cfg.reject_hold / Ts)),
        dk_max=cfg.rate_max * Ts, bound_samples=int(round(cfg.bound_time / Ts)),
        snr_rate=Ts * cfg.frequency, learn_samples=learn,
        learn_step=(1.0 - cfg.direction_coupling) / learn if learn > 0 else 0.0,
        inv_v_scale=1.0 / cfg.speed_scale,
    )


def esc_update(
    state: ESCState, kappa_est: float, perf: float, enable: bool, braking: bool, vx: float,
    free: bool, p: ESCParams,
) -> float:
    """One ESC sample; returns the slip reference magnitude (-).

    ``kappa_est``: estimated slip magnitude of the controlled wheels (-); ``perf``: the performance
    signal, ``a_x`` in traction and ``-a_x`` in braking (m/s^2); ``enable``: the activation rule;
    ``braking``: the event is a braking one (selects the braking estimate); ``vx``: the vehicle
    speed (m/s), where the estimate in use is ``hat + slope (vx - v_ref) / speed_scale``;
    ``free``: the torque was inside its limits last sample (robust mode rejects the samples of a
    saturated torque, which cannot follow the perturbation, as the gate does).

    With ``p.symmetric`` the estimates and the filtered slip are ISO slips, in which the tire's
    force curve is (nearly) symmetric, so one optimum serves both directions; they are converted
    at the edges (ISO slip ``k`` is the driving slip ``k / (1 + k)`` in traction and itself in
    braking). ``p.coupling`` = 1 keeps one shared estimate, 0 two independent ones.

    Robust mode (``p.robust``), each rule one line below: a gradient sample is rejected, and so
    are the next ``hold_samples``, when the slip or the acceleration moves more than the
    perturbation can explain (a friction step, a bump, a tracking oscillation); the estimate moves
    at most ``dk_max`` per sample; an estimate that stays at a bound for ``bound_samples`` falls
    back to the prior; with ``p.boost`` > 1 the gain grows, up to ``boost`` times, with the
    gradient's consistency (its running mean squared over its mean square, 2/3 for a clean
    gradient, ~0 at the optimum). While the ESC is off, or samples are rejected, the estimate is
    held: it resumes from the last value that accepted samples made (the last trusted value).

    With ``p.norm_gain`` > 0 (robust mode) the step is ``norm_gain kappa (kappa dF/dkappa / F)``:
    ``xi / E[H(kappa)^2]`` is a regression slope ``dF/dkappa`` (m/s^2 per unit slip) and
    ``kappa / F`` (``F`` the mean performance signal) makes it dimensionless, so the estimate
    moves by the same share of itself on a stiff or a soft tire, on high or low grip. With
    ``p.dither_bias`` the perturbation is centred ``dither_bias a^2 / kappa`` above the estimate:
    the demodulated gradient of ``F(kappa + a sin)`` vanishes ``a^2 F3 / (8 F2)`` from the peak
    (``F2``, ``F3`` the 2nd and 3rd derivatives), about ``a^2 / (2 kappa_opt)`` beyond it on
    Magic-Formula curves, so the centre settles there and the estimate (the reference while the
    ESC is off) on the peak.
    """
    # ISO slip in, the paper's slip of the direction out
    to_iso = p.symmetric and not braking
    if to_iso:
        kappa_est = driving_to_iso_scalar(kappa_est)
    # the dither's amplitude: fixed, or a share of the estimate, which keeps it the same size
    # against the force peak's width (that scales with the optimal slip) on every tire
    amp = p.amplitude_ratio * state.kappa_hat
    if amp < p.amplitude:
        amp = p.amplitude
    b0 = p.b0  # the biquad's coefficients, read once (the hot path)
    b1 = p.b1
    b2 = p.b2
    a1 = p.a1
    a2 = p.a2
    if not state.primed:  # steady state of the high-pass (zero output) for a constant input
        state.k_z1 = -b0 * kappa_est
        state.k_z2 = b2 * kappa_est
        state.a_z1 = -b0 * perf
        state.a_z2 = b2 * perf
        state.primed = True
    # high-pass of the estimated slip (biquad, DF2T)
    hk = b0 * kappa_est + state.k_z1
    state.k_z1 = b1 * kappa_est - a1 * hk + state.k_z2
    state.k_z2 = b2 * kappa_est - a2 * hk
    # high-pass of the acceleration
    ha = b0 * perf + state.a_z1
    state.a_z1 = b1 * perf - a1 * ha + state.a_z2
    state.a_z2 = b2 * perf - a2 * ha
    xi = hk * ha
    state.xi = xi
    # the estimate at this speed: the direction's value at v_ref plus its slope over speed;
    # while the ESC is off, at the speed where it last adapted (the last trusted value, held)
    if enable:
        x = (vx - p.v_ref) * p.inv_v_scale
        x = -X_MAX if x < -X_MAX else (X_MAX if x > X_MAX else x)
        state.x_last = x
    else:
        x = state.x_last
    base = state.hat_brake if braking else state.hat_drive
    slope = state.slope_brake if braking else state.slope_drive
    own = base + slope * x
    lo = p.kappa_min  # the search range, read once (the hot path)
    hi = p.kappa_max
    own = lo if own < lo else (hi if own > hi else own)
    if p.robust:  # the perturbation explains slip within gate_k, a_x within gate_a x its RMS
        ms = state.ha_ms if state.ha_ms > p.floor2 else p.floor2
        gate_k = p.gate_slip * amp
        if free and -gate_k <= hk <= gate_k and ha * ha <= p.gate_a2 * ms:
            if state.hold > 0:
                state.hold -= 1
            else:
                state.ha_ms += p.ms_rate * (ha * ha - state.ha_ms)
        else:
            state.hold = p.hold_samples + 1
    if not enable:
        state.enabled = False
        state.kappa_hat = iso_to_driving_scalar(own) if to_iso else own
        return state.kappa_hat
    if not state.enabled:  # perturbation restarts at phase 0: no step in the reference
        state.enabled = True
        state.phase = 0.0
        state.n_bound = 0
    fallback = False
    cons = 0.0  # the gradient's consistency in [0, 1]: ~1 far from the optimum, ~0 at it
    if not p.robust:
        k = own + p.Ts * p.gain * xi
        hat = lo if k < lo else (hi if k > hi else k)
    else:
        if state.hold == 0:
            rate = p.snr_rate
            if p.norm_gain > 0.0:  # the normalised gradient (docstring): kappa^2 / (E[H^2] F)
                fm = state.perf_m + rate * (perf - state.perf_m)
                h2m = state.hk2_m + rate * (hk * hk - state.hk2_m)
                state.perf_m = fm
                state.hk2_m = h2m
                h2 = H2_FLOOR * amp * amp
                if h2m > h2:
                    h2 = h2m
                gain = p.norm_gain * own * own / (h2 * (fm if fm > PERF_FLOOR else PERF_FLOOR))
            else:
                gain = p.gain
            if p.boost > 1.0:  # consistent gradient (far from the optimum): a larger step
                xm = state.xi_m + rate * (xi - state.xi_m)
                xms = state.xi_ms + rate * (xi * xi - state.xi_ms)
                state.xi_m = xm
                state.xi_ms = xms
                # m^2 / ms is 2/3 for a noise-free gradient (xi ~ sin^2), ~0 at the optimum
                c = 1.5 * xm * xm / xms if xms > 0.0 else 0.0
                cons = 1.0 if c > 1.0 else c
                gain *= 1.0 + (p.boost - 1.0) * cons
            dk = p.Ts * gain * xi
            dmax = p.dk_max
            dk = -dmax if dk < -dmax else (dmax if dk > dmax else dk)
            k = own + dk
            hat = lo if k < lo else (hi if k > hi else k)
        else:
            hat = own
        if hat <= lo or hat >= hi:
            if state.n_bound < INT32_MAX:
                state.n_bound += 1
            if state.n_bound >= p.bound_samples:  # stuck at a bound: back to the safe prior
                hat = p.prior
                fallback = True
                state.n_bound = 0
        else:
            state.n_bound = 0
    # this sample's step at this speed, shared between the value and the slope so that the
    # estimate here moves by exactly the step (normalised LMS on [1, x])
    if fallback:
        base_new = p.prior
        slope_new = 0.0
    elif p.slope_rate == 0.0:
        base_new = hat
        slope_new = slope
    else:  # the slope learns from the steps near the optimum, where they follow its drift
        rate = p.slope_rate * (1.0 - cons)
        w = (hat - own) / (1.0 + rate * x * x)
        base_new = base + w
        slope_new = slope + rate * x * w
    # the other direction's estimate follows a share of this update: all of it while that
    # direction has not adapted on its own, falling to ``coupling`` over ``learn_samples``
    n_learn = p.learn_samples
    if braking:
        if state.n_brake < n_learn:
            state.n_brake += 1
        n_other = state.n_drive
    else:
        if state.n_drive < n_learn:
            state.n_drive += 1
        n_other = state.n_brake
    c = p.coupling
    if n_other < n_learn:
        c += p.learn_step * (n_learn - n_other)
    if c == 1.0:
        other = base_new
        other_slope = slope_new
    else:
        other = state.hat_drive if braking else state.hat_brake
        other_slope = state.slope_drive if braking else state.slope_brake
        other += c * (base_new - base)
        other = lo if other < lo else (hi if other > hi else other)
        other_slope += c * (slope_new - slope)
    if braking:
        state.hat_brake = base_new
        state.slope_brake = slope_new
        state.hat_drive = other
        state.slope_drive = other_slope
    else:
        state.hat_drive = base_new
        state.slope_drive = slope_new
        state.hat_brake = other
        state.slope_brake = other_slope
    ph = state.phase + p.dphase
    if ph >= 2.0 * math.pi:
        ph -= 2.0 * math.pi
    state.phase = ph
    # the perturbation in the paper's slip (its amplitude: see amp above), centred the dither's
    # own offset (docstring) above the estimate, so that the estimate settles on the peak
    centre = hat + p.dither_bias * amp * amp / hat if hat > 0.0 else hat
    dith = amp * math.sin(ph)
    if to_iso:
        state.kappa_hat = iso_to_driving_scalar(hat)
        return iso_to_driving_scalar(centre) + dith
    state.kappa_hat = hat
    return centre + dith


class ExtremumSeeker:
    """Stand-alone ESC (class shell around :func:`esc_update`), e.g. for static-map studies."""

    def __init__(self, cfg, Ts: float = 0.005) -> None:
        self.cfg = cfg
        self.params = esc_params(cfg, Ts)
        self.state = ESCState()
        self.reset()

    def reset(self) -> None:
        reset_slots(self.state, self.params)

    def step(
        self, kappa_est: float, perf: float, enable: bool = True, braking: bool = False,
        vx: float = 40.0, free: bool = True,
    ) -> float:
        """Slip reference magnitude for the next sample."""
        return esc_update(self.state, kappa_est, perf, enable, braking, vx, free, self.params)

    @property
    def kappa_hat(self) -> float:
        return self.state.kappa_hat
