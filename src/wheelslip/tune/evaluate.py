"""Candidate -> closed-loop run -> metrics and small plot-ready arrays.

The tuned parameters are by default the MPC's ``P``, ``Q`` (weights on the slip velocity) and
``N`` (prediction horizon, samples); any numeric configuration field can be tuned
(:mod:`wheelslip.tune.params`). A candidate is simulated on the tuning manoeuvre with the
``mpc-esc`` stack; a run that diverges is an unstable (infeasible) candidate, not an error.
With a robustness set (:mod:`wheelslip.tune.robustness`) every candidate also runs on perturbed
cars and roads; a candidate that loses the car in any run is unsafe (:attr:`Evaluation.safe`).
The pool that runs candidates in parallel is :mod:`wheelslip.tune.pool`, the interactive loop
with prefetching :mod:`wheelslip.tune.loop`, the defaults :mod:`wheelslip.tune.defaults`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from wheelslip.errors import SimulationDiverged
from wheelslip.tune.defaults import (
    DEFAULT_CONTROLLER,
    DEFAULT_INTEGER,
    DEFAULT_SCENARIO,
    MAX_TRACE_POINTS,
    OSCILLATION_CUTOFF_HZ,
    PARAMETERS,
    TRACE_CHANNELS,
)
from wheelslip.tune.robustness import Perturbation


@dataclass(frozen=True)
class EvalSpec:
    """Everything besides the candidate that fixes a run.

    Attributes
    ----------
    scenario : str
        Registered scenario name.
    seed : int
        Sensor-noise seed.
    duration : float or None
        Override of the scenario's duration (s).
    controller : str
        Controller stack the candidate parameters go into.
    config_path : str or None
        TOML configuration the candidate overrides are merged into (package defaults if None).
    names : tuple of str
        Tuned parameters (see :mod:`wheelslip.tune.params`), in the candidate's order.
    integer : tuple of int
        Indices of the integer parameters.
    extra_scenarios : tuple of str
        Further manoeuvres run with every candidate and shown next to ``scenario``.
    robustness : tuple of Perturbation
        Perturbed runs of every candidate (:mod:`wheelslip.tune.robustness`), on the manoeuvres
        each applies to.
    backend : str or None
        Simulation backend of the runs (:func:`wheelslip.sim.runner.simulate`); None: the
        compiled loop where it can run. Not part of a session (the numbers are the same).
    """

    scenario: str = DEFAULT_SCENARIO
    seed: int = 0
    duration: float | None = None
    controller: str = DEFAULT_CONTROLLER
    config_path: str | None = None
    names: tuple[str, ...] = PARAMETERS
    integer: tuple[int, ...] = DEFAULT_INTEGER
    extra_scenarios: tuple[str, ...] = ()
    robustness: tuple[Perturbation, ...] = ()
    backend: str | None = None

    @property
    def scenarios(self) -> tuple[str, ...]:
        """Every manoeuvre of a candidate's nominal runs, the shown one first."""
        return (self.scenario, *self.extra_scenarios)


def candidate_overrides(x: Sequence[float], names: Sequence[str] = PARAMETERS,
                        integer: Sequence[int] = DEFAULT_INTEGER) -> dict[str, Any]:
    """Configuration overrides that put candidate ``x`` (values of ``names``) into the
    configuration (default: the MPC's P, Q, N)."""
    from wheelslip.tune.params import overrides

    return overrides(names, x, integer)


@dataclass
class Evaluation:
    """One simulated candidate.

    Attributes
    ----------
    x : tuple of float
        Candidate (values of the tuned parameters).
    metrics : dict
        Closed-loop metrics (``wheelslip.sim.metrics.compute_metrics`` plus
        ``oscillation_index``); empty when the run diverged.
    diverged : str or None
        The divergence message, or None for a run that finished.
    traces : dict of ndarray
        Decimated time series (``t`` in s, slips as fractions in the paper's definition,
        torques in N m, friction, speed in m/s); :meth:`to_dict` gives plain lists.
    seconds : float
        Wall time of the simulation (s).
    scenario : str
        The manoeuvre of this run.
    others : list of Evaluation
        Runs of the same candidate on the further manoeuvres (``EvalSpec.extra_scenarios``).
    robust : list of Evaluation
        Runs of the same candidate in the robustness set (metrics only, no traces).
    perturbation : str
        Name of the robustness run ("" for a nominal run).
    """

    x: tuple[float, ...]
    metrics: dict[str, Any]
    diverged: str | None
    traces: dict[str, np.ndarray] = field(default_factory=dict)
    seconds: float = 0.0
    scenario: str = ""
    others: list[Evaluation] = field(default_factory=list)
    robust: list[Evaluation] = field(default_factory=list)
    perturbation: str = ""

    @property
    def parts(self) -> list[Evaluation]:
        """This run and the runs on the further manoeuvres."""
        return [self, *self.others]

    @property
    def finished(self) -> bool:
        """True when no run (of any manoeuvre) diverged."""
        return all(p.diverged is None for p in self.parts)

    @property
    def lost_runs(self) -> list[str]:
        """The runs that lost the car (``lost_control``) or diverged, nominal or perturbed, as
        ``"<run> on <scenario>"`` (``nominal`` for the session's own runs)."""
        out = [f"nominal on {p.scenario}" for p in self.parts
               if p.diverged is not None or p.metrics.get("lost_control")]
        return out + [f"{r.perturbation} on {r.scenario}" for r in self.robust
                      if r.diverged is not None or r.metrics.get("lost_control")]

    @property
    def safe(self) -> bool:
        """True when no run of the candidate, nominal or in the robustness set, diverged or lost
        the car."""
        return not self.lost_runs

    def stored_metrics(self) -> dict[str, Any]:
        """Metrics to store with the answer: this run's, the further manoeuvres' by name and a
        summary of each robustness run."""
        out = dict(self.metrics)
        if self.others:
            out["manoeuvres"] = {o.scenario: o.metrics for o in self.others}
        if self.robust:
            out["robustness"] = [robust_summary(r) for r in self.robust]
        return out

    def to_dict(self, traces: bool = True) -> dict[str, Any]:
        """Plain dict for JSON (optionally without the traces)."""
        d: dict[str, Any] = {"x": list(self.x), "metrics": self.metrics, "diverged": self.diverged,
             "seconds": self.seconds, "scenario": self.scenario}
        if traces:
            d["traces"] = {k: np.asarray(v).tolist() for k, v in self.traces.items()}
        if self.others:
            d["others"] = [o.to_dict(traces) for o in self.others]
        if self.robust:
            d["robustness"] = [robust_summary(r) for r in self.robust]
        return d


#: Metrics of a robustness run kept with the answers.
ROBUST_METRICS = ("lost_control", "lost_control_cause", "lost_control_t", "slip_rms_error",
                  "esc_event_end_error_rms")


def robust_summary(r: Evaluation) -> dict[str, Any]:
    """Run name, manoeuvre, divergence and :data:`ROBUST_METRICS` of one robustness run."""
    return {"run": r.perturbation, "scenario": r.scenario, "diverged": r.diverged,
            **{k: r.metrics.get(k) for k in ROBUST_METRICS}}


def estimator_error(metrics: dict[str, Any]) -> float | None:
    """RMS over the events of the optimal-slip estimate's error at each event's end
    (``esc_event_end_errors``, fraction; it counts both how fast the estimate converges and
    where it ends), or None when no estimator ran."""
    errs = metrics.get("esc_event_end_errors")
    if not errs:
        return None
    return float(np.sqrt(np.mean(np.square(np.asarray(errs, dtype=float)))))


def oscillation_index(torque_cmd: np.ndarray, active: np.ndarray, ts: float,
                      torque_max: float) -> float:
    """RMS of the motor-torque command above ``OSCILLATION_CUTOFF_HZ`` while the slip controller
    is active, as a fraction of the largest drive torque (0 for a smooth command).

    The ESC perturbation (1 Hz) and the driver's steps are below the cut-off; a controller that
    chatters or rings puts its energy above it.
    """
    from scipy.signal import butter, sosfiltfilt

    if active.sum() < 2 or torque_cmd.size < 20:
        return 0.0
    nyq = 0.5 / ts
    sos = butter(2, min(OSCILLATION_CUTOFF_HZ / nyq, 0.99), btype="highpass", output="sos")
    hp = sosfiltfilt(sos, torque_cmd)
    return float(np.sqrt(np.mean(hp[active] ** 2)) / torque_max)


@lru_cache(maxsize=8)
def _base_config(config_path: str | None, x: tuple[float, ...], names: tuple[str, ...],
                 integer: tuple[int, ...]):
    from wheelslip.setup.config import load_config

    return load_config(config_path, overrides=candidate_overrides(x, names, integer))


def evaluate(x: Sequence[float], spec: EvalSpec = EvalSpec()) -> Evaluation:
    """Simulate candidate ``x`` (values of ``spec.names``) on every manoeuvre and every run of
    the robustness set, and compute the metrics and traces.

    A :class:`~wheelslip.errors.SimulationDiverged` run is returned as an Evaluation with
    ``diverged`` set (an unstable candidate), not raised. Every run takes ``spec.backend``
    (by default the compiled loop: the C library of the controller's structure, built once and
    given each candidate's parameters).
    """
    x = tuple(float(v) for v in x)
    first, *others = [_run(x, spec, sc, None) for sc in spec.scenarios]
    first.others = others
    first.robust = [_run(x, spec, sc, p) for p in spec.robustness
                    for sc in p.runs_on(spec.scenarios)]
    return first


def _run(x: tuple[float, ...], spec: EvalSpec, scenario: str, p: Perturbation | None
         ) -> Evaluation:
    """One run of candidate ``x`` on ``scenario``, nominal (``p`` None, with traces) or
    perturbed by ``p`` (metrics only)."""
    from wheelslip.sim.metrics import compute_metrics, paper_kappa
    from wheelslip.sim.runner import simulate

    if p is None:
        cfg = _base_config(spec.config_path, x, tuple(spec.names), tuple(spec.integer))
    else:
        from wheelslip.tune.robustness import perturbed_config

        cfg = perturbed_config(p, spec.config_path, scenario,
                               candidate_overrides(x, spec.names, spec.integer))
    name = "" if p is None else p.name
    t0 = time.perf_counter()
    try:
        res = simulate(scenario, controller=spec.controller, config=cfg, seed=spec.seed,
                       duration=spec.duration, backend=spec.backend)
    except SimulationDiverged as err:
        return Evaluation(x, {}, str(err), {}, time.perf_counter() - t0, scenario,
                          perturbation=name)
    metrics = compute_metrics(res, cfg)
    active = res["ctrl_active"] > 0.5
    metrics["oscillation_index"] = oscillation_index(
        res["motor_torque_cmd"], active, res.meta["ts"], cfg.vehicle.motor.torque_max
    )
    est = estimator_error(metrics)
    if est is not None:
        metrics["esc_event_end_error_rms"] = est
    traces: dict[str, np.ndarray] = {}
    if p is None:
        step = max(1, int(np.ceil(res.t.size / MAX_TRACE_POINTS)))
        chans = {"t": res.t}
        for ch in TRACE_CHANNELS:
            if ch in ("kappa_RL", "kappa_RR"):
                chans[ch] = paper_kappa(res, ch[-2:])
            elif ch in res.channels:
                chans[ch] = res[ch]
        traces = {k: np.ascontiguousarray(v[::step]) for k, v in chans.items()}
    return Evaluation(x, metrics, None, traces, time.perf_counter() - t0, scenario,
                      perturbation=name)
