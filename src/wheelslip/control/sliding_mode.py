"""Sliding-mode search of the optimal slip, the estimator of the paper's baseline [will1998sliding].

Equations (Drakunov, Ozguner, Dix, Ashrafi, "ABS control using optimum search via sliding modes",
IEEE Trans. Control Systems Technology 3(1), 1995; used with a PID slip loop by Will, Hui and Zak,
"Sliding mode wheel slip controller for an antilock braking system", Int. J. Vehicle Design, 1998)::

    s         = y - rho(t)                         switching variable
    d rho/dt  = rho_rate > 0                       ramping target
    d kappa/dt = U0 sign(sin(pi s / alpha))        reference rate

``y`` is the performance to maximise: ``a_x`` in traction and ``-a_x`` in braking (m/s^2). On the
rising side of the force-slip curve (dy/dkappa > 0) the surfaces ``s = (2j+1) alpha`` attract when
``U0 |dy/dkappa| > rho_rate``: ``y`` then follows the ramp, so kappa climbs; on the falling side the
surfaces ``s = 2j alpha`` attract and kappa decreases; near the peak ``U0 |dy/dkappa| < rho_rate``,
no surface holds and kappa chatters around the maximum. ``rho`` is reset to ``y`` (and ``kappa``
to ``kappa_init``) at the start of each traction or braking event. Discretised with forward Euler;
``kappa`` is saturated to [kappa_min, kappa_max]. This implementation is written from the
equations above, not from either paper's code (none is public).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from .params import from_config, param
from .state import reset_from
from .supervisor import INT32_MAX

#: True only in the float build of the exported C (:mod:`wheelslip.codegen.translate` maps it to
#: ``WS_FLOAT_BUILD``): code under ``if FLOAT_BUILD:`` is the float build's exact rounding rule.
FLOAT_BUILD = False


@dataclass(slots=True)
class SMCParams:
    """Run-time parameters (compiled from SMCConfig and Ts; :mod:`.params`)."""

    C_PREFIX: ClassVar[str] = "SMC_"
    Ts: float = param("sample time (s)")
    U0: float = param("reference slip rate (1/s)", cfg="smc.U0")
    pi_over_alpha: float = param("pi / surface spacing (s^2/m)")
    rho_rate: float = param(cfg="smc.rho_rate")
    kappa_min: float = param(cfg="smc.kappa_min", c=None)  # the C setters' s->kappa_min
    kappa_max: float = param(cfg="smc.kappa_max", c=None)
    kappa_init: float = param("SMC estimate after reset (-)", cfg="smc.kappa_init")


@dataclass(slots=True)
class SMCState:
    rho: float = 0.0  #: ramp rho (m/s^2)
    rho0: float = 0.0  #: rho at the start of the event (m/s^2)
    n: int = 0  #: samples since the start of the event
    kappa_hat: float = reset_from("kappa_init", 0.03)  #: estimate (-)
    s: float = 0.0  #: switching variable (m/s^2)


def smc_params(cfg, Ts: float) -> SMCParams:
    return from_config(SMCParams, {"smc": cfg}, Ts=Ts, pi_over_alpha=math.pi / cfg.alpha)


def smc_reset(state: SMCState, y: float, p: SMCParams) -> None:
    """Start of a traction or braking event: ``rho = y``, ``kappa = kappa_init``."""
    state.rho = y
    state.rho0 = y
    state.n = 0
    state.kappa_hat = p.kappa_init
    state.s = 0.0


def smc_update(state: SMCState, y: float, p: SMCParams) -> float:
    """One sample; returns the slip reference magnitude (-)."""
    s = y - state.rho
    state.s = s
    sw = math.sin(p.pi_over_alpha * s)
    k = state.kappa_hat + (p.Ts * p.U0 if sw > 0.0 else (-p.Ts * p.U0 if sw < 0.0 else 0.0))
    state.kappa_hat = p.kappa_min if k < p.kappa_min else (p.kappa_max if k > p.kappa_max else k)
    if state.n < INT32_MAX:
        state.n += 1
    if FLOAT_BUILD:  # rho0 + n Ts rho_rate: a float sum of Ts rho_rate would drift by ~n ulp(rho)
        # and shift the switching surfaces (0.15 m/s^2 after 100 s); this is within one rounding
        state.rho = state.rho0 + state.n * (p.Ts * p.rho_rate)
    else:
        state.rho += p.Ts * p.rho_rate
    return state.kappa_hat
