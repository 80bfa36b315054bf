"""``wheelslip replay``: a log resampled onto the controller period and fed through a controller,
as on the ECU (docs/replay.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReplayError
from ..fmi.factory import make_controller
from ..scenarios import get_scenario
from ..setup import controller_config_for
from ..setup.config import Config, scenario_config
from .inputs import ECU_INPUTS, measurements_from, sample_and_hold
from .logs import ChannelMap, Series, identity_map, read_log, to_si

#: The first columns of replay.csv; the controller's other numeric diagnostics follow (ctrl_*).
REPLAY_COLUMNS = ("t", "motor_torque_cmd", "ctrl_active", "kappa_ref", "kappa_hat", "vx_est")


@dataclass
class Replay:
    """What the controller would have commanded along a log: ``columns`` (name -> array on the
    grid ``columns['t']``, s) and the resampled inputs and logged extras (``logged``, SI)."""

    columns: dict[str, np.ndarray]
    logged: dict[str, np.ndarray]


def resample(si: dict[str, Series], ts: float, stale_after: float) -> tuple[np.ndarray, dict]:
    """Every channel on the grid ``t0 + k ts`` (s) by sample and hold of the latest value
    (:func:`~wheelslip.replay.inputs.sample_and_hold`); ``t0`` is the first time at which every
    ECU input has a sample, the grid ends at the last time every input has one."""
    for c, (t, _) in si.items():
        if t.size == 0 or not np.all(np.diff(t) >= 0) or not np.all(np.isfinite(t)):
            raise ReplayError(f"LOG: channel {c}: expected ascending finite timestamps"
                              + (" (it has no samples)" if t.size == 0 else ""))
    t0 = max(float(si[c][0][0]) for c in ECU_INPUTS)
    t1 = min(float(si[c][0][-1]) for c in ECU_INPUTS)
    n = int(np.floor((t1 - t0) / ts + 1e-9)) + 1
    if n < 2:
        raise ReplayError(f"LOG: expected at least two controller periods ({2 * ts:g} s) in which "
                          f"every ECU input is logged, got {max(t1 - t0, 0.0):g} s")
    grid = t0 + np.arange(n) * ts
    return grid, {c: sample_and_hold(t, v, grid, stale_after) for c, (t, v) in si.items()}


def replay(
    log: Path,
    controller: str,
    cfg: Config,
    *,
    cmap: ChannelMap | None = None,
    dbc: Path | None = None,
    scenario: str | None = None,
) -> Replay:
    """Replay ``log`` through ``controller`` configured for the car ``cfg`` (and ``scenario``'s
    controller settings): one controller step per period ``cfg.simulation.ts`` (s)."""
    cmap = cmap or identity_map()
    if scenario is not None:
        cfg = scenario_config(cfg, get_scenario(scenario))
    si = to_si(log, read_log(log, cmap, dbc), cmap)
    grid, ch = resample(si, cfg.simulation.ts, cmap.stale_after)
    ctrl, first = _controller(controller, cfg)
    ctrl.reset()
    diag_names = [k for k, v in ctrl.diagnostics.items()
                  if isinstance(v, int | float) and k not in REPLAY_COLUMNS]
    cols = {c: np.full(grid.size, np.nan) for c in REPLAY_COLUMNS}
    cols["t"] = grid
    diag = {f"ctrl_{d}": np.full(grid.size, np.nan) for d in diag_names}
    for k, m in enumerate(measurements_from(grid, ch, cfg.vehicle.sensors.wheel_radius)):
        cmd = ctrl.step(m)
        d = ctrl.diagnostics
        cols["motor_torque_cmd"][k] = cmd.motor_torque
        cols["ctrl_active"][k] = float(cmd.active)
        cols["kappa_ref"][k] = cmd.kappa_ref
        cols["kappa_hat"][k] = d.get(f"{first}kappa_hat", np.nan)  # (an FMU may have none)
        cols["vx_est"][k] = d.get("vx_est", m.vx_est)  # the controller's estimate if it has one
        for name in diag_names:
            diag[f"ctrl_{name}"][k] = d[name]
    return Replay({**cols, **diag}, ch)


def _controller(controller: str, cfg: Config) -> tuple[Any, str]:
    """The controller ``controller`` made for the car ``cfg`` and the prefix of the diagnostics
    the first columns show: on a car with more than one motor the coordinator of one built-in
    stack per motor, as simulate runs it, and its first motor's estimate (each motor's own
    columns follow, ``ctrl_<motor>_*``, as simulate records them)."""
    if cfg.vehicle.drivetrain.layout == "rear-axle-lsd":
        return make_controller(controller, controller_config_for(cfg)), ""
    from ..setup.resolve import multi_motor_for

    ctrl = multi_motor_for(cfg, controller)
    return ctrl, f"{ctrl.channels[0].name}_"


def write_outputs(rep: Replay, out: Path, title: str) -> tuple[Path, Path]:
    """DIR/replay.csv (floats written to round trip) and DIR/replay.png."""
    import pandas as pd

    csv = out / "replay.csv"
    extra = {f"logged_{c}": v for c, v in rep.logged.items()
             if c in ("torque_request", "motor_torque_cmd")}
    pd.DataFrame({**rep.columns, **extra}).to_csv(csv, index=False)
    png = out / "replay.png"
    _plot(rep, png, title)
    return csv, png


def _plot(rep: Replay, path: Path, title: str) -> None:
    from ..canvas import new_figure, tight_layout

    c, lg = rep.columns, rep.logged
    t = c["t"]
    fig = new_figure((9, 8))
    ax = fig.subplots(3, 1, sharex=True)
    ax[0].plot(t, lg["torque_request"], color="0.6", lw=1, label="logged driver request")
    if "motor_torque_cmd" in lg:
        ax[0].plot(t, lg["motor_torque_cmd"], color="C1", lw=1, label="logged command")
    ax[0].plot(t, c["motor_torque_cmd"], color="C0", lw=1, ls="--", label="replayed command")
    ax[0].set_ylabel("motor torque (N m)")
    ax[0].legend(loc="best", fontsize=8)
    ax[1].plot(t, 100 * c["kappa_hat"], label="optimal slip estimate kappa_hat")
    ax[1].plot(t, 100 * c["kappa_ref"], label="slip reference kappa_ref")
    if "ctrl_kappa_est" in c:
        ax[1].plot(t, 100 * c["ctrl_kappa_est"], lw=0.8, alpha=0.7, label="rear slip (estimate)")
    ax[1].fill_between(t, 0, 1, where=c["ctrl_active"] > 0.5, transform=ax[1].get_xaxis_transform(),
                       color="C2", alpha=0.12, label="controller active")
    ax[1].set_ylabel("slip (%)")
    ax[1].legend(loc="best", fontsize=8)
    ax[2].plot(t, c["vx_est"], label="vehicle speed estimate vx_est")
    ax[2].set_ylabel("speed (m/s)")
    ax[2].set_xlabel("time (s)")
    ax[2].legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=10)
    tight_layout(fig)
    fig.savefig(path, dpi=110)
