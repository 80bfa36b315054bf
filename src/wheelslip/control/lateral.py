"""Lateral-acceleration map of the slip reference (paper section 'Extremum Seeking Control')::

    |a_y| > a_0        ->  kappa_ref = 0
    |a_y| < a_kappa    ->  kappa_ref = kappa_hat
    otherwise          ->  kappa_ref = (a_0 - |a_y|) / (a_0 - a_kappa) * kappa_hat

``a_kappa`` and ``a_0`` (m/s^2) may change between any two steps (the driver's rotary switch); see
:meth:`wheelslip.control.stack.SlipControlStack.set_lateral_map`.
"""

from __future__ import annotations

from ..errors import ControllerError
from ..rules import check_lateral_order


def lateral_scale(ay: float, a_kappa: float, a_0: float) -> float:
    """Scale factor in [0, 1] applied to the slip reference magnitude for lateral accel ``ay``."""
    a = ay if ay >= 0.0 else -ay
    if a >= a_0:
        return 0.0
    if a <= a_kappa:
        return 1.0
    return (a_0 - a) / (a_0 - a_kappa)


def lateral_map(kappa_hat: float, ay: float, a_kappa: float, a_0: float) -> float:
    """The paper's piecewise-affine map: slip reference (-) from ``kappa_hat``, ``ay`` (m/s^2)."""
    return lateral_scale(ay, a_kappa, a_0) * kappa_hat


def check_lateral(a_kappa: float, a_0: float) -> None:
    """Raise ControllerError unless ``0 <= a_kappa < a_0`` (both finite,
    :func:`wheelslip.rules.check_lateral_order`)."""
    try:
        check_lateral_order(a_kappa, a_0)
    except ValueError as err:
        raise ControllerError(str(err)) from None
