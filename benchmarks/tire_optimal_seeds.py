"""The fitted optimal slip over noise seeds: `wheelslip tire fit`'s longitudinal stages on a
synthetic rig grid of a known tire, the error of the fitted optimal slip against the truth.

A rig grid of the true tire (load levels as factors of its FNOMIN; kappa sweeps at several slip
angles, alpha sweeps at five slips), normal noise of 2 % of the peak |F| at each load per
channel, is fitted from the start tire (``slick``: the packaged slick, as `tire fit` does by
default; ``truth``: the true tire itself, the bound the noise sets). The error of the fitted
optimal slip (driving, alpha 0) is taken at 13 loads 0.5-2 FNOMIN and road friction 0.4, 0.7,
1.0; per seed the worst error, where it is, the fit time and the Fx RMS against the truth (% of
the peak). Only the Fx stages run (``fx0, fx, fxall``): Fx does not depend on the lateral
coefficients, and the lateral stages take most of a whole fit's time. Usage::

    python benchmarks/tire_optimal_seeds.py --truth mf61 --grid four --start slick --seeds 0:20
    python benchmarks/tire_optimal_seeds.py --truth mf52 --grid three --start truth --json

Truths: ``mf61``, ``mf52``, ``book`` (MFeval's public samples MagicFormula61_Paramerters,
MagicFormula52_Paramerters, PacejkaBook_Defaults, from $WHEELSLIP_SHARED_TIRES or
/work/shared/tires), ``slick`` (the packaged tire). About 2 s per seed on a quiet core.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np

from wheelslip.tire import load, load_default
from wheelslip.tire import tested as T
from wheelslip.tire.fit import fit_tire
from wheelslip.tire.magic_formula import MagicFormula52
from wheelslip.tire.measured import Measurements
from wheelslip.tire.optimal import optimal_slip

SHARED = Path(os.environ.get("WHEELSLIP_SHARED_TIRES", "/work/shared/tires"))
TRUTHS = {"mf61": "MagicFormula61_Paramerters.tir", "mf52": "MagicFormula52_Paramerters.tir",
          "book": "PacejkaBook_Defaults.tir", "slick": None}
#: load factors, kappa sweep (from, to, n), slip angles of the kappa sweeps (deg)
GRIDS = {
    "four": ((0.5, 1.0, 1.5, 2.0), (-0.3, 0.3, 51), (-6, -3, -1, 0, 1, 3, 6)),
    "three": ((0.5, 1.25, 2.0), (-0.3, 0.3, 51), (-6, -3, -1, 0, 1, 3, 6)),
    "narrow": ((0.5, 1.0, 1.5, 2.0), (-0.2, 0.2, 31), (-4, 0, 4)),
}
LOADS = np.linspace(0.5, 2.0, 13)
MUS = (0.4, 0.7, 1.0)
STAGES = ("fx0", "fx", "fxall")


def tire_of(name: str) -> MagicFormula52:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_default() if TRUTHS[name] is None else load(SHARED / TRUTHS[name])


def rig_grid(truth: MagicFormula52, grid: str, seed: int, noise: float = 0.02):
    """(data, exact forces): the grid's sweeps of ``truth`` with ``noise`` x the peak |F| of
    each load, per channel; alpha sweeps -12..12 deg (49) at kappa 0, +-0.05, +-0.1."""
    factors, (k0, k1, nk), angles = GRIDS[grid]
    loads = truth["FNOMIN"] * np.array(factors)
    rows = []
    for fz in loads:
        for a in np.radians(angles):
            rows += [(fz, k, a) for k in np.linspace(k0, k1, nk)]
        for k in (0.0, -0.1, -0.05, 0.05, 0.1):
            rows += [(fz, k, a) for a in np.radians(np.linspace(-12.0, 12.0, 49))]
    fz, kap, alp = (np.array(c) for c in zip(*rows, strict=True))
    n = fz.size
    exact = truth.forces(fz, kap, alp, 0.0, 20.0)
    rng = np.random.default_rng(seed)
    noisy = {}
    for f in ("fx", "fy"):
        c = getattr(exact, f)
        peak = np.array([np.max(np.abs(c[fz == L])) for L in loads])
        noisy[f] = c + noise * peak[np.searchsorted(loads, fz)] * rng.standard_normal(n)
    data = Measurements(fz, kap, alp, np.zeros(n), np.full(n, 20.0), np.full(n, np.nan),
                        noisy["fx"], noisy["fy"], "rig")
    return data, exact


def one_seed(truth_name: str, grid: str, start: str, seed: int) -> dict:
    truth = tire_of(truth_name)
    data, exact = rig_grid(truth, grid, seed)
    s0 = truth if start == "truth" else tire_of(start)
    t0 = time.perf_counter()
    tested = T.tested_tire(s0, data)
    res = fit_tire(tested.tire, tested.data, stages=STAGES)
    seconds = time.perf_counter() - t0
    loads = truth["FNOMIN"] * LOADS
    err = np.array([optimal_slip(res.tire, loads, mu).kappa_iso
                    - optimal_slip(truth, loads, mu).kappa_iso for mu in MUS])
    i, j = np.unravel_index(np.argmax(np.abs(err)), err.shape)
    fx = res.tire.forces(data.fz, data.kappa, data.alpha, data.gamma, data.vx).fx
    return {"seed": seed, "worst_pp": float(100 * np.abs(err).max()), "mu": MUS[i],
            "load_fnomin": float(LOADS[j]), "seconds": seconds,
            "fx_rms_pct": float(100 * np.sqrt(np.mean((fx - exact.fx) ** 2))
                                / np.max(np.abs(exact.fx))),
            "PKX2": res.tire["PKX2"], "PKX3": res.tire["PKX3"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truth", choices=sorted(TRUTHS), default="mf61")
    ap.add_argument("--grid", choices=sorted(GRIDS), default="four")
    ap.add_argument("--start", choices=["truth", *sorted(TRUTHS)], default="slick")
    ap.add_argument("--seeds", default="0:20", help="first:last (exclusive)")
    ap.add_argument("--json", action="store_true", help="one JSON line per seed")
    a = ap.parse_args()
    lo, hi = (int(v) for v in a.seeds.split(":"))
    rows = []
    for seed in range(lo, hi):
        r = one_seed(a.truth, a.grid, a.start, seed)
        rows.append(r)
        print(json.dumps(r) if a.json else
              f"seed {seed:3d}: worst {r['worst_pp']:.3f} pp (mu {r['mu']}, "
              f"{r['load_fnomin']:.3g} FNOMIN), {r['seconds']:.1f} s, Fx RMS "
              f"{r['fx_rms_pct']:.2f} %", flush=True)
    w = np.array([r["worst_pp"] for r in rows])
    t = np.array([r["seconds"] for r in rows])
    print(f"{a.truth} on the {a.grid} grid from {a.start}: {int(np.sum(w < 0.2))} of {w.size} "
          f"seeds within 0.2 pp everywhere, worst {w.min():.3f}-{w.max():.3f} pp (median "
          f"{np.median(w):.3f}); {np.median(t):.1f} s median, {t.max():.1f} s worst; Fx RMS "
          f"at most {max(r['fx_rms_pct'] for r in rows):.2f} % of the peak")


if __name__ == "__main__":
    main()
