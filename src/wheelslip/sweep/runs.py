"""Keyed runs: one fully resolved configuration + scenario + controller + seed per run.

A run's key is a hash of everything that determines its result (the resolved configuration via
:func:`wheelslip.config.config_hash`, the controller fields the user set, scenario, controller,
seed, duration and faults), so the same run has the same key on every machine and executor, and a
re-run of a sweep skips the keys it has stored. The noise seed of a run is derived from the sweep
seed and its *condition* (everything but the controller), so the controllers compared on one
condition see the same sensor noise and the same dropouts.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ValidationError

from ..config import config_hash, deep_merge, prune_neutral
from ..errors import ConfigError, SimulationDiverged
from ..fmi.spec import digest as fmu_digest
from ..fmi.spec import is_fmu
from ..scenarios import get_scenario
from ..setup.config import Config, load_config
from .faults import FaultsConfig
from .spec import CONFIG_PARAMETER, SweepSpec


def _digest(payload: dict[str, Any]) -> str:
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def _set_path(tree: dict[str, Any], path: str, value: Any) -> None:
    node = tree
    parts = path.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def normalise(cfg: Config) -> Config:
    """``cfg`` independent of where its files live: the tire file made absolute, base_dir '.'."""
    upd: dict[str, Any] = {"base_dir": "."}
    if cfg.tire.file and not Path(cfg.tire.file).is_absolute():
        tire_file = str((Path(cfg.base_dir) / cfg.tire.file).resolve())
        upd["tire"] = cfg.tire.model_copy(update={"file": tire_file})
    return cfg.model_copy(update=upd)


@dataclass(frozen=True)
class Run:
    """One run of a sweep (picklable; sent to the workers)."""

    key: str
    scenario: str
    controller: str
    seed: int
    duration: float | None
    config: Config
    faults: FaultsConfig
    params: dict[str, Any] = field(default_factory=dict)  #: the swept values (dotted paths)
    repeat: int = 0


def run_key(cfg: Config, scenario: str, controller: str, seed: int, duration: float | None,
            faults: FaultsConfig) -> str:
    """Short hash (16 hex digits) of everything that determines a run's result (an FMU
    controller's: the contents of the FMU and its map too)."""
    payload = {
        "config": config_hash(cfg),
        "controller_set": cfg.controller.model_dump(mode="json", exclude_unset=True),
        "scenario": scenario, "controller": controller, "seed": seed, "duration": duration,
        "faults": faults.model_dump(mode="json"),
    }
    if is_fmu(controller):
        payload["controller_files"] = fmu_digest(controller)
    return _digest(payload)[:16]


def pinned_derived(base: Config, scenario) -> dict[str, Any]:
    """:func:`~wheelslip.setup.derive.derived_overrides` of the nominal configuration ``base``,
    less the fields it or the manoeuvre sets itself (e.g. the ESC cycles' 3 % start); cached
    per configuration, so a sweep measures the nominal car once."""
    key = (config_hash(base), json.dumps(scenario.controller, sort_keys=True))
    if key not in _pinned:
        from ..setup.derive import derived_overrides, set_paths

        own = base.controller.model_dump(exclude_unset=True)  # what is set stays set
        d = derived_overrides(base, skip=set_paths(scenario.controller, own))
        if len(_pinned) > 64:
            _pinned.clear()
        _pinned[key] = d
    return _pinned[key]


_pinned: dict[tuple[str, str], dict[str, Any]] = {}


def resolve(spec: SweepSpec, point: dict[str, Any]) -> tuple[Config, FaultsConfig]:
    """The validated configuration and faults of one parameter point.

    A ``road.*`` parameter edits the scenario's road (or the base configuration's ``[road]``)
    rather than replacing it, so sweeping ``road.mu`` keeps the scenario's friction steps.
    """
    sc = get_scenario(spec.sweep.scenario)
    cfg_over: dict[str, Any] = {}
    fault_over: dict[str, Any] = {}
    cfg_path = spec.config_path()
    for path, val in point.items():
        if path == CONFIG_PARAMETER:
            cfg_path = spec.config_path(val)
    where = f"{spec.source}: run {json.dumps(point)}" if point else spec.source
    try:
        base = load_config(cfg_path, overrides={k: v for k, v in spec.base.items()
                                                if k != "road"})
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None
    # the faults: the base configuration's [faults], the sweep's [faults] over them, then the
    # faults.* parameters
    fault_over = deep_merge(base.faults.model_dump(), spec.faults.model_dump(exclude_unset=True))
    for path, val in point.items():
        if path.startswith("faults."):
            _set_fault(fault_over, path.split(".", 1)[1], val)
        elif path != CONFIG_PARAMETER:
            _set_path(cfg_over, path, val)
    over = deep_merge(spec.base, cfg_over)
    road = base.road.model_dump() if base.road is not None else dict(sc.road)
    over["road"] = deep_merge(road, over.get("road", {}))
    # the controller's car-derived defaults come from the nominal car, not from the perturbed
    # one of this run (a controller does not know the draw); the manoeuvre's settings stay
    over = deep_merge({"controller": pinned_derived(base, sc)}, over)
    try:
        cfg = load_config(cfg_path, overrides=over)
        faults = FaultsConfig.model_validate(fault_over)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None
    except ValidationError as err:
        from ..config import format_validation_error

        raise ConfigError(f"{where}: faults: {format_validation_error(err)}") from None
    # the faults travel in the run (Run.faults), not in its configuration: the configuration
    # and its hash stay those of the car
    return normalise(cfg.model_copy(update={"faults": FaultsConfig()})), faults


def _set_fault(tree: dict[str, Any], path: str, value: Any) -> None:
    """Set a ``faults.`` parameter: a field (``wheel_dropout_prob``), the list ``events``, one
    event ``events.N`` (a table merged into it) or its field ``events.N.start``."""
    parts = path.split(".")
    if parts[0] != "events" or len(parts) == 1:
        tree[path] = value
        return
    events = [dict(e) for e in tree.get("events", [])]
    i = int(parts[1])
    while len(events) <= i:
        events.append({})
    if len(parts) == 2:
        events[i] = deep_merge(events[i], value) if isinstance(value, dict) else value
    else:
        events[i][parts[2]] = value
    tree["events"] = events


def plan_runs(spec: SweepSpec) -> list[Run]:
    """Every run of the sweep, in a fixed order, each validated (nothing runs).

    Duplicate runs (two points that resolve to the same configuration) appear once.
    """
    runs: list[Run] = []
    seen: set[str] = set()
    sw = spec.sweep
    for point in spec.points():
        cfg0, faults = resolve(spec, point)
        for rep in range(sw.repeats):
            cond = _digest({  # the controller's diagnosis settings are not the condition's
                "sweep_seed": sw.seed, "config": config_hash(cfg0, always_neutral=True),
                "controller_set": prune_neutral(cfg0.controller, cfg0.controller.model_dump(
                    mode="json", exclude_unset=True), always=True),
                "scenario": sw.scenario, "duration": sw.duration,
                "faults": faults.model_dump(mode="json"), "repeat": rep,
            })
            seed = int(cond[:8], 16)
            sim = cfg0.simulation.model_copy(update={"seed": seed})
            cfg = cfg0.model_copy(update={"simulation": sim})
            for ctrl in sw.controllers:
                key = run_key(cfg, sw.scenario, ctrl, seed, sw.duration, faults)
                if key in seen:
                    continue
                seen.add(key)
                runs.append(Run(key, sw.scenario, ctrl, seed, sw.duration, cfg, faults,
                                dict(point), rep))
    return runs


def simulate_run(run: Run, backend: str | None = None):
    """The :class:`~wheelslip.sim.result.SimResult` of one run on ``backend`` (None: the
    compiled loop where it can run; raises what the runner raises)."""
    from ..sim.runner import simulate

    return simulate(run.scenario, controller=run.controller, config=run.config, seed=run.seed,
                    duration=run.duration, faults=run.faults, backend=backend)


def execute_run(run: Run, backend: str | None = None) -> dict[str, Any]:
    """Simulate one run (on ``backend``, :func:`simulate_run`) and return its row: never raises
    for a failed or diverged run.

    Returns ``{"key", "status" ("ok" | "diverged" | "failed"), "error", "metrics", "elapsed_s"}``.
    """
    from ..sim.metrics import compute_metrics

    t0 = time.perf_counter()
    metrics: dict[str, Any] = {}
    error = None
    try:
        res = simulate_run(run) if backend is None else simulate_run(run, backend)
        metrics = compute_metrics(res, run.config)
        if run.faults.events:
            from ..faults import fault_metrics

            metrics.update(fault_metrics(res.t, res.channels, run.faults))
        status = "ok"
    except SimulationDiverged as err:
        status, error = "diverged", f"SimulationDiverged: {err}"
    except Exception as err:  # noqa: BLE001 - a sweep records every failure and goes on
        status, error = "failed", f"{type(err).__name__}: {err}"
    return {"key": run.key, "status": status, "error": error, "metrics": metrics,
            "elapsed_s": time.perf_counter() - t0}


def config_toml(cfg: Config) -> dict[str, Any]:
    """``cfg`` as a config-file dict that :func:`~wheelslip.setup.config.load_config` reads back
    into the same configuration (controller fields only where set, so the car still fills the
    controller's model and limits)."""
    data = cfg.model_dump(mode="json", exclude_none=True, exclude={"base_dir", "controller"})
    ctrl = cfg.controller.model_dump(mode="json", exclude_unset=True, exclude_none=True)
    if ctrl:
        data["controller"] = ctrl
    if not data.get("tire"):
        data.pop("tire", None)
    return data


def write_run_config(run: Run, path: str | Path) -> Path:
    """Write the resolved configuration of ``run`` as TOML (for ``wheelslip simulate --config``)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    head = (f"# wheelslip sweep run {run.key}: {run.scenario}, controller {run.controller}, "
            f"seed {run.seed}\n# swept values: {json.dumps(run.params)}\n")
    if run.faults.active:
        head += f"# faults (not part of this file): {json.dumps(run.faults.model_dump())}\n"
    p.write_text(head + tomli_w.dumps(config_toml(run.config)))
    return p
