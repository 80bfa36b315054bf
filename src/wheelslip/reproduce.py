"""``wheelslip reproduce``: the paper's three results for MPC+ESC and PID+SMC, side by side.

Runs ``paper-braking-mu-drop``, ``paper-esc-cycles`` and ``paper-tuning-manoeuvre`` with both
controller stacks (and the braking once more with the tracking controllers alone on a fixed
reference, as the paper's tracking figure isolates MPC and PID), draws the analogues of the
paper's figures and writes ``summary.json`` and ``summary.md`` (a table metric | paper | ours).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .rules import PAPER_N, PAPER_P, PAPER_PQN, PAPER_Q
from .setup.config import Config, load_config
from .setup.stacks import PAPER_SCHEME, paper_scheme  # noqa: F401  (importable from here too)
from .sim.metrics import compute_metrics
from .sim.result import SimResult
from .sim.runner import simulate

SCENARIOS = ("paper-braking-mu-drop", "paper-esc-cycles", "paper-tuning-manoeuvre")
CONTROLLERS = ("mpc-esc", "pid-smc")
ESC_RUNS = ("mpc-esc", "mpc-esc-paper", "pid-smc")
#: Every (scenario, controller) run: both stacks everywhere, plus MPC and PID on a fixed reference
#: in the braking (the paper's Fig. MPC_results compares the tracking controllers).
RUNS = tuple((s, c) for s in SCENARIOS for c in CONTROLLERS) + (
    ("paper-braking-mu-drop", "mpc"),
    ("paper-braking-mu-drop", "pid"),
    ("paper-braking-mu-drop", "mpc-paper"),
    ("paper-esc-cycles", "mpc-esc-paper"),
    ("paper-tuning-manoeuvre", "mpc-esc-paper"),
)

#: What the paper reports (slips in percentage points / percent, as printed there).
PAPER: dict[str, Any] = {
    "braking_overshoot_onset_pp": {"mpc": 0.0, "pid": 2.2},
    "braking_overshoot_mu_change_pp": {"mpc": 2.2, "pid": 1.5},
    "esc_kappa_opt_pct": 4.4,
    "esc_start_pct": 3.0,
    "esc_phases_to_0p25": 4,  # "after just two braking and two acceleration cycles"
    "tuned_P_Q_N": (int(PAPER_P), int(PAPER_Q), PAPER_N),
}
#: The paper's tuned P, Q, N as the tables show them ("250, 250, 1450").
PAPER_PQN_TEXT = ", ".join(f"{v:g}" for v in PAPER_PQN)


def run_all(
    config: Config | None = None, progress: Callable[[str], None] | None = None,
    backend: str | None = None,
) -> dict[tuple[str, str], SimResult]:
    """Simulate every (scenario, controller) pair of the reproduction (on ``backend``)."""
    cfg = config if config is not None else load_config()
    out = {}
    for sc, ctrl in RUNS:
        if progress is not None:
            progress(f"{sc} [{ctrl}]")
        out[(sc, ctrl)] = simulate(sc, controller=ctrl, config=cfg, backend=backend)
    return out


def summarise(results: dict[tuple[str, str], SimResult], cfg: Config) -> dict[str, Any]:
    """Metrics of every run and the paper-vs-ours comparison rows."""
    metrics = {f"{s}/{c}": compute_metrics(r, cfg) for (s, c), r in results.items()}
    rows: list[dict[str, Any]] = []

    def row(metric: str, paper: Any, ours: Any, note: str = "") -> None:
        rows.append({"metric": metric, "paper": paper, "ours": ours, "note": note})

    for c in ("mpc-paper", "mpc", "pid", *CONTROLLERS):
        m = metrics[f"paper-braking-mu-drop/{c}"]
        row(f"braking: overshoot at onset, {c} (pp)",
            PAPER["braking_overshoot_onset_pp"].get(c.removesuffix("-paper")),
            _r(m.get("overshoot_onset_pp")))
        row(
            f"braking: overshoot after mu 0.6->0.4, {c} (pp)",
            PAPER["braking_overshoot_mu_change_pp"].get(c.removesuffix("-paper")),
            _r(m.get("overshoot_mu_change_pp")),
        )
        row(f"braking: slip RMS error, {c} (pp)", None, _r(_pp(m.get("slip_rms_error"))))
        row(f"braking: torque-rate RMS, {c} (N m/s)", None, _r(m.get("torque_rate_rms_Nmps"), 0))
        row(f"braking: slip energy, {c} (kJ)", None, _r(_k(m.get("slip_energy_J"))))
        row(f"braking: regen energy, {c} (kJ)", None, _r(_k(m.get("regen_energy_J"))))
    for c in ESC_RUNS:
        m = metrics[f"paper-esc-cycles/{c}"]
        res = results[("paper-esc-cycles", c)]
        row(
            f"esc-cycles: true optimal slip, {c} (%)",
            PAPER["esc_kappa_opt_pct"],
            _r(_pp(m.get("kappa_opt_true"))),
        )
        row(
            f"esc-cycles: estimate start -> final, {c} (%)",
            f"{PAPER['esc_start_pct']} -> ~{PAPER['esc_kappa_opt_pct']}",
            f"{_r(_pp(m.get('kappa_hat_start')))} -> {_r(_pp(m.get('kappa_hat_final')))}",
        )
        row(f"esc-cycles: time to within 0.25 pp, {c} (s)", None, _r(m.get("esc_time_within_0p25")))
        row(
            f"esc-cycles: events (accelerations + brakings) to within 0.25 pp, {c}",
            PAPER["esc_phases_to_0p25"],
            m.get("esc_events_to_0p25"),
        )
        row(
            f"esc-cycles: share of adapting time within 0.25 pp, {c} (%)",
            None,
            _r(_pp(m.get("esc_fraction_within_0p25")), 1),
        )
        row(
            f"esc-cycles: operating-slip spread (std) , {c} (pp)",
            "ESC narrower than SMC",
            _r(_pp(operating_spread(res))),
        )
        row(
            f"esc-cycles: mean 20->60 m/s time, {c} (s)", None, _r(m.get("accel_time_20_60_mean_s"))
        )
        row(f"esc-cycles: slip energy, {c} (kJ)", None, _r(_k(m.get("slip_energy_J"))))
        row(f"esc-cycles: regen energy, {c} (kJ)", None, _r(_k(m.get("regen_energy_J"))))
    for c in ESC_RUNS:
        m = metrics[f"paper-esc-cycles/{c}"]
        errs = m.get("esc_event_end_errors") or []
        row(f"esc-cycles: event-end errors from the 5th event, {c} (pp)", None,
            f"{_r(_pp(min(errs[4:])))} .. {_r(_pp(max(errs[4:])))}" if len(errs) > 4 else None)
    for c in ESC_RUNS:
        m = metrics[f"paper-tuning-manoeuvre/{c}"]
        row(f"tuning manoeuvre: control lost, {c}", None, m.get("lost_control"))
        row(f"tuning manoeuvre: kappa_hat final (true), {c} (%)", None,
            f"{_r(_pp(m.get('kappa_hat_final')))} ({_r(_pp(m.get('kappa_opt_true')))})")
        row(f"tuning manoeuvre: slip RMS error, {c} (pp)", None, _r(_pp(m.get("slip_rms_error"))))
        row(
            f"tuning manoeuvre: overshoot after mu change, {c} (pp)",
            None,
            _r(m.get("overshoot_mu_change_pp")),
        )
    mpc = cfg.controller.mpc
    row("MPC parameters P, Q, N", PAPER_PQN_TEXT, f"{mpc.P:g}, {mpc.Q:g}, {mpc.N}")
    spread = {c: operating_spread(results[("paper-esc-cycles", c)]) for c in CONTROLLERS}
    return {"metrics": metrics, "rows": rows, "spread": spread}


#: After a direction flip that keeps control, the slip crosses zero under control for this long
#: (s): hand-over points, not the estimator's operating points, so the spread leaves them out.
FLIP_EXCLUDED = 0.25


def operating_spread(res: SimResult) -> float | None:
    """Standard deviation of the rear slip magnitude while the slip controller is active, after
    the first 20 % of the run (the estimator's start-up excluded) and outside
    :data:`FLIP_EXCLUDED` after each flip under control, fraction."""
    from .sim.metrics import paper_kappa

    act = res["ctrl_active"] > 0.5
    ref_sign = np.sign(res["kappa_ref"])
    flips = np.flatnonzero((ref_sign[1:] != ref_sign[:-1]) & act[1:] & act[:-1]) + 1
    n = int(round(FLIP_EXCLUDED / res.dt))
    for f in flips:
        act[f : f + n] = False
    act &= res.t > 0.2 * res.t[-1]
    if not act.any():
        return None
    k = np.abs(np.concatenate([paper_kappa(res, w)[act] for w in ("RL", "RR")]))
    return float(np.std(k))


def _r(v: Any, nd: int = 2) -> Any:
    return None if v is None else round(float(v), nd)


def _pp(v: float | None) -> float | None:
    return None if v is None else 100.0 * v


def _esc_gain(cfg: Config) -> str:
    """The ESC gain in use, named as the configuration names it."""
    e = cfg.controller.esc
    if e.robust and e.normalised_gain > 0.0:
        return f"controller.esc.normalised_gain = {e.normalised_gain:g} on the normalised gradient"
    return f"controller.esc.gain = {e.gain:g}"


def _esc_directions(cfg: Config) -> str:
    """Whether traction and braking share one estimate."""
    e = cfg.controller.esc
    if e.direction_coupling >= 1.0:
        return "One estimate serves traction and braking"
    return (f"Traction and braking keep their own estimates once each has adapted "
            f"{e.coupling_time:g} s")


def _k(v: float | None) -> float | None:
    return None if v is None else v / 1e3


def write_summary_md(summary: dict[str, Any], path: Path, notes: list[str]) -> None:
    lines = ["# wheelslip reproduce: the paper's results, ours beside them", "",
             "| metric | paper | ours |", "|---|---|---|"]
    for r in summary["rows"]:
        paper = "" if r["paper"] is None else r["paper"]
        ours = "n/a" if r["ours"] is None else r["ours"]
        lines.append(f"| {r['metric']} | {paper} | {ours} |")
    lines += ["", "## Where ours differ, and why", ""] + [f"- {n}" for n in notes] + [""]
    path.write_text("\n".join(lines))


def delay_free(cfg: Config) -> Config:
    """The same car with the actuator and sensor delays removed and the motor lag cut to 1 ms
    (the fastest the 2.5 ms RK4 step integrates stably), to measure what the delays cost."""
    return cfg.model_copy(
        update={
            "vehicle": cfg.vehicle.model_copy(
                update={
                    "motor": cfg.vehicle.motor.model_copy(
                        update={"delay": 0.0, "time_constant": 1e-3}
                    ),
                    "sensors": cfg.vehicle.sensors.model_copy(
                        update={"wheel_speed_delay": 0.0, "imu_delay": 0.0}
                    ),
                }
            )
        }
    )


def differences(summary: dict[str, Any], cfg: Config, backend: str | None = None) -> list[str]:
    """Sentences on where our numbers differ from the paper's, from what was measured."""
    m = summary["metrics"]
    mpc = m["paper-braking-mu-drop/mpc-paper"]
    ours = m["paper-braking-mu-drop/mpc"]
    pid = m["paper-braking-mu-drop/pid"]
    ideal = compute_metrics(simulate("paper-braking-mu-drop", controller="mpc-paper",
                                     config=delay_free(cfg), backend=backend), cfg)
    esc = m["paper-esc-cycles/mpc-esc"]
    smc_spread = summary["spread"]["pid-smc"]
    esc_spread = summary["spread"]["mpc-esc"]
    v = cfg.vehicle
    notes = [
        "The paper does not publish its car, tire, PID gains, sliding-mode constants or the "
        "exact manoeuvres; ours are documented estimates (docs/vehicle.md, docs/tire.md, "
        "docs/controllers.md), so the figures agree in kind, not to the digit.",
        f"MPC overshoot at the onset of braking: ours {_r(mpc.get('overshoot_onset_pp'))} pp, "
        "the paper's none. The paper's activation rule switches the MPC on once a slip has "
        "crossed the reference, and the prediction model has no actuator dynamics, while our "
        f"loop has a {1e3 * v.motor.delay:g} ms transport delay, a {1e3 * v.motor.time_constant:g}"
        " ms motor lag and the one-period computation delay. With the delays removed and the lag "
        f"cut to 1 ms the same MPC overshoots {_r(ideal.get('overshoot_onset_pp'))} pp: the rest "
        "comes from the activation rule itself (the controller takes over from the driver's "
        "full torque only after the slip has passed the reference). Our MPC, whose prediction "
        "model holds the delay and the lag and which starts when the slip predicted over the "
        f"loop's delay crosses the reference, overshoots {_r(ours.get('overshoot_onset_pp'))} pp "
        f"at onset and {_r(ours.get('overshoot_mu_change_pp'))} pp after the drop.",
        f"PID overshoot at onset: ours {_r(pid.get('overshoot_onset_pp'))} pp, the paper's 2.2 pp;"
        f" after the friction drop MPC {_r(mpc.get('overshoot_mu_change_pp'))} pp and PID "
        f"{_r(pid.get('overshoot_mu_change_pp'))} pp (paper 2.2 and 1.5). At onset the PID "
        + (
            "overshoots more than the MPC, as in the paper"
            if (pid.get("overshoot_onset_pp") or 0) > (mpc.get("overshoot_onset_pp") or 0)
            else "does not overshoot more than the MPC, unlike the paper"
        )
        + "; after the friction drop the PID "
        + (
            "adapts with less overshoot than the MPC, as in the paper"
            if (pid.get("overshoot_mu_change_pp") or 0) < (mpc.get("overshoot_mu_change_pp") or 0)
            else "does not overshoot less than the MPC, unlike the paper"
        )
        + ". The PID gains are ours (hand-set, not tuned).",
        f"ESC: from 3 % it is within 0.25 pp of the true optimum after "
        f"{esc.get('esc_events_to_0p25')} event(s) ({_r(esc.get('esc_time_within_0p25'))} s), the "
        f"paper after two braking and two acceleration cycles: the ESC's gain ({_esc_gain(cfg)}) "
        f"is ours. {_esc_directions(cfg)} while the true optima differ by the slip definitions "
        f"(driving {_r(_pp(esc.get('kappa_opt_true')))} % at the end of the run); the estimate "
        "is judged at the end of each event.",
        f"Operating-slip spread while active: ESC {_r(_pp(esc_spread))} pp, sliding mode "
        f"{_r(_pp(smc_spread))} pp: "
        + (
            "the sliding-mode estimator scatters wider, as in the paper."
            if (smc_spread or 0) > (esc_spread or 0)
            else "the sliding-mode estimator does not scatter wider here, unlike the paper."
        ),
        "In the braking with ESC the friction drop makes a step in the measured deceleration "
        "that the high-pass filters pass as a large gradient sample, so the estimate moves "
        "for about a second before it settles again. The paper shows the friction-drop braking "
        "for the tracking controllers only; fig_braking.png does the same (fixed reference) and "
        "fig_braking_estimators.png shows the full stacks.",
        "`mpc-esc` is our scheme: the paper's MPC and ESC plus the robust ESC (symmetric ISO "
        "slip, gradient gate, rate limit, bound fallback), the stability layer and counter "
        "torque under hydraulic braking (docs/controllers.md); `mpc-esc-paper` is the paper's "
        "scheme exactly (those additions off), run beside it in the ESC cycles and the tuning "
        "manoeuvre. `mpc` is our MPC (prediction model with the actuator delay and lag, "
        "predictive activation, speed estimator, stability layer) on the fixed reference and "
        "`mpc-paper` the paper's MPC on it; `pid` is the paper's PID baseline.",
    ]
    return notes


def tuning_rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    """Table rows of the virtual engineer's 50-comparison C-GLISp tuning vs the paper's values."""
    f = result["found"]
    rows: list[dict[str, Any]] = [
        {
            "metric": f"C-GLISp with oracle {result['oracle']!r}, {result['iterations']} "
            "comparisons: P, Q, N",
            "paper": PAPER_PQN_TEXT,
            "ours": f"{f['P']:.0f}, {f['Q']:.0f}, {f['N']:.0f}",
            "note": "",
        }
    ]
    from .tune.oracle import display_rows

    label = ("tuning manoeuvre, our simulation with the paper's P, Q, N (paper column) and the "
             "found ones (ours column)")
    rows += [{"metric": f"{label}: {m}", "paper": _r(p, 4), "ours": _r(f, 4), "note": ""}
             for m, f, p in display_rows(result)]
    rows.append({"metric": "tuning manoeuvre: P, Q, N the oracle prefers (found, paper or "
                           "same)", "paper": None, "ours": result["preference"],
                 "note": ""})
    return rows


#: The fair baseline: the PID gains of the PID + sliding-mode stack tuned like the MPC's P, Q, N
#: (feedback gains only on both sides; the reference seekers, SMC and ESC, stay hand-set).
BASELINE_PARAMS = (
    "controller.pid.kp=300:30000:log", "controller.pid.ki=6000:600000:log",
    "controller.pid.kd=0.5:100:log",
)
BASELINE_CONTROLLER = "pid-smc"


def baseline_rows(mpc: dict[str, Any], base: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows of the tuned MPC against the hand-set and the tuned PID + SMC (same oracle, same
    number of comparisons, the tuning manoeuvre)."""
    from .tune.oracle import short

    found, hand = base["found"], base["paper"]
    names = ", ".join(short(n) for n in found)
    rows: list[dict[str, Any]] = [{
        "metric": f"fair baseline: {BASELINE_CONTROLLER} {names} tuned by C-GLISp (oracle "
                  f"{base['oracle']!r}, {base['iterations']} comparisons, as the MPC)",
        "paper": "hand-set " + ", ".join(f"{v:.4g}" for v in hand.values()),
        "ours": ", ".join(f"{v:.4g}" for v in found.values()), "note": "",
    }]
    for label, key, scale in (("oracle score (-, lower is better)", "score", 1.0),
                              ("slip RMS error (pp)", "slip_rms_error", 100.0)):
        def get(m, which, key=key, scale=scale):
            v = m["score"][which] if key == "score" else m["metrics"][which].get(key)
            return None if v is None else _r(v * scale, 4)

        rows.append({
            "metric": f"tuning manoeuvre, {label}: tuned MPC / hand-set {BASELINE_CONTROLLER} / "
                      f"tuned {BASELINE_CONTROLLER}",
            "paper": None,
            "ours": f"{get(mpc, 'found')} / {get(base, 'paper')} / {get(base, 'found')}",
            "note": "",
        })
    return rows


def _tune_and_plot(session: Path, landscape: Path, **tuning: Any) -> dict[str, Any]:
    """The oracle's tuning into ``session`` (:func:`~wheelslip.tune.oracle.paper_vs_oracle`)
    and its landscape figure drawn into ``landscape``; the tuning's result."""
    from .tune.oracle import paper_vs_oracle
    from .tune.session import TuningSession
    from .tune.session_plots import plot_landscape

    result = paper_vs_oracle(session, **tuning)
    with TuningSession.open(session) as s:
        plot_landscape(s, landscape)
    return result


def reproduce(
    out_dir: str | Path,
    config: Config | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    tuning: bool = True,
    config_path: str | Path | None = None,
    backend: str | None = None,
) -> dict[str, Any]:
    """Run everything, write figures, ``summary.json`` and ``summary.md`` into ``out_dir``.

    ``tuning`` adds the paper's 50-comparison C-GLISp tuning answered by the virtual engineer
    (session stored as ``out_dir/tuning.sqlite``), compared with P, Q, N = 250, 250, 1450, and
    the fair baseline: the PID + SMC gains tuned the same way
    (``out_dir/tuning-baseline.sqlite``), the two side by side on two cores (about 12 s);
    ``config_path`` is the TOML the configuration came from, for both tunings. ``backend`` is
    the simulation backend of every run (None: the compiled loop where it can run; the numbers
    are the same).
    """
    from . import figures

    cfg = config if config is not None else load_config()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not tuning:
        results = run_all(cfg, progress, backend)
        summary = summarise(results, cfg)
        figures.save_paper_figures(results, cfg, out)
    else:

        from .canvas import Painter

        # the two tunings are independent: one per core, forked from a process forked now,
        # which imports what they use on the other core while this one runs the manoeuvres;
        # each draws its landscape while this process draws the paper's figures (the same
        # numbers and figures as one after the other)
        with Painter(min_jobs=2, preload=_TUNING_MODULES) as painter:
            results = run_all(cfg, progress, backend)
            summary = summarise(results, cfg)
            result, base = _tunings(painter, results, cfg, out, progress, backend, config_path)
        summary["tuning"] = result
        summary["rows"] += tuning_rows(result)
        summary["baseline_tuning"] = base
        summary["rows"] += baseline_rows(result, base)
    (out / "summary.json").write_text(
        json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n"
    )
    write_summary_md(summary, out / "summary.md", differences(summary, cfg, backend))
    return summary


#: What the tunings import (scipy.stats, for their designs, alone 0.66 s): in the painter,
#: before they are forked from it
_TUNING_MODULES = ("wheelslip.tune.oracle", "wheelslip.tune.session",
                   "wheelslip.tune.session_plots")


def _tunings(painter: Any, results: dict, cfg: Config, out: Path,
             progress: Callable[[str], None] | None, backend: str | None,
             config_path: str | Path | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """The MPC's and the baseline's tunings on ``painter``, beside the paper's figures of
    ``results`` drawn here; their results."""
    from functools import partial

    from . import figures

    if progress is not None:
        progress("C-GLISp tuning, 50 comparisons by the virtual engineer, and the fair "
                 f"baseline: {BASELINE_CONTROLLER} gains, 50 comparisons by the same virtual "
                 "engineer")
    session, base_session = out / "tuning.sqlite", out / "tuning-baseline.sqlite"
    session.unlink(missing_ok=True)
    base_session.unlink(missing_ok=True)
    tune = partial(_tune_and_plot, oracle="engineer", iterations=50, seed=0,
                   backend=backend,
                   config_path=None if config_path is None else str(config_path))
    painter.submit([
        partial(tune, session, out / "fig_tuning_landscape.png"),
        partial(tune, base_session, out / "fig_baseline_landscape.png",
                params=BASELINE_PARAMS, controller=BASELINE_CONTROLLER),
    ])
    figures.save_paper_figures(results, cfg, out)
    return painter.collect()
