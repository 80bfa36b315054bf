"""A rig run as it comes, made from the rig grid of ``test_fit_tested.rig_case``: the grid's
sweeps in their order at 10 Hz with a time and a tread-temperature channel, a warm-up stretch
before them and a fast transition between every two sweeps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from test_fit_tested import rig_case

from wheelslip.tire.measured import Measurements

RATE = 10.0  #: samples per second
WARM_S = 12.0  #: s of warm-up: the load comes up in the first second, kappa sweeps at alpha 0
RAMP = 4  #: samples of a transition (0.4 s): load, slip and slip angle move to the next sweep
T_COLD, T_WARM = 25.0, 60.0  #: tread temperature (degC) at the start and once warm


@dataclass
class RigRun:
    """The run (``data``, with ``t`` and ``temp``), its grid alone (``clean``, the same points
    as ``rig_case``) and what each sample of the run is: 0 grid, 1 warm-up, 2 transition."""

    data: Measurements
    clean: Measurements
    kind: np.ndarray


def _boundaries(m: Measurements) -> np.ndarray:
    """Indices i where a new sweep starts at i + 1 (the load changes, or kappa and alpha both)."""
    d_fz = np.diff(m.fz) != 0.0
    both = (np.diff(m.kappa) != 0.0) & (np.diff(m.alpha) != 0.0)
    return np.flatnonzero(d_fz | both)


def rig_run(truth, seed: int = 0, noise: float = 0.02) -> RigRun:
    """The run of ``truth``'s grid (module docstring). Warm-up: the tread heats linearly from
    T_COLD to T_WARM, the friction (LMUX, LMUY) from 0.75 to 1 with it. Transitions: the
    forces lag, holding the last sweep point's (a tire that has not responded yet). Noise:
    ``noise`` x the peak |F| of the load level, as in the grid."""
    clean, _ = rig_case(truth, noise=noise, seed=seed)
    rng = np.random.default_rng(1000 + seed)
    cols = {k: [] for k in ("fz", "kappa", "alpha", "fx", "fy", "kind")}
    fz0 = float(clean.fz[0])
    peak = {f: float(np.max(np.abs(getattr(clean, f)[clean.fz == fz0]))) for f in ("fx", "fy")}

    def add(fz, kappa, alpha, fx, fy, kind):
        n = np.size(fz)
        for k, v in (("fz", fz), ("kappa", kappa), ("alpha", alpha), ("kind", kind)):
            cols[k].append(np.broadcast_to(np.asarray(v, dtype=float), (n,)))
        for k, v in (("fx", fx), ("fy", fy)):
            scale = noise * peak[k] * np.asarray(fz) / fz0
            cols[k].append(np.asarray(v, dtype=float) + scale * rng.standard_normal(n))

    # warm-up: load up in 1 s, then kappa sweeping at alpha 0 on a cold (low-friction) tread
    n_w = int(WARM_S * RATE)
    tw = np.arange(n_w) / RATE
    fz_w = np.minimum(fz0, fz0 * (0.1 + 0.9 * tw))
    k_w = 0.15 * np.sin(2.0 * np.pi * tw / 4.0)
    heat = tw / WARM_S
    mu = np.round(0.75 + 0.25 * heat, 2)
    fx_w, fy_w = np.empty(n_w), np.empty(n_w)
    for v in np.unique(mu):
        s = mu == v
        f = truth.with_coefficients(LMUX=v, LMUY=v).forces(fz_w[s], k_w[s], 0.0, 0.0, 20.0)
        fx_w[s], fy_w[s] = f.fx, f.fy
    add(fz_w, k_w, 0.0, fx_w, fy_w, 1.0)
    temp_w = T_COLD + (T_WARM - T_COLD) * heat
    # the grid with a lagging transition after every sweep but the last
    ends = _boundaries(clean)
    start = 0
    exact = truth.forces(clean.fz, clean.kappa, clean.alpha, 0.0, 20.0)
    for e in [*ends, len(clean) - 1]:
        sl = slice(start, e + 1)
        cols["fz"].append(clean.fz[sl])
        cols["kappa"].append(clean.kappa[sl])
        cols["alpha"].append(clean.alpha[sl])
        cols["fx"].append(clean.fx[sl])
        cols["fy"].append(clean.fy[sl])
        cols["kind"].append(np.zeros(e + 1 - start))
        if e < len(clean) - 1:
            w = np.arange(1, RAMP + 1) / (RAMP + 1)
            ramp = {q: getattr(clean, q)[e] + w * (getattr(clean, q)[e + 1] - getattr(clean, q)[e])
                    for q in ("fz", "kappa", "alpha")}
            add(ramp["fz"], ramp["kappa"], ramp["alpha"], np.full(RAMP, exact.fx[e]),
                np.full(RAMP, exact.fy[e]), 2.0)
        start = e + 1
    c = {k: np.concatenate(v) for k, v in cols.items()}
    n = c["fz"].size
    kind = c["kind"].astype(int)
    temp = np.concatenate([temp_w, T_WARM + rng.standard_normal(n - n_w)])
    data = Measurements(c["fz"], c["kappa"], c["alpha"], np.zeros(n), np.full(n, 20.0),
                        np.full(n, np.nan), c["fx"], c["fy"], "rig run", t=np.arange(n) / RATE,
                        temp=temp)
    return RigRun(data, clean, kind)
