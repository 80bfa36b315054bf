"""The analogues of the paper's result figures; each function returns a matplotlib Figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .canvas import new_figure, tight_layout
from .plots import _STYLE as WHEEL_STYLE
from .rules import ESC_BAND
from .setup.config import Config
from .sim.metrics import paper_kappa
from .sim.result import SimResult
from .tire import optimal_slip

LABEL = {
    "mpc-esc": "MPC + ESC (ours)",
    "mpc-esc-paper": "the paper's MPC + ESC",
    "pid-smc": "PID + sliding mode",
    "mpc": "MPC with the actuator model (ours), fixed reference",
    "mpc-paper": "the paper's MPC, fixed reference",
    "pid": "PID, fixed reference",
}
#: Rear wheels: one colour each, the same in every figure.
REAR = {"RL": "C2", "RR": "C3"}
#: Resolution the figures are drawn and saved at (dots per inch).
PAPER_DPI = 120


def _ref(res: SimResult) -> np.ndarray:
    return np.where(res["ctrl_active"] > 0.5, res["kappa_ref"], np.nan)


def fig_braking(runs: dict[str, SimResult]) -> Figure:
    """Paper Fig. MPC_results: rear slip vs reference in braking with mu 0.6 -> 0.4 at 4 s."""
    fig = new_figure((8, 2.8 * len(runs) + 0.5), PAPER_DPI)
    axes = fig.subplots(len(runs), 1, sharex=True, squeeze=False)
    for ax, (name, res) in zip(axes[:, 0], runs.items(), strict=True):
        for w in REAR:  # RL wide behind, RR thin dashed on top: both visible
            ax.plot(res.t, 100 * paper_kappa(res, w), label=f"slip {w}", **WHEEL_STYLE[w])
        ax.plot(res.t, 100 * _ref(res), "k--", lw=1.2, label="reference")
        ax.axvline(4.0, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel("slip (%)")
        ax.set_title(LABEL.get(name, name), fontsize=10)
        ax.set_ylim(-12, 2)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="lower right", ncol=3)
    axes[-1, 0].set_xlabel("time (s)   (mu = 0.6 for t <= 4 s, 0.4 after)")
    fig.suptitle("Straight-line braking with a friction drop")
    tight_layout(fig)
    return fig


def fig_operating_points(runs: dict[str, SimResult], cfg: Config) -> Figure:
    """Paper Fig. ESC_results: operating points of each rear tire (RL left column, RR right) on
    the mu-kappa curve, one row per run."""
    tire = cfg.make_tire()
    fig = new_figure((10, 3.0 * len(runs) + 0.7), PAPER_DPI)
    axes = fig.subplots(len(runs), 2, sharex=True, sharey=True, squeeze=False)
    mu_road = 0.0
    for row, (name, res) in zip(axes, runs.items(), strict=True):
        act = res["ctrl_active"] > 0.5
        fz_all = np.concatenate([res[f"fz_{w}"][act] for w in REAR])
        mu_road = float(np.median(res["mu_RL"]))
        fz_ref = float(np.median(fz_all)) if fz_all.size else 3000.0
        k_iso = np.linspace(-0.2, 0.2, 801)
        f = tire.on_road(mu_road).forces(
            fz_ref, k_iso, 0.0
        )
        k_pap = np.where(k_iso > 0, k_iso / (1 + k_iso), k_iso)
        for ax, (w, color) in zip(row, REAR.items(), strict=True):
            ax.plot(100 * k_pap, f.fx / fz_ref, "0.4", lw=1.5, label=f"tire, Fz = {fz_ref:.0f} N")
            ax.plot(100 * paper_kappa(res, w)[act], res[f"fx_{w}"][act] / res[f"fz_{w}"][act],
                    ".", color=color, ms=1.5, alpha=0.3, label=f"operating points {w}")
            for brk in (False, True):
                opt = optimal_slip(tire, fz_ref, mu=mu_road, braking=brk)
                ax.plot(100 * float(opt.kappa_paper), float(opt.fx_peak) / fz_ref, "k*", ms=10,
                        label="optimum kappa*" if brk else None)
            ax.set_title(f"{LABEL.get(name, name)}: {w}", fontsize=10)
            ax.set_xlim(-15, 15)
            ax.grid(True, alpha=0.3)
            leg = ax.legend(fontsize=7, loc="upper left")
            for h, t in zip(leg.legend_handles, leg.get_texts(), strict=True):
                if t.get_text().startswith("operating"):
                    h.set_markersize(8)
                    h.set_alpha(1.0)
        row[0].set_ylabel("Fx / Fz (-)")
    for ax in axes[-1]:
        ax.set_xlabel("longitudinal slip (%)")
    fig.suptitle(f"Operating points, acceleration and braking cycles on mu = {mu_road:g}")
    tight_layout(fig)
    return fig


def fig_esc_estimate(runs: dict[str, SimResult], cfg: Config | None = None) -> Figure:
    """The optimal-slip estimate (%) of the ESC and of the sliding-mode estimator over the 100 s
    run, the sliding mode thin and behind, with the true optimum when ``cfg`` is given."""
    from .sim.esc_truth import optimum_as_measured, true_optimal_slip

    fig = new_figure((10, 3.8), PAPER_DPI)
    ax = fig.subplots()
    band = 100.0 * ESC_BAND
    ax.axhspan(4.4 - band, 4.4 + band, color="0.9", label=f"paper's band: 4.4 % +- {band:g} %")
    order = sorted(runs, key=lambda n: not n.endswith("smc"))  # sliding mode first (behind)
    for i, name in enumerate(order):
        res = runs[name]
        smc = name.endswith("smc")
        ax.plot(res.t, 100 * res["ctrl_kappa_hat"], color="C1" if smc else f"C{i % 9 + 4}",
                lw=0.6 if smc else 1.8, alpha=0.55 if smc else 1.0,
                label=f"{LABEL.get(name, name)}", zorder=2 if smc else 3)
    if cfg is not None and runs:
        res = runs[order[-1]]
        braking = res["torque_request"] < 0
        truth = true_optimal_slip(res, cfg.make_tire(), braking)
        ax.plot(res.t, 100 * truth, "k:", lw=1.2, label="true optimum (rear load)", zorder=4)
        ax.plot(res.t, 100 * optimum_as_measured(res, truth, braking), "k-", lw=0.7,
                alpha=0.6, label="true optimum in the ECU's slip", zorder=4)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("optimal-slip estimate (%)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False)
    ax.set_title("Optimal-slip estimate: ESC (thick) and sliding mode (thin, behind)", fontsize=10)
    tight_layout(fig)
    return fig


def _outside_legend(ax) -> None:
    """Legend to the right of the axes, never over the data."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False)


def fig_tuning(runs: dict[str, SimResult]) -> Figure:
    """Paper Fig. cGLISpTuning: the tuning manoeuvre (slips, torque, friction, driver inputs)."""
    first = next(iter(runs.values()))
    fig = new_figure((10, 2.4 * (len(runs) + 2) + 0.5), PAPER_DPI)
    axes = fig.subplots(len(runs) + 2, 1, sharex=True)
    for ax, (name, res) in zip(axes, runs.items(), strict=False):
        for w in REAR:  # RL wide behind, RR thin dashed on top: both visible
            ax.plot(res.t, 100 * paper_kappa(res, w), label=f"slip {w}", **WHEEL_STYLE[w])
        ax.plot(res.t, 100 * _ref(res), "k--", lw=1.0, label="reference")
        ax.set_ylim(-15, 15)
        ax.set_ylabel("slip (%)")
        ax.set_title(LABEL.get(name, name), fontsize=10)
        ax.grid(True, alpha=0.3)
        _outside_legend(ax)
    ax = axes[len(runs)]
    for name, res in runs.items():
        ax.plot(res.t, res["motor_torque"], lw=1.0, label=f"motor torque, {LABEL.get(name, name)}")
    ax.plot(first.t, first["torque_request"], "0.6", lw=1.0, label="driver request")
    ax.set_ylabel("motor torque (N m)")
    ax.grid(True, alpha=0.3)
    _outside_legend(ax)
    ax = axes[-1]
    ax.plot(first.t, first["mu_RL"], "k-", label="mu")
    ax.plot(first.t, first["brake_pedal"], "C3-", label="brake pedal")
    ax.plot(first.t, first["steering"] * 20, "C2-", label="steering x 20 (rad)")
    ax.set_ylabel("(-)")
    ax.set_xlabel("time (s)")
    ax.grid(True, alpha=0.3)
    _outside_legend(ax)
    fig.suptitle("Tuning manoeuvre")
    tight_layout(fig)
    return fig


def save_paper_figures(
    results: dict[tuple[str, str], SimResult], cfg: Config, out: Path, dpi: int = PAPER_DPI
) -> list[Path]:
    """Write ``fig_braking.png`` (the paper's MPC, ours and the PID on a fixed reference),
    ``fig_braking_estimators.png`` (the stacks), ``fig_operating_points.png``,
    ``fig_esc_estimate.png`` and ``fig_tuning.png``."""

    def pick(scenario: str) -> dict[str, SimResult]:
        return {c: r for (s, c), r in results.items() if s == scenario}

    braking = pick("paper-braking-mu-drop")
    figs = {
        "fig_braking": fig_braking(
            {c: braking[c] for c in ("mpc-paper", "mpc", "pid") if c in braking}
        ),
        "fig_braking_estimators": fig_braking(
            {c: braking[c] for c in ("mpc-esc", "pid-smc") if c in braking}
        ),
        "fig_operating_points": fig_operating_points(pick("paper-esc-cycles"), cfg),
        "fig_esc_estimate": fig_esc_estimate(pick("paper-esc-cycles"), cfg),
        "fig_tuning": fig_tuning(pick("paper-tuning-manoeuvre")),
    }
    paths = []
    for name, fig in figs.items():
        path = out / f"{name}.png"
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
