"""The report of ``wheelslip tire fit``: RMS per channel and load, data beside fitted curves.

:func:`fit_report` computes the numbers (RMS of fitted minus measured force per load level,
also as a percentage of the largest measured |force| at that load); :func:`write_fit_report`
writes ``fit_report.md``, ``fit_report.json`` and the PNGs: one figure per kind of sweep
(``fit_fx_kappa.png``: Fx over kappa at each slip angle, ``fit_fy_kappa.png``: Fy over kappa,
``fit_fy_alpha.png``: Fy over alpha at each slip), one panel per load and camber (and pressure),
measured points as dots and the fitted tire's curve through the same conditions as a line, and
``fit_optimum.png`` (:mod:`~wheelslip.tire.optfigure`): per load, the optimal slip with its band
on the data and the fitted curve. With the rig filter's report, what it dropped.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import coefficients as C
from .fit import (
    LOAD_LEVEL_TOL,
    MIN_SWEEP,
    PURE_TOL,
    FitResult,
    MeasuredPoints,
    _level_weights,
    level_index,
    predict,
)
from .magic_formula import MagicFormula52
from .measured import Measurements
from .rigfilter import FilterReport

#: Levels of the swept-over variable (rad for alpha, - for kappa) closer than this are one.
SLIP_LEVEL_TOL = {"alpha": 2e-3, "kappa": 2e-3}
#: Most curves drawn per panel (the most populated sweeps).
MAX_CURVES = 8


@dataclass(frozen=True)
class LoadRMS:
    """RMS of fitted minus measured force at one load level (N; % of the peak |F| there)."""

    fz: float
    n_points: int
    fx_rms: float | None
    fx_pct: float | None
    fy_rms: float | None
    fy_pct: float | None


@dataclass(frozen=True)
class LoadOptimum:
    """The fitted tire's optimal slip at one load (alpha = 0, camber 0, road friction 1):
    driving ``kappa_opt`` (-, ISO) and its 95 % band ``+- band`` (-) from the pure
    longitudinal fit's Jacobian, NaN if that cannot be computed."""

    fz: float
    kappa_opt: float
    band: float
    fx_peak: float


@dataclass(frozen=True)
class FitReport:
    """Per-load and overall RMS of a fit; the peaks are the largest measured |F| (N)."""

    loads: list[LoadRMS]
    overall: LoadRMS
    n_loads: int
    n_cambers: int
    optimum: list[LoadOptimum] = field(default_factory=list)


def _rms_pct(model, meas) -> tuple[float | None, float | None]:
    if meas is None or meas.size == 0:
        return None, None
    rms = float(np.sqrt(np.mean((model - meas) ** 2)))
    peak = float(np.max(np.abs(meas)))
    return rms, (100.0 * rms / peak if peak > 0.0 else math.nan)


def _model(tire: MagicFormula52, m: Measurements) -> tuple[np.ndarray, np.ndarray]:
    """Fitted Fx, Fy (N) at the measured points (each point at its own pressure)."""
    return predict(tire.packed, m)


def optimum_band(
    tire: MagicFormula52, data: Measurements, keys: list[str], fz: np.ndarray,
    vx: float = 20.0, pure_only: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Driving optimal slip of ``tire`` at loads ``fz`` (alpha 0, camber 0, mu 1), its 95 %
    band and the peak Fx: the band is 1.96 standard deviations from the linearised covariance
    ``s^2 (J^T J)^-1`` of the longitudinal coefficients ``keys`` on the points at alpha = 0
    (``pure_only``) or on every point, ``J`` their central-difference Jacobian, ``s^2`` the
    residual variance, and the gradient of the optimum over the coefficients (central
    differences)."""
    from .optimal import optimal_slip

    opt = optimal_slip(tire, fz, vx=vx)
    k0, f0 = np.asarray(opt.kappa_iso, dtype=float), np.asarray(opt.fx_peak, dtype=float)
    band = np.full(k0.shape, np.nan)
    sub = data.subset(np.abs(data.alpha) <= PURE_TOL) if pure_only else data
    if data.fx is None or not keys or len(sub) <= len(keys):
        return k0, band, f0
    assert sub.fx is not None
    idx = [C.NAMES.index(k) for k in keys]
    p0 = np.array(tire.packed, dtype=float)
    # the tire and each coefficient's plus and minus steps, in one kernel call
    steps = np.repeat(p0[None, :], 1 + 2 * len(idx), axis=0)
    hs = [1e-4 * max(abs(p0[i]), 1e-2) for i in idx]
    for j, (i, h) in enumerate(zip(idx, hs, strict=True)):
        steps[1 + 2 * j, i] += h
        steps[2 + 2 * j, i] -= h
    fx = MeasuredPoints(sub).predict(steps)[0]
    r0 = fx[0] - sub.fx
    jac = np.empty((len(sub), len(keys)))
    grad = np.empty((k0.size, len(keys)))
    for j, (i, h) in enumerate(zip(idx, hs, strict=True)):
        plus, minus = steps[1 + 2 * j, i], steps[2 + 2 * j, i]
        jac[:, j] = (fx[1 + 2 * j] - fx[2 + 2 * j]) / (2 * h)
        kp = optimal_slip(tire.with_coefficients(**{keys[j]: plus}), fz, vx=vx).kappa_iso
        km = optimal_slip(tire.with_coefficients(**{keys[j]: minus}), fz, vx=vx).kappa_iso
        grad[:, j] = (np.asarray(kp) - np.asarray(km)) / (2 * h)
    # the fit's weights (each load level's noise): the covariance of the weighted fit
    w = _level_weights(r0, sub, tire)
    if w is not None:
        r0, jac = r0 * w, jac * w[:, None]
    s2 = float(r0 @ r0) / (len(sub) - len(keys))
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    var = np.einsum("ij,jk,ik->i", grad, cov, grad)
    band = 1.96 * np.sqrt(np.clip(var, 0.0, None))
    return k0, band, f0


def fit_report(
    tire: MagicFormula52, data: Measurements, fx_keys: list[str] | None = None,
    pure_only: bool = True,
) -> FitReport:
    """RMS of ``tire`` against ``data`` per load level and overall; with ``fx_keys`` (the
    longitudinal coefficients fitted last: stage fxall's on every point, else fx0's on the
    points at alpha = 0, ``pure_only``) the optimal slip per load level and its band."""
    fx, fy = _model(tire, data)
    lev, centres = level_index(data.fz, LOAD_LEVEL_TOL * tire["FNOMIN"])
    rows = []
    for i, c in enumerate(centres):
        s = lev == i
        cx = _rms_pct(fx[s], None if data.fx is None else data.fx[s])
        cy = _rms_pct(fy[s], None if data.fy is None else data.fy[s])
        rows.append(LoadRMS(float(c), int(s.sum()), *cx, *cy))
    ox = _rms_pct(fx, data.fx)
    oy = _rms_pct(fy, data.fy)
    n_cam = len(level_index(data.gamma, 1e-3)[1])
    optimum = []
    if fx_keys is not None and data.fx is not None:
        k, b, f = optimum_band(tire, data, fx_keys, centres, float(np.median(data.vx)),
                               pure_only)
        optimum = [LoadOptimum(float(c), float(k[i]), float(b[i]), float(f[i]))
                   for i, c in enumerate(centres)]
    return FitReport(rows, LoadRMS(float(np.mean(data.fz)), len(data), *ox, *oy), len(rows), n_cam,
                     optimum)


def summary_line(res: FitResult, rep: FitReport, out: Path | str) -> str:
    """One line: version, points, loads, RMS per channel (N and % of peak), time, file."""
    parts = []
    for f in ("fx", "fy"):
        rms, pct = getattr(rep.overall, f"{f}_rms"), getattr(rep.overall, f"{f}_pct")
        if rms is not None:
            parts.append(f"{f.capitalize()} RMS {rms:.0f} N ({pct:.2f} % of peak)")
    n_und = sum(len(v) for v in res.undetermined.values())
    und = f"; {n_und} coefficients not determined (start values kept)" if n_und else ""
    return (
        f"MF {res.tire.version} fit of {rep.overall.n_points} points ({rep.n_loads} loads, "
        f"{rep.n_cambers} cambers) in {res.seconds:.1f} s: {', '.join(parts)}{und} -> {out}"
    )


def to_markdown(
    res: FitResult, rep: FitReport, out: Path | str, figures: list[str],
    filtered: FilterReport | None = None,
) -> str:
    """The fit report as markdown (figures by file name)."""
    lines = [f"# Tire fit: MF {res.tire.version}", "", summary_line(res, rep, out), ""]
    if filtered is not None:
        lines += ["## Rig filter (samples dropped before the fit)", "", filtered.line() + ".", ""]
    lines += ["## Stages", "", "| stage | points | coefficients | RMS before (N) | RMS after (N) "
              "| evaluations | s |", "|---|---|---|---|---|---|---|"]
    for s in res.stages:
        lines.append(
            f"| {s.name} | {s.n_points} | {len(s.coefficients)} | {s.rms_before:.1f} | "
            f"{s.rms_after:.1f} | {s.nfev} | {s.seconds:.1f} |"
        )
    lines += [""]
    if res.skipped:
        lines += ["Skipped: " + "; ".join(res.skipped) + ".", ""]
    lines += ["## Coefficients the data could not determine (start values kept)", ""]
    if res.undetermined:
        lines += [f"* {why}: {', '.join(keys)}" for why, keys in res.undetermined.items()]
    else:
        lines += ["none"]

    def cell(rms, pct):
        return "-" if rms is None else f"{rms:.1f} ({pct:.2f} %)"

    lines += ["", "## RMS of fitted minus measured force (N, % of the peak |F| at that load)", "",
              "| Fz (N) | points | Fx | Fy |", "|---|---|---|---|"]
    for r in [*rep.loads, rep.overall]:
        name = "all" if r is rep.overall else f"{r.fz:.0f}"
        lines.append(f"| {name} | {r.n_points} | {cell(r.fx_rms, r.fx_pct)} | "
                     f"{cell(r.fy_rms, r.fy_pct)} |")
    if rep.optimum:
        lines += ["", "## Optimal slip (driving, alpha 0, road friction 1; 95 % band from the "
                  "longitudinal fit's Jacobian)", "",
                  "| Fz (N) | optimal slip (%) | band (+- pp) | peak Fx (N) |", "|---|---|---|---|"]
        lines += [f"| {o.fz:.0f} | {100 * o.kappa_opt:.2f} | {100 * o.band:.2f} | "
                  f"{o.fx_peak:.0f} |" for o in rep.optimum]
    if figures:
        lines += ["", "## Data (dots) and fitted curves (lines); the optimal slip per load", ""]
        lines += [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


def _panels(tire: MagicFormula52, m: Measurements) -> list[tuple[str, np.ndarray]]:
    """(title, mask) per load x camber (x pressure) level with points."""
    lf, fc = level_index(m.fz, LOAD_LEVEL_TOL * tire["FNOMIN"])
    lg, gc = level_index(m.gamma, 1e-3)
    pres = np.where(np.isnan(m.pressure), -1.0, m.pressure)
    lp, pc = level_index(pres, 100.0)
    out = []
    for i, f in enumerate(fc):
        for j, g in enumerate(gc):
            for k, p in enumerate(pc):
                mask = (lf == i) & (lg == j) & (lp == k)
                if mask.any():
                    t = f"Fz {f:.0f} N, camber {math.degrees(g):.1f} deg"
                    out.append(
                        (t + (f", {p / 1e3:.0f} kPa" if p > 0 and len(pc) > 1 else ""), mask)
                    )
    return out


def _sweeps(m: Measurements, mask: np.ndarray, over: str) -> list[tuple[float, np.ndarray]]:
    """Sweeps over ``over`` ('kappa' or 'alpha') within ``mask``: (level of the other, mask)."""
    other = "alpha" if over == "kappa" else "kappa"
    lev, centres = level_index(getattr(m, other)[mask], SLIP_LEVEL_TOL[other])
    idx = np.flatnonzero(mask)
    found = []
    for i, c in enumerate(centres):
        sel = np.zeros(len(m), dtype=bool)
        sel[idx[lev == i]] = True
        if len(level_index(getattr(m, over)[sel], 1e-4)[1]) >= MIN_SWEEP:
            found.append((float(c), sel))
    found.sort(key=lambda t: -int(t[1].sum()))
    return sorted(found[:MAX_CURVES], key=lambda t: t[0])


def plot_fit(tire: MagicFormula52, m: Measurements, out: Path) -> list[Path]:
    """The PNGs of the module docstring that the data have sweeps for."""
    from ..canvas import new_figure, tight_layout

    panels = _panels(tire, m)
    loads = sorted({t.split(",")[0] for t, _ in panels}, key=lambda s: float(s.split()[1]))
    ncol = max(1, math.ceil(len(panels) / len(loads)))
    paths = []
    for force, over in (("fx", "kappa"), ("fy", "kappa"), ("fy", "alpha")):
        meas = getattr(m, force)
        if meas is None:
            continue
        sweeps = [(t, mask, _sweeps(m, mask, over)) for t, mask in panels]
        if not any(s for _, _, s in sweeps):
            continue
        nrow = math.ceil(len(panels) / ncol)
        fig = new_figure((4.2 * ncol, 3.0 * nrow), dpi=100)
        axes = fig.subplots(nrow, ncol, squeeze=False, sharex=True)
        for ax, (title, _mask, group) in zip(axes.flat, sweeps, strict=False):
            for level, sel in group:
                x = getattr(m, over)[sel]
                (dots,) = ax.plot(x, meas[sel], ".", ms=3)
                grid = np.linspace(x.min(), x.max(), 121)
                n = grid.size
                cond = {k: np.full(n, float(np.mean(getattr(m, k)[sel])))
                        for k in ("fz", "gamma", "vx", "kappa", "alpha")}
                cond[over] = grid
                p = m.pressure[sel]
                t = tire
                if not np.all(np.isnan(p)) and hasattr(tire, "with_pressure"):
                    t = tire.with_pressure(float(np.nanmean(p)))
                f = t.forces(cond["fz"], cond["kappa"], cond["alpha"], cond["gamma"], cond["vx"])
                other = "alpha" if over == "kappa" else "kappa"
                lab = (f"{other} {math.degrees(level):.1f} deg" if other == "alpha"
                       else f"{other} {level:.3f}")
                ax.plot(grid, getattr(f, force), "-", color=dots.get_color(), lw=1, label=lab)
            ax.set_title(title, fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if group and ax is axes.flat[0]:
                ax.legend(fontsize=6, loc="best")
        for ax in axes.flat[len(sweeps) :]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel(f"{over} ({'rad' if over == 'alpha' else '-'})", fontsize=8)
        for ax in axes[:, 0]:
            ax.set_ylabel(f"{force.capitalize()} (N)", fontsize=8)
        fig.suptitle(f"{force.capitalize()} over {over}: measured (dots), fitted MF "
                     f"{tire.version} (lines)", fontsize=9)
        tight_layout(fig)
        paths.append(out / f"fit_{force}_{over}.png")
        fig.savefig(paths[-1], dpi=100)
    return paths


def write_fit_report(
    res: FitResult, data: Measurements, out_dir: Path | str, tir: Path | str, plots: bool = True,
    filtered: FilterReport | None = None,
) -> tuple[FitReport, list[Path]]:
    """Write fit_report.md, fit_report.json and (``plots``) the PNGs into ``out_dir``;
    ``filtered``: what the rig filter dropped from the data (reported)."""
    from .optfigure import plot_optimum

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    done = {st.name: st.coefficients for st in res.stages}
    if "fxall" in done:
        rep = fit_report(res.tire, data, done["fxall"], pure_only=False)
    else:
        rep = fit_report(res.tire, data, done.get("fx0"))
    pngs = plot_fit(res.tire, data, out) if plots else []
    opt_png = plot_optimum(res.tire, data, rep.optimum, out) if plots else None
    if opt_png is not None:
        pngs.insert(0, opt_png)
    md = out / "fit_report.md"
    md.write_text(to_markdown(res, rep, tir, [p.name for p in pngs], filtered), encoding="utf-8")
    js = out / "fit_report.json"
    payload = {**res.to_dict(), "loads": [asdict(r) for r in rep.loads],
               "overall": asdict(rep.overall), "optimum": [asdict(o) for o in rep.optimum],
               "out": str(tir)}
    if filtered is not None:
        payload["filter"] = filtered.to_dict()
    js.write_text(json.dumps(payload, indent=2), encoding="utf-8")
    return rep, [md, js, *pngs]
