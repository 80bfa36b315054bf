"""``wheelslip sil``: the simulator in this process, the exported C controller in another
(:mod:`wheelslip.sil.ecu`), talking only through a CAN bus (docs/sil.md)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import can
import numpy as np

from ..codegen import build, generate
from ..codegen.dbc import (
    ECU_MESSAGES,
    GROUND_FRAME,
    VEHICLE,
    MotorFrames,
    checksum,
    load_db,
    write_dbc,
)
from ..errors import WheelslipError
from ..faults import FaultEvent
from ..fmi.factory import make_controller
from ..fmi.spec import is_fmu
from ..scenarios import get_scenario
from ..setup import controller_config_for
from ..setup.config import Config, scenario_config
from ..signals import Command, Measurement
from ..sim.runner import simulate
from ..vehicle.params import top_speed
from .protocol import STOP, TICK, TOCK, clock, clock_time, open_bus


class SilError(WheelslipError, RuntimeError):
    """The SIL run cannot go on (ECU silent or gone, bus closed): names the cause."""


#: Why a car with more than one motor has no driver's-request fallback of its inverters.
NO_DRIVER_FALLBACK = ("a car with more than one motor falls back to zero torque ('zero'); the "
                      "driver's request has no per-motor split there")


class BusController:
    """The controller as the simulator sees it over the bus: ``step`` sends the period's input
    frames (DBC scaling; lost with probability ``frame_loss``, delivered ``bus_delay`` s late,
    rounded up to the next period) and a TICK, waits up to ``timeout`` s for the ECU's TOCK and
    returns what the inverter applies: the latest valid command frame (checksum right, alive
    counter moved); once none was valid for ``cmd_timeout`` s, the inverter's fallback:
    ``fallback = "zero"`` (the default) ramps the torque from the last applied one to 0 at
    ``rate`` N m/s and holds 0 (a safe torque off: the driven wheels roll, whatever the road)
    until valid commands return; ``"driver"`` applies the driver's request (clipped to the
    motor's limits), which locks the rear wheels when the ECU is lost under a full
    regenerative request.

    ``faults``: the bus and ECU fault events (:mod:`wheelslip.faults`): ``loss`` (a share of the
    frames both ways lost in the window, default all), ``bus_off`` (no frame to or from the ECU
    in the window, traffic again after it: the recovery), ``checksum`` (the command frames
    arrive with a wrong checksum), ``alive_frozen`` (the ECU's first command frame of the
    window arrives again and again, its alive counter frozen), ``kill`` on ``ecu`` (the ECU
    process is killed at the start; at the end of the window ``restart()`` starts a new one,
    which returns its bus and process, and the run goes on with it; without a duration it stays
    dead). The clock frames are never lost: while the ECU is dead the simulator steps alone."""

    bus_faults = True  #: the simulator's loop leaves the bus and ECU events to this controller

    def __init__(
        self,
        bus: can.BusABC,
        *,
        name: str,
        ts: float,
        torque_limits: tuple[float, float],
        frame_loss: float = 0.0,
        bus_delay: float = 0.0,
        seed: int = 0,
        cmd_timeout: float = 0.02,
        timeout: float = 5.0,
        ecu: subprocess.Popen | None = None,
        log: can.Listener | None = None,
        faults: tuple[FaultEvent, ...] = (),
        restart: Callable[[], tuple[can.BusABC, subprocess.Popen]] | None = None,
        fallback: str = "zero",
        rate: float = math.inf,
        motors: tuple[str, ...] = (),
        motor_rates: tuple[float, ...] = (),
    ) -> None:
        if fallback not in ("zero", "driver"):
            raise ValueError(f"fallback: expected 'zero' or 'driver', got {fallback!r}")
        if motors and fallback == "driver":
            raise ValueError(f"fallback: {NO_DRIVER_FALLBACK}")
        self.fallback, self.rate = fallback, rate
        self.motors = motors
        self.name = name
        self.bus, self.ts, self.lim = bus, ts, torque_limits
        self.loss, self.delay, self.timeout, self.cmd_timeout = (
            frame_loss,
            bus_delay,
            timeout,
            cmd_timeout,
        )
        self.rng = np.random.default_rng(seed)
        self.ecu = ecu
        self.log = log  # the frames as the car's side of the bus sees them (after loss, delay)
        db = load_db(motors)
        self.inputs = [
            db.get_message_by_frame_id(m.frame_id) for m in ECU_MESSAGES if m.sender == VEHICLE
        ]
        #: each motor's inverter (one for a one-motor car), by its command and status frames
        rates = motor_rates or (None,) * max(1, len(motors))
        self.inverters = [Inverter(db, m, r) for m, r in zip(motors or (None,), rates,
                                                             strict=True)]
        self._by_id = {f: inv for inv in self.inverters for f in (inv.cmd.frame_id,
                                                                    inv.slip.frame_id)}
        self.k = 0
        self.out_q: deque = deque()
        self.in_q: deque = deque()
        self.stats = {
            "frames_sent": 0,
            "frames_lost": 0,
            "commands_rejected": 0,
            "inverter_fallback_periods": 0,
        }
        self._fallback = False
        self.faults = tuple(faults)
        self.restart = restart
        self._killed: set[int] = set()  # the kill events done
        self._down: FaultEvent | None = None  # the kill event the ECU is dead for
        self._frozen: dict[tuple[int, int], bytes] = {}  # alive_frozen: the frame it repeats
        self.stats["ecu_restarts"] = 0
        self.stats["frames_corrupted"] = 0

    def reset(self) -> None:
        """The ECU resets itself when it starts; nothing to do on this side."""

    def _lost(self, t: float = -1.0) -> bool:
        for e in self.faults:
            if e.on(t) and e.kind in ("loss", "bus_off"):
                share = 1.0 if e.value is None or e.kind == "bus_off" else e.value
                if share >= 1.0 or self.rng.random() < share:
                    return True
        return self.loss > 0 and self.rng.random() < self.loss

    def _ecu_faults(self, t: float) -> None:
        """Kill the ECU process at a kill event's start; restart it at the event's end."""
        for i, e in enumerate(self.faults):
            if e.kind == "kill" and i not in self._killed and e.on(t):
                self._killed.add(i)
                self._down = e
                if self.ecu is not None:
                    self.ecu.kill()
                    self.ecu.wait()
                    if self.ecu.stderr is not None:
                        self.ecu.stderr.close()
                self.bus.shutdown()
                self.out_q.clear()
                self.in_q.clear()
        down = self._down
        if down is not None and t >= down.end - 1e-9 and self.restart is not None:
            self.bus, self.ecu = self.restart()
            self._down = None
            self.stats["ecu_restarts"] += 1

    def _received(self, t: float, fid: int, data: bytes) -> bytes:
        """A command frame as the bus delivers it under the checksum and alive_frozen faults."""
        if fid != self._by_id[fid].cmd.frame_id:
            return data
        for i, e in enumerate(self.faults):
            if not e.on(t):
                continue
            if e.kind == "alive_frozen":
                data = self._frozen.setdefault((i, fid), data)
            elif e.kind == "checksum":
                buf = bytearray(data)
                buf[7] ^= 0x5A
                data = bytes(buf)
                self.stats["frames_corrupted"] += 1
        return data

    def _due(self, t: float) -> float:
        # at the first period at or after send + delay (the ECU's task reads once a period)
        return t + math.ceil(self.delay / self.ts - 1e-9) * self.ts if self.delay > 0 else t

    def step(self, m: Measurement) -> Command:
        t = self.k * self.ts
        self.k += 1
        if self.faults:
            self._ecu_faults(t)
        if self._down is not None:  # the ECU is dead: no frames, no clock; the inverter alone
            return self._apply(t, m)
        vals = {
            "torque_request": m.torque_request,
            "brake_pedal": m.brake_pedal,
            "steering": m.steering,
            "meas_ax": m.ax,
            "meas_ay": m.ay,
            "meas_yaw_rate": m.yaw_rate,
            "meas_ground_speed": m.ground_speed,
            **{
                f"meas_omega_{p}": float(m.wheel_speed[i])
                for i, p in enumerate("FL FR RL RR".split())
            },
        }
        for msg in self.inputs:
            if msg.name == GROUND_FRAME and not math.isfinite(m.ground_speed):
                continue  # no sensor (or no reading): no frame
            self.stats["frames_sent"] += 1
            if self._lost(t):
                self.stats["frames_lost"] += 1
                continue
            data = msg.encode(
                {
                    s.name: min(max(vals[s.name], s.minimum), s.maximum)
                    if math.isfinite(vals[s.name])
                    else 0.0
                    for s in msg.signals
                }
            )
            self.out_q.append((self._due(t), msg.frame_id, data))
        while self.out_q and self.out_q[0][0] <= t + 1e-12:
            _, fid, data = self.out_q.popleft()
            frame = can.Message(arbitration_id=fid, is_extended_id=False, timestamp=t, data=data)
            self.bus.send(frame)
            if self.log is not None:
                self.log.on_message_received(frame)
        self.bus.send(clock(TICK, t))
        deadline = time.monotonic() + self.timeout
        while True:
            msg = self.bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if msg is None:
                code = None if self.ecu is None else self.ecu.poll()
                raise SilError(
                    f"the ECU process did not answer within {self.timeout} s at "
                    f"t = {t:.3f} s" + ("" if code is None else f" (it exited with {code})")
                )
            if msg.arbitration_id == TOCK and clock_time(msg) == t:
                break
            if msg.arbitration_id in self._by_id:
                self.stats["frames_sent"] += 1
                if self._lost(t):
                    self.stats["frames_lost"] += 1
                    continue
                self.in_q.append((self._due(t), msg.arbitration_id,
                                  self._received(t, msg.arbitration_id, bytes(msg.data))))
        while self.in_q and self.in_q[0][0] <= t + 1e-12:
            _, fid, data = self.in_q.popleft()
            if self.log is not None:
                self.log.on_message_received(
                    can.Message(arbitration_id=fid, is_extended_id=False, timestamp=t, data=data)
                )
            inv = self._by_id[fid]
            if fid == inv.cmd.frame_id:
                if not inv.command(t, data):
                    self.stats["commands_rejected"] += 1
            else:
                inv.status(data)
        return self._apply(t, m)

    def _apply(self, t: float, m: Measurement) -> Command:
        """What the inverters apply at ``t``: each its last valid command, or its fallback."""
        torques, active, fallback = [], False, False
        for inv in self.inverters:
            if inv.stale(t, self.cmd_timeout):  # the fallback (class docstring)
                fallback = True
                if self.fallback == "driver":
                    req = m.torque_request if math.isfinite(m.torque_request) else 0.0
                    inv.applied = min(max(req, self.lim[0]), self.lim[1])
                else:
                    step = (self.rate if inv.rate is None else inv.rate) * self.ts
                    inv.applied = math.copysign(max(abs(inv.applied) - step, 0.0), inv.applied)
            else:
                inv.applied = inv.cmd_value[0]
                active = active or inv.cmd_value[1]
            torques.append(inv.applied)
        self._fallback = fallback
        if fallback:
            self.stats["inverter_fallback_periods"] += 1
        first = self.inverters[0]
        kref = 0.0 if first.stale(t, self.cmd_timeout) else first.slip_value[0]
        return Command(torques[0], active, kref,
                       motor_torques=tuple(torques) if self.motors else None)

    @property
    def diagnostics(self) -> dict:
        """What the bus carries back (kappa_hat, mode, the ECU's fault_code; per motor
        ``<motor>_...`` on a car with more than one) and the inverters' state."""
        out: dict = {}
        for inv in self.inverters:
            key = inv.diag
            kref, khat, esc, code = inv.slip_value
            out.update({key("kappa_hat"): khat, key("kappa_ref"): kref,
                        key("mode_id"): inv.cmd_value[2], key("esc_enabled"): esc,
                        key("fault_code"): code})
            if inv.motor is not None:
                out[key("active")] = float(inv.cmd_value[1])
                out[key("torque_cmd")] = inv.applied
        out["inverter_fallback"] = float(self._fallback)
        out["frames_lost"] = float(self.stats["frames_lost"])
        return out


class Inverter(MotorFrames):
    """One motor's inverter on the bus (None: a one-motor car's): its command and status
    frames, the last valid command (torque N m, active, mode) and when it came (s), the torque
    it applied last, its zero-torque ramp (N m/s; None: the car's), the status the ECU sent."""

    def __init__(self, db, motor: str | None, rate: float | None = None) -> None:
        super().__init__(db, motor)
        self.cmd_value: tuple[float, bool, int] = (0.0, False, 0)
        self.slip_value: tuple[float, float, int, int] = (0.0, 0.0, 0, 0)
        self.alive: int | None = None
        self.t_valid = -math.inf
        self.applied = 0.0
        self.rate = rate

    def stale(self, t: float, timeout: float) -> bool:
        """No valid command for more than ``timeout`` s at ``t``."""
        return t - self.t_valid > timeout + 1e-12

    def command(self, t: float, data: bytes) -> bool:
        """Take a command frame if its checksum is right and its alive counter moved."""
        dec = self.cmd.decode(data, decode_choices=False)
        if dec["checksum"] != checksum(data, self.cmd.frame_id) or dec["alive_counter"] == \
                self.alive:
            return False
        self.alive = dec["alive_counter"]
        sig = self.sig
        self.cmd_value = (float(dec[sig["motor_torque_cmd"]]), bool(dec[sig["ctrl_active"]]),
                          int(dec[sig["mode"]]))
        self.t_valid = t
        return True

    def status(self, data: bytes) -> None:
        d, sig = self.slip.decode(data), self.sig
        self.slip_value = (float(d[sig["kappa_ref"]]), float(d[sig["kappa_hat"]]),
                           int(d[sig["esc_enabled"]]), int(d[sig["fault_code"]]))


#: The longest wait for the started ECU process to connect (s): starting Python and importing
#: the bus and the loader take 1-2 s on an idle 2-core machine, several times that under load.
START_TIMEOUT = 30.0
#: How often that wait looks whether the ECU process is still alive (s).
ACCEPT_POLL = 0.1


def _accept(srv, ecu: subprocess.Popen, start_timeout: float):
    """The ECU process's connection on ``srv``; SilError at once if the process exits first, or
    after ``start_timeout`` s."""
    deadline = time.monotonic() + start_timeout
    while True:
        try:
            sock, _ = srv.accept()
            return sock
        except TimeoutError:
            if ecu.poll() is not None:
                raise SilError(f"the ECU process exited (code {ecu.returncode}) before it "
                               "connected") from None
            if time.monotonic() > deadline:
                raise SilError(f"the ECU process did not connect within {start_timeout} s"
                               ) from None


def run_sil(
    scenario: str,
    controller: str,
    cfg: Config,
    out: Path,
    *,
    bus: str = "virtual",
    frame_loss: float = 0.0,
    bus_delay: float = 0.0,
    seed: int | None = None,
    duration: float | None = None,
    freeze_alive_at: float | None = None,
    timeout: float = 5.0,
    start_timeout: float = START_TIMEOUT,
    fallback: str = "zero",
):
    """Generate and build the C controller into ``out/c`` (an ``fmu:`` controller: the FMU as it
    is, stepped by FMPy in the ECU process), write ``out/wheelslip_ecu.dbc``, start
    the ECU process, log the bus to ``out/bus.log`` (candump, replayable with the DBC) and
    simulate ``scenario`` against it; returns (SimResult, bus stats, wall time s). The ECU
    process is stopped (and killed if it must be) whatever happens. ``timeout``: the longest
    wait for one answer of the running ECU (s); ``start_timeout``: for the started process to
    connect (s; a new Python process and its imports, longer on a loaded machine);
    ``fallback``: the inverter's, see :class:`BusController`. The bus and ECU fault events of
    ``cfg.faults`` act on the bus (a ``kill`` restarts the ECU process mid-run), its sensor and
    actuator events in the loop as in ``simulate``."""
    sc = get_scenario(scenario).within(top_speed(cfg.vehicle))
    run_cfg = scenario_config(cfg, sc)
    motors: tuple[str, ...] = ()
    rates: tuple[float, ...] = ()
    if run_cfg.vehicle.drivetrain.layout != "rear-axle-lsd":  # a car with more than one motor
        if is_fmu(controller):
            raise SilError("--controller: an FMU takes a one-motor car; a car with more than "
                           "one motor runs its export (mpc-esc, mpc, pid-smc, pid)")
        if fallback == "driver":
            raise SilError(f"--fallback: {NO_DRIVER_FALLBACK}")
        motors, rates, which = _car_ecu(run_cfg, controller, out / "c")
        rate = rates[0]
    else:
        ccfg = controller_config_for(run_cfg)
        rate = ccfg.limits.rate_max
        if is_fmu(controller):  # the FMU is the ECU's controller: loaded here first, to fail
            make_controller(controller, ccfg).close()
            which = ["--fmu", controller, "--ts", repr(ccfg.model.Ts)]
        else:
            which = ["--lib", str(build(generate(ccfg, out / "c", controller=controller)))]
    write_dbc(out, motors=motors)
    srv = None
    if bus == "virtual":
        from .tcpbus import listen

        srv, port = listen()
        srv.settimeout(ACCEPT_POLL)
    cmd = [
        sys.executable,
        "-m",
        "wheelslip.sil.ecu",
        *which,
        "--bus",
        bus,
        "--wheel-radius",
        repr(cfg.vehicle.sensors.wheel_radius),
        "--timeout",
        str(timeout),
    ]
    if srv is not None:
        cmd += ["--port", str(port)]
    if freeze_alive_at is not None:
        cmd += ["--freeze-alive-at", repr(freeze_alive_at)]
    live: dict = {"ecu": None, "bus": None}  # the ECU process and its bus now (a kill fault
    # replaces both)

    def start_ecu() -> tuple[can.BusABC, subprocess.Popen]:
        ecu = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
        live["ecu"] = ecu
        sock = None if srv is None else _accept(srv, ecu, start_timeout)
        try:  # the ECU may die between connecting and reporting ready
            b = open_bus(bus, sock=sock)
            live["bus"] = b
            ready = b.recv(timeout=timeout)
        except (can.CanOperationError, OSError) as err:
            raise SilError(f"the bus to the ECU process failed: {err}") from None
        if ready is None or ready.arbitration_id != TOCK:
            raise SilError(f"the ECU process did not report ready within {timeout} s")
        return b, ecu

    log = can.Logger(str(out / "bus.log"))
    try:
        b, ecu = start_ecu()
        v = cfg.vehicle.motor
        ctrl = BusController(
            b,
            name=controller,
            ts=cfg.simulation.ts,
            torque_limits=(-v.regen_torque_max, v.torque_max),
            frame_loss=frame_loss,
            bus_delay=bus_delay,
            seed=cfg.simulation.seed if seed is None else seed,
            timeout=timeout,
            ecu=ecu,
            log=log,
            faults=cfg.faults.on_bus,
            restart=start_ecu,
            fallback=fallback,
            rate=rate,
            motors=motors,
            motor_rates=rates,
        )
        t0 = time.perf_counter()
        try:
            res = simulate(sc, config=cfg, seed=seed, duration=duration, controller_obj=ctrl)
        except can.CanOperationError as err:
            raise SilError(f"the bus to the ECU process failed: {err}") from None
        wall = time.perf_counter() - t0
        res.meta["sil"] = {
            "bus": bus,
            "frame_loss": frame_loss,
            "bus_delay": bus_delay,
            "controller": "exported C, separate process",
        }
        if cfg.faults.on_bus:
            res.meta["sil"]["faults"] = [e.model_dump(mode="json") for e in cfg.faults.on_bus]
        return res, ctrl.stats, wall
    finally:
        b, ecu = live["bus"], live["ecu"]
        if b is not None:
            try:
                b.send(clock(STOP, 0.0))
            except (OSError, can.CanOperationError):
                pass
        if ecu is not None:
            try:
                ecu.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                ecu.kill()
                ecu.wait()
        log.stop()
        if b is not None:
            b.shutdown()
        if srv is not None:
            srv.close()
        if ecu is not None and ecu.stderr is not None:
            ecu.stderr.close()


def _car_ecu(cfg: Config, controller: str, out: Path
             ) -> tuple[tuple[str, ...], tuple[float, ...], list[str]]:
    """The ECU of a car with more than one motor: its export built into ``out``; returns its
    motors, each motor's torque rate limit (N m/s) and the ECU process's arguments."""
    from ..codegen.export import export_car
    from ..codegen.multi import build_car
    from ..setup.resolve import motor_setups, tire_for

    setups = motor_setups(cfg, tire_for(cfg), controller)
    export_car(cfg, out, controller=controller, check=False, source={}, name="car")
    motors = tuple(m.view.name for m in setups)
    rates = tuple(m.controller.limits.rate_max for m in setups)
    return motors, rates, ["--car", str(build_car(out)), "--motors", ",".join(motors)]


def write_sil_outputs(res, cfg, stats: dict, wall: float, out: Path) -> dict:
    """OUT/result.csv, OUT/metrics.json (simulate's keys, plus ``bus``: frame counts, wall time)."""
    from ..sim.metrics import compute_metrics

    res.to_csv(out / "result.csv")
    metrics = compute_metrics(res, cfg)
    metrics["bus"] = {
        **stats,
        "wall_time_s": wall,
        "periods": int(res.t.size),
        "frames_per_s_wall": stats["frames_sent"] / wall if wall > 0 else None,
    }
    (out / "metrics.json").write_text(
        json.dumps(metrics, indent=2, sort_keys=True, default=float) + "\n"
    )
    return metrics
