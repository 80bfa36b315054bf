"""The hot path's inlined copies equal the functions they copy, bit for bit.

The controller step inlines a few one-line functions (a call costs ~0.1 us in CPython against a
5 us budget). Each copy is checked here against the function that the rest of the code (metrics,
figures, the array forms) still calls, so changing one without the other fails. The stack's rear
slips are checked in ``test_stack.py``.
"""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from wheelslip.control.config import ESCConfig, StabilityConfig
from wheelslip.control.esc import ESCState, esc_params, esc_update
from wheelslip.control.mpc import MPCParams, MPCState, mpc_update
from wheelslip.control.stability import (
    StabilityState,
    stability_params,
    stability_update,
    yaw_rate_reference,
)
from wheelslip.rules import SLIP_CLAMP
from wheelslip.slip import driving_to_iso_scalar, iso_to_driving_scalar, slip_velocity_scalar

from .models import TS

_ESC = esc_params(ESCConfig(), TS)  # symmetric slip: conversions in traction
_STAB = stability_params(StabilityConfig(), 3.0, 1.35, TS)


@given(k=st.floats(0.0, 1.0))
def test_the_esc_converts_driving_slip_to_iso_as_driving_to_iso_scalar(k):
    """The filters are primed with the converted slip: ``k_z2 = b2 kappa_iso``."""
    s = ESCState()
    esc_update(s, k, 1.0, False, False, 40.0, True, _ESC)
    assert s.k_z2 == _ESC.b2 * driving_to_iso_scalar(k)


def test_the_esc_conversion_covers_a_spun_wheel():
    s = ESCState()
    esc_update(s, SLIP_CLAMP, 1.0, False, False, 40.0, True, _ESC)
    assert s.k_z2 == _ESC.b2 * driving_to_iso_scalar(SLIP_CLAMP)


@given(hat=st.floats(0.0, 0.15))
def test_the_esc_reports_an_iso_estimate_as_iso_to_driving_scalar(hat):
    """Held (ESC off), the traction estimate is reported in driving slip."""
    s = ESCState(hat_drive=hat, slope_drive=0.0)
    out = esc_update(s, 0.04, 1.0, False, False, 40.0, True, _ESC)
    own = min(max(hat, _ESC.kappa_min), _ESC.kappa_max)
    assert out == s.kappa_hat == iso_to_driving_scalar(own)


@given(wl=st.floats(-400, 400), wr=st.floats(-400, 400), vx=st.floats(-60, 60),
       r=st.floats(0.2, 0.4))
def test_the_mpc_slip_velocity_is_slip_velocity_scalar(wl, wr, vx, r):
    """With only the left error gain the step is ``-k3 (y_L - r_L)``; with the right, ``y_R``."""
    left = MPCParams(0.0, 0.0, 0.0, 1.0, 0.0)
    right = MPCParams(0.0, 0.0, 0.0, 0.0, 1.0)
    du_l = mpc_update(MPCState(), wl, wr, vx, 0.0, 0.0, r, left)
    du_r = mpc_update(MPCState(), wl, wr, vx, 0.0, 0.0, r, right)
    assert du_l == -slip_velocity_scalar(wl, vx, r) and du_r == -slip_velocity_scalar(wr, vx, r)


@given(vx=st.floats(5.5, 80.0), steer=st.floats(-0.3, 0.3))
def test_the_stability_layer_uses_yaw_rate_reference(vx, steer):
    """Above v_min (5 m/s), from a zero state one sample moves the lagged reference by
    ``lag * r_ref``; the loss metric (``yaw_rate_error_max``) calls yaw_rate_reference itself."""
    s = StabilityState()
    stability_update(s, vx, 0.0, 0.0, steer, 0.0, 0.0, _STAB)
    assert s.r_ref == _STAB.lag * yaw_rate_reference(vx, steer, _STAB.wheelbase, _STAB.understeer)
