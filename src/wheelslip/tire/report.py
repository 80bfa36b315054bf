"""A tire's characteristic numbers and curves: ``wheelslip tire report FILE``.

:func:`tire_report` evaluates a tire (any version) at a few loads: peak friction, slip and
cornering stiffness, the slip of peak Fx (driving and braking, by
:func:`~wheelslip.tire.optimal_slip`), the peak lateral force and its slip angle, relaxation
lengths, rolling radius and rolling resistance; it checks the file's validity ranges and a few
physics signs. :func:`write_report` writes ``report.md``, ``report.json`` and the PNG curves
``fx_kappa.png``, ``fy_alpha.png``, ``combined.png``. SI units everywhere (slips as fractions)
except the Markdown, which shows slips in percent.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError
from .magic_formula import MagicFormula52
from .optimal import optimal_slip

if TYPE_CHECKING:
    from ..canvas import Painter

#: Slip angles (rad) of the lateral peak search, 0 to 0.5 rad.
_ALPHA_GRID = np.linspace(0.0, 0.5, 5001)
#: Validity-range keys of a .tir file: (low key, high key, quantity, SI unit).
_RANGES = (
    ("FZMIN", "FZMAX", "load", "N"),
    ("KPUMIN", "KPUMAX", "longitudinal slip", "-"),
    ("ALPMIN", "ALPMAX", "slip angle", "rad"),
    ("CAMMIN", "CAMMAX", "camber", "rad"),
    ("PRESMIN", "PRESMAX", "inflation pressure", "Pa"),
)


@dataclass(frozen=True)
class LoadPoint:
    """Characteristic numbers at one load ``fz`` (N), camber 0, vx = ``speed``; SI units."""

    fz: float
    mux: float  # peak friction Dx/Fz (-)
    muy: float  # peak friction Dy/Fz (-)
    kx: float  # slip stiffness (N per unit slip)
    ky: float  # cornering stiffness (N/rad), ISO-W sign
    kappa_drive: float  # ISO slip of peak driving Fx (-)
    fx_drive: float  # peak driving Fx (N)
    kappa_brake: float  # ISO slip of peak braking Fx (-), negative
    fx_brake: float  # peak braking Fx (N), negative
    alpha_peak: float  # slip angle of peak |Fy| in 0..0.5 rad (rad)
    fy_peak: float  # Fy there (N), ISO-W sign
    sigma_kappa: float  # relaxation length (m)
    sigma_alpha: float  # relaxation length (m)
    re: float  # effective rolling radius at the free-rolling speed (m)
    my: float  # rolling-resistance moment at Fx = 0 (N m)


@dataclass(frozen=True)
class TireReport:
    """Everything :func:`write_report` writes (``to_dict`` is the JSON)."""

    name: str
    version: str
    fittyp: int
    fnomin: float  # N
    r0: float  # m
    speed: float  # m/s of the evaluation
    pressure: float | None  # Pa (MF 6.x), None for MF 5.2
    loads: list[LoadPoint]
    ranges: dict[str, list[float]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def _check(fz: Sequence[float], speed: float) -> tuple[np.ndarray, float]:
    arr = np.asarray(fz, dtype=float).ravel()
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ConfigError(f"loads: expected positive finite loads in N, got {list(arr)!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ConfigError(f"speed: expected a positive speed in m/s, got {speed!r}")
    return arr, float(speed)


def _lateral_peak(tire: MagicFormula52, fz: float, speed: float) -> tuple[float, float]:
    fy = tire.forces(fz, 0.0, _ALPHA_GRID, 0.0, speed).fy
    i = int(np.argmax(np.abs(fy)))
    return float(_ALPHA_GRID[i]), float(fy[i])


def _load_point(tire: MagicFormula52, fz: float, speed: float) -> LoadPoint:
    mux, muy = tire.peak_friction(fz)
    drive = optimal_slip(tire, fz, vx=speed)
    brake = optimal_slip(tire, fz, vx=speed, braking=True)
    a_pk, fy_pk = _lateral_peak(tire, fz, speed)
    sk, sa = tire.relaxation_lengths(fz)
    re = float(tire.effective_rolling_radius(fz, speed / tire.r0))
    return LoadPoint(
        fz=float(fz), mux=float(mux), muy=float(muy), kx=float(tire.slip_stiffness(fz)),
        ky=float(tire.cornering_stiffness(fz)), kappa_drive=float(drive.kappa_iso),
        fx_drive=float(drive.fx_peak), kappa_brake=float(brake.kappa_iso),
        fx_brake=float(brake.fx_peak), alpha_peak=a_pk, fy_peak=fy_pk, sigma_kappa=float(sk),
        sigma_alpha=float(sa), re=re, my=float(tire.rolling_resistance_moment(fz, 0.0, speed)),
    )


def _ranges(tire: MagicFormula52) -> dict[str, list[float]]:
    out = {}
    for lo, hi, what, _ in _RANGES:
        a, b = tire.extra.get(lo), tire.extra.get(hi)
        if isinstance(a, float) and isinstance(b, float):
            out[what] = [a, b]
    return out


def _physics_warnings(tire: MagicFormula52, pts: list[LoadPoint], ranges: dict) -> list[str]:
    """Signs and ranges a usable tire file should satisfy; each failure one line."""
    msgs = []
    lo_hi = ranges.get("load")
    for pt in pts:
        at = f"Fz = {pt.fz:.0f} N"
        if lo_hi and not lo_hi[0] <= pt.fz <= lo_hi[1]:
            msgs.append(
                f"{at}: outside the file's load range FZMIN-FZMAX {lo_hi[0]:g}-{lo_hi[1]:g} N"
            )
        if not pt.kx > 0.0:
            msgs.append(f"{at}: slip stiffness Kx = {pt.kx:.4g} N is not positive")
        if not pt.ky < 0.0:
            msgs.append(f"{at}: cornering stiffness Ky = {pt.ky:.4g} N/rad is not negative (ISO-W)")
        if not (pt.mux > 0.0 and pt.muy > 0.0):
            msgs.append(f"{at}: peak friction mux = {pt.mux:.3g}, muy = {pt.muy:.3g} not positive")
        if not (pt.sigma_kappa > 0.0 and pt.sigma_alpha > 0.0):
            msgs.append(f"{at}: relaxation lengths not positive")
        if pt.alpha_peak >= _ALPHA_GRID[-1]:
            msgs.append(f"{at}: |Fy| still rising at 0.5 rad slip angle (no lateral peak)")
    p_range = ranges.get("inflation pressure")
    if p_range and tire.version != "5.2":
        p = tire["INFLPRES"]
        if not p_range[0] <= p <= p_range[1]:
            msgs.append(
                f"INFLPRES = {p:g} Pa outside PRESMIN-PRESMAX {p_range[0]:g}-{p_range[1]:g}"
            )
    return msgs


def tire_report(
    tire: MagicFormula52,
    loads: Sequence[float] | None = None,
    speed: float = 20.0,
    progress: Callable[[float], None] | None = None,
) -> TireReport:
    """Characteristic numbers of ``tire`` at ``loads`` (N; default 0.5, 1 and 1.5 FNOMIN) and
    speed ``speed`` (m/s), zero camber, the file's pressure (MF 6.x).

    Raises
    ------
    ConfigError
        A load that is not a positive finite number, or a speed that is not positive.
    """
    fnom = tire["FNOMIN"]
    fz, speed = _check(loads if loads is not None else [0.5 * fnom, fnom, 1.5 * fnom], speed)
    pts = []
    for i, f in enumerate(fz):
        pts.append(_load_point(tire, float(f), speed))
        if progress is not None:
            progress((i + 1) / len(fz))
    ranges = _ranges(tire)
    return TireReport(
        name=tire.name, version=tire.version, fittyp=tire.fittyp, fnomin=fnom, r0=tire.r0,
        speed=speed, pressure=None if tire.version == "5.2" else float(tire["INFLPRES"]),
        loads=pts, ranges=ranges, warnings=_physics_warnings(tire, pts, ranges),
    )


# ---- output ------------------------------------------------------------------------------
_COLUMNS = (
    ("Fz (N)", "fz", "{:.0f}", 1.0),
    ("mux", "mux", "{:.3f}", 1.0),
    ("muy", "muy", "{:.3f}", 1.0),
    ("Kx (kN)", "kx", "{:.1f}", 1e-3),
    ("Kx/Fz", None, "{:.1f}", 1.0),
    ("Ky (kN/rad)", "ky", "{:.1f}", 1e-3),
    ("kappa* drive (%)", "kappa_drive", "{:.2f}", 100.0),
    ("Fx peak (N)", "fx_drive", "{:.0f}", 1.0),
    ("kappa* brake (%)", "kappa_brake", "{:.2f}", 100.0),
    ("Fx peak brake (N)", "fx_brake", "{:.0f}", 1.0),
    ("alpha* (deg)", "alpha_peak", "{:.2f}", 180.0 / math.pi),
    ("Fy peak (N)", "fy_peak", "{:.0f}", 1.0),
    ("sigma_kappa (m)", "sigma_kappa", "{:.3f}", 1.0),
    ("sigma_alpha (m)", "sigma_alpha", "{:.3f}", 1.0),
    ("Re (m)", "re", "{:.4f}", 1.0),
    ("My (N m)", "my", "{:.2f}", 1.0),
)


def to_markdown(rep: TireReport) -> str:
    """The report as Markdown (slips in percent, angles in degrees)."""
    head = f"# Tire report: {rep.name or 'tire'}\n\n"
    head += f"MF {rep.version} (FITTYP {rep.fittyp}), FNOMIN = {rep.fnomin:g} N, "
    head += f"R0 = {rep.r0:g} m"
    if rep.pressure is not None:
        head += f", inflation pressure {rep.pressure / 1e5:.3g} bar"
    head += f"; evaluated at vx = {rep.speed:g} m/s, camber 0, road friction 1.\n\n"
    cols = [c[0] for c in _COLUMNS]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for pt in rep.loads:
        d = asdict(pt)
        cells = []
        for _, key, fmt, scale in _COLUMNS:
            val = d["kx"] / d["fz"] if key is None else d[key] * scale
            cells.append(fmt.format(val))
        lines.append("| " + " | ".join(cells) + " |")
    body = "\n".join(lines) + "\n\n"
    body += (
        "kappa* is the ISO slip of peak |Fx| (driving, braking), alpha* the slip angle of peak "
        "|Fy| (pure slip); Re at the free-rolling wheel speed, My at Fx = 0.\n"
    )
    if rep.ranges:
        body += "\nValidity ranges in the file: " + "; ".join(
            f"{k} {v[0]:g} to {v[1]:g}" for k, v in rep.ranges.items()
        ) + ".\n"
    body += "\n## Checks\n\n"
    body += "\n".join(f"- {w}" for w in rep.warnings) + "\n" if rep.warnings else "All passed.\n"
    body += "\nCurves: `fx_kappa.png`, `fy_alpha.png`, `combined.png`.\n"
    return head + body


def plot_curves(tire: MagicFormula52, rep: TireReport, out: Path,
                painter: Painter | None = None) -> list[Path]:
    """Fx(kappa), Fy(alpha) at the report's loads and Fx-Fy at constant slip angle; PNG files
    ``fx_kappa.png``, ``fy_alpha.png``, ``combined.png`` (drawn on all cores, or by
    ``painter``, a :class:`wheelslip.canvas.Painter` forked before: the curves are evaluated
    here, so its jobs need neither the tire nor numba)."""
    from ..canvas import run_parallel

    k = np.linspace(-0.5, 0.5, 801)
    a = np.linspace(-0.35, 0.35, 701)
    kk = np.linspace(-1.0, 1.0, 801)
    fx = [tire.forces(pt.fz, k, 0.0, 0.0, rep.speed).fx for pt in rep.loads]
    fy = [tire.forces(pt.fz, 0.0, a, 0.0, rep.speed).fy for pt in rep.loads]
    combined = [(alpha, tire.forces(rep.fnomin, kk, alpha, 0.0, rep.speed))
                for alpha in _COMBINED_ALPHAS]
    fxfy = [(alpha, f.fy, f.fx) for alpha, f in combined]
    jobs = [partial(_fx_kappa, k, fx, rep, out), partial(_fy_alpha, a, fy, rep, out),
            partial(_combined, fxfy, rep, out)]
    if painter is None:
        return run_parallel(jobs)
    painter.submit(jobs)
    return painter.collect()


#: Slip angles (rad) of the combined-slip curves.
_COMBINED_ALPHAS = (0.0, 0.02, 0.05, 0.1, 0.2)


def _save(fig, path: Path, legend_size: float | None = None) -> Path:
    """Grid, legend and ``path`` (PNG, cropped to the drawing) of a curve figure."""
    from ..canvas import DPI

    ax = fig.axes[0]
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=legend_size)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    return path


def _fx_kappa(k: np.ndarray, fx: list[np.ndarray], rep: TireReport, out: Path) -> Path:
    """Pure longitudinal slip: Fx (N) over kappa (%) at each load (``fx``: over the slips
    ``k``), the peaks marked."""
    from ..canvas import new_figure

    fig = new_figure((7, 4.5))
    ax = fig.subplots()
    for pt, f in zip(rep.loads, fx, strict=True):
        ax.plot(100 * k, f, label=f"Fz = {pt.fz:.0f} N")
        ax.plot(100 * pt.kappa_drive, pt.fx_drive, "k.", 100 * pt.kappa_brake, pt.fx_brake, "k.")
    ax.set(xlabel="ISO longitudinal slip kappa (%)", ylabel="Fx (N)",
           title=f"{rep.name}: pure longitudinal slip (MF {rep.version})")
    return _save(fig, out / "fx_kappa.png")


def _fy_alpha(a: np.ndarray, fy: list[np.ndarray], rep: TireReport, out: Path) -> Path:
    """Pure lateral slip: Fy (N) over the slip angle (deg) at each load (``fy``: over the slip
    angles ``a``, rad)."""
    from ..canvas import new_figure

    fig = new_figure((7, 4.5))
    ax = fig.subplots()
    for pt, f in zip(rep.loads, fy, strict=True):
        ax.plot(np.degrees(a), f, label=f"Fz = {pt.fz:.0f} N")
    ax.set(xlabel="slip angle alpha (deg)", ylabel="Fy (N, ISO-W)",
           title=f"{rep.name}: pure lateral slip (MF {rep.version})")
    return _save(fig, out / "fy_alpha.png")


def _combined(fxfy: list[tuple[float, np.ndarray, np.ndarray]], rep: TireReport,
              out: Path) -> Path:
    """Combined slip at FNOMIN: Fx against Fy (N) over kappa at five slip angles (``fxfy``:
    per slip angle, Fy and Fx)."""
    from ..canvas import new_figure

    fz = rep.fnomin
    fig = new_figure((5.5, 5.5))
    ax = fig.subplots()
    for alpha, fy, fx in fxfy:
        ax.plot(fy, fx, label=f"alpha = {math.degrees(alpha):.1f} deg")
    ax.set(xlabel="Fy (N)", ylabel="Fx (N)", title=f"combined slip at Fz = {fz:.0f} N")
    ax.set_aspect("equal", adjustable="datalim")
    return _save(fig, out / "combined.png", legend_size=8)


def write_report(
    tire: MagicFormula52, rep: TireReport, out: str | Path, plots: bool = True,
    painter: Painter | None = None,
) -> list[Path]:
    """Write ``report.md``, ``report.json`` (and the PNG curves, :func:`plot_curves`; drawn by
    ``painter`` if given) into directory ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "report.md", out / "report.json"]
    paths[0].write_text(to_markdown(rep), encoding="utf-8")
    paths[1].write_text(json.dumps(rep.to_dict(), indent=2) + "\n", encoding="utf-8")
    if plots:
        paths += plot_curves(tire, rep, out, painter)
    return paths
