"""The optimal-slip figure of ``wheelslip tire fit``: ``fit_optimum.png`` in the report.

One column per load level: on top Fx over kappa at alpha = 0 (the measured points as dots, the
fitted tire's curve as a line, the driving optimal slip as a vertical line with its 95 % band
shaded, and an inset zoomed on the peak, where the band is a few pixels wide at full scale);
below, if the data have lateral sweeps at kappa = 0, Fy over the slip angle with the fitted
curve and the slip angle of peak |Fy| marked. Only the points at camber 0 (the camber level
nearest 0) and, with several pressures, at the tire's INFLPRES are drawn: the conditions the
optimum is computed for (:class:`~wheelslip.tire.fitreport.LoadOptimum`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .fit import LOAD_LEVEL_TOL, MIN_SWEEP, PURE_TOL, level_index
from .magic_formula import MagicFormula52
from .measured import Measurements

#: Half-width of the inset around the optimum: kappa (-) and a fraction of the peak Fx.
INSET_KAPPA = 0.03
INSET_FORCE = 0.04


def _nominal(tire: MagicFormula52, m: Measurements) -> np.ndarray:
    """Points at the camber level nearest 0 and (several pressures) the tire's INFLPRES."""
    lev, cent = level_index(m.gamma, 1e-3)
    sel = lev == int(np.argmin(np.abs(cent)))
    if not np.all(np.isnan(m.pressure)) and "INFLPRES" in tire.coefficients:
        near = np.abs(m.pressure - tire["INFLPRES"]) <= 2000.0
        if np.any(sel & near):
            sel &= near
    return sel


def plot_optimum(
    tire: MagicFormula52, m: Measurements, optimum: Sequence, out: Path
) -> Path | None:
    """Write ``out / fit_optimum.png`` (module docstring); ``optimum`` the report's
    :class:`~wheelslip.tire.fitreport.LoadOptimum` per load level. None if there is no Fx."""
    if m.fx is None or not optimum:
        return None
    from ..canvas import new_figure, tight_layout

    base = _nominal(tire, m)
    lev, centres = level_index(m.fz, LOAD_LEVEL_TOL * tire["FNOMIN"])
    vx = float(np.median(m.vx))
    pure_y = base & (np.abs(m.kappa) <= PURE_TOL)
    lateral = m.fy is not None and len(level_index(m.alpha[pure_y], 1e-4)[1]) >= MIN_SWEEP
    n = len(optimum)
    nrow = 2 if lateral else 1
    fig = new_figure((3.6 * n, 3.3 * nrow))
    axes = fig.subplots(nrow, n, squeeze=False)
    for j, o in enumerate(optimum):
        at = lev == int(np.argmin(np.abs(centres - o.fz)))
        ax = axes[0, j]
        sel = at & base & (np.abs(m.alpha) <= PURE_TOL)
        k = m.kappa[sel]
        grid = np.linspace(min(k.min(), -0.05), max(k.max(), 2.0 * o.kappa_opt), 401)
        f = tire.forces(np.full(grid.size, o.fz), grid, 0.0, 0.0, vx).fx
        lo, hi = o.kappa_opt - o.band, o.kappa_opt + o.band
        for a in (ax, ax.inset_axes((0.52, 0.08, 0.45, 0.42))):
            a.plot(k, m.fx[sel], ".", ms=3, color="0.45", label="measured (alpha 0)")
            a.plot(grid, f, "-", color="C0", lw=1.2, label=f"fitted MF {tire.version}")
            if math.isfinite(o.band):
                a.axvspan(lo, hi, color="C3", alpha=0.25, lw=0, label="95 % band")
            a.axvline(o.kappa_opt, color="C3", lw=1.0,
                      label=f"optimal slip {100 * o.kappa_opt:.2f} %")
            a.plot([o.kappa_opt], [o.fx_peak], "o", color="C3", ms=4)
            a.grid(alpha=0.3)
        inset = ax.child_axes[-1]
        inset.set_xlim(o.kappa_opt - INSET_KAPPA, o.kappa_opt + INSET_KAPPA)
        inset.set_ylim(o.fx_peak * (1.0 - INSET_FORCE), o.fx_peak * (1.0 + 0.4 * INSET_FORCE))
        inset.tick_params(labelsize=6)
        inset.set_title("peak, zoomed", fontsize=6, pad=2)
        band = f" +- {100 * o.band:.2f} pp" if math.isfinite(o.band) else ""
        ax.set_title(f"Fz {o.fz:.0f} N: optimal slip {100 * o.kappa_opt:.2f} %{band}",
                     fontsize=8)
        ax.set_xlabel("kappa (-), ISO, alpha = 0", fontsize=8)
        ax.set_ylabel("Fx (N)", fontsize=8)
        ax.tick_params(labelsize=7)
        if j == 0:
            ax.legend(fontsize=6, loc="upper left")
        if lateral and m.fy is not None:
            ay = axes[1, j]
            sel = at & pure_y
            a_deg = np.degrees(m.alpha[sel])
            g = np.radians(np.linspace(a_deg.min(), a_deg.max(), 241))
            fy = tire.forces(np.full(g.size, o.fz), 0.0, g, 0.0, vx).fy
            ay.plot(a_deg, m.fy[sel], ".", ms=3, color="0.45", label="measured (kappa 0)")
            ay.plot(np.degrees(g), fy, "-", color="C0", lw=1.2, label=f"fitted MF {tire.version}")
            i = int(np.argmax(np.abs(fy) * (g > 0)))
            ay.axvline(math.degrees(g[i]), color="C2", lw=1.0,
                       label=f"peak |Fy| at {math.degrees(g[i]):.1f} deg")
            ay.set_xlabel("slip angle alpha (deg), ISO-W, kappa = 0", fontsize=8)
            ay.set_ylabel("Fy (N)", fontsize=8)
            ay.set_title(f"Fz {o.fz:.0f} N: lateral", fontsize=8)
            ay.grid(alpha=0.3)
            ay.tick_params(labelsize=7)
            ay.legend(fontsize=6, loc="best")
    fig.suptitle("Optimal slip per load: data, fitted curve, optimum with its 95 % band "
                 "(driving, camber 0, road friction 1)", fontsize=9)
    tight_layout(fig)
    path = out / "fit_optimum.png"
    fig.savefig(path, dpi=110)
    return path
