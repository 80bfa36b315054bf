"""The whole closed loop in compiled code: driver, exported C controller, plant, sensors and
recorder in one numba function, ``run_periods`` (one per tire version, :func:`loop_for`). Python
only sets the loop up (plant reset, the sensor noise drawn from the same seeded stream, the
drivers' time tables, the C library) and wraps the recorded array;
:func:`wheelslip.sim.runner.simulate` picks this loop or the Python reference loop, and the tests
hold the two equal channel by channel.

The controller is the exported C library (:mod:`.c_controller`), called through its
``wheelslip_ctrl_step`` function pointer (:func:`_call_step`), or the driver's request within the
torque limits for ``none``; on a car with more than one motor, the C coordinator's
``wheelslip_multi_step`` over each motor's library (:mod:`wheelslip.codegen.multi`). Drivers
are time tables (:class:`ProfileDriver`) or small state machines fed by the measured speed each
period (:class:`SpeedCycleDriver`, the user scenarios' :class:`SpeedTraceDriver`); other drivers
(e.g. the sweep's fault injector) keep the Python loop.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import jit_cache
from ..aot import ahead, ahead_versions
from ..codegen.layout import C_DIAG_FIELD, C_INPUTS, ECU_CHANNELS
from ..jit import imported, intrinsic, njit
from ..scenarios import ProfileDriver, SpeedCycleDriver, TorqueLimits
from ..scenarios.user import SpeedTraceDriver
from ..vehicle import dynamics as D
from ..vehicle import integrate as IN
from ..vehicle import layout as LY
from ..vehicle.plant import RAW_INDEX, Plant
from ..vehicle.sensors import (
    N_RAW,
    GroundSpeedSensor,
    front_axle_speed,
    ground_sample,
    sample_into,
)

ir, types = imported("llvmlite.ir"), imported("numba.core.types")  # for the intrinsic

DRV_TABLE, DRV_SPEED_CYCLE, DRV_SPEED_TRACE = 0, 1, 2
FAULT_NONE, FAULT_HOLD, FAULT_NAN = 0, 1, 2
CTL_C, CTL_PASS = 0, 1
N_ECU = len(ECU_CHANNELS)


@intrinsic
def _call_step(typingctx, fn, state, inputs, outputs):
    """Call the C function at address ``fn`` as ``void f(void *, void *, void *)``."""
    sig = types.void(types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [vp, vp, vp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, vp) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, **jit_cache.NO_NRT)
def pedal_to_torque(throttle, drive, regen):
    """Throttle in [-1, 1] to motor torque request (N m): the scenarios' ``_pedal_to_torque``."""
    throttle = min(1.0, max(-1.0, throttle))
    return throttle * (drive if throttle >= 0.0 else regen)


@njit(cache=True)
def pedal_to_torque_array(throttle, drive, regen):
    """:func:`pedal_to_torque` of each element."""
    out = np.empty(throttle.shape[0])
    for i in range(throttle.shape[0]):
        out[i] = pedal_to_torque(throttle[i], drive, regen)
    return out


@njit(cache=True, **jit_cache.NO_NRT)
def driver_step(kind, k, t, vx, tab, dpar, dst, d):
    """Driver inputs of period ``k`` (time ``t``, s; dashboard speed ``vx``, m/s) into ``d`` =
    (torque request N m, brake pedal, steering rad). ``tab``: per-period tables, ``dpar``:
    parameters, ``dst``: state (see :func:`driver_setup`)."""
    if kind == DRV_TABLE:
        d[0] = tab[0, k]
        d[1] = tab[1, k]
        d[2] = tab[2, k]
    elif kind == DRV_SPEED_CYCLE:  # SpeedCycleDriver.step
        acc = dst[0] != 0.0
        if acc and vx >= dpar[1]:
            acc = False
        elif not acc and vx <= dpar[0]:
            acc = True
        dst[0] = 1.0 if acc else 0.0
        pedal = dpar[2] if acc else -dpar[3]
        d[0] = pedal_to_torque(pedal, dpar[4], dpar[5])
        d[1] = 0.0
        d[2] = 0.0
    else:  # SpeedTraceDriver.step
        err = tab[0, k] - vx
        dt = max(0.0, t - dst[1])
        dst[1] = t
        ki = dpar[1]
        if ki > 0:
            dst[0] = min(1.0 / ki, max(-1.0 / ki, dst[0] + err * dt))
        pedal = dpar[0] * err + ki * dst[0]
        d[0] = pedal_to_torque(pedal, dpar[2], dpar[3])
        d[1] = tab[1, k]
        d[2] = tab[2, k]


def _loop_of(v6: bool):
    """The compiled ``run_periods`` of tire version ``v6`` (a closure over the constant, so
    that only the version in use compiles; numba caches the two apart)."""

    @njit(cache=True, **jit_cache.NO_NRT)  # allocates nothing: its scratch comes from run_loop
    def run_periods(k0, k1, n, ts, x, par, dbuf, dpos, n_sub, dt, out,
                    sbuf, spos, dw, di, q, radius, noise, y,
                    gbuf, gpos, gdelay, gnoise, gval, g_col,
                    dkind, tab, dpar, dst, fkind, flost, fheld, fradius,
                    ckind, cfn, cps, cpi, cpo, cin, cin_idx, coutf, couti, cout_idx, cpar,
                    rec, diag_src, diag_idx, diag_const, vx_col, vx_diag, motor_cmd, status,
                    scratch):
        """Periods ``k0 .. k1-1`` of the closed loop (period ``n`` is recorded, not integrated).

        Plant: ``x``, ``par``, motor delay ring ``dbuf``/``dpos``, ``n_sub`` RK4 steps of ``dt``,
        outputs ``out`` (as :func:`wheelslip.vehicle.integrate.integrate`, tire version ``v6``).
        Sensors: ring ``sbuf``/``spos``, delays ``dw``/``di``, quantisation ``q``, ``noise`` row
        ``k`` for the sample after period ``k``, current sample ``y``. Ground-speed sensor
        (``g_col`` >= 0: its recorded column): ring ``gbuf``/``gpos``, delay ``gdelay``, noise
        ``gnoise[k]`` after period ``k``, current reading ``gval[0]``. Driver:
        :func:`driver_step`; wheel-speed dropouts ``fkind`` (0 none, :data:`FAULT_HOLD`,
        :data:`FAULT_NAN`) of the wheels ``flost[k]`` marks in period ``k``, a lost sample held
        at ``fheld`` (the last good one) or NaN, the front axle's speed recomputed with
        ``fradius`` (the sweep's :class:`~wheelslip.sweep.faults.DropoutDriver`). Controller:
        ``ckind`` C (function ``cfn`` with struct addresses
        ``cps``/``cpi``/``cpo``; ``cin`` the inputs as doubles at ``cin_idx``; outputs as doubles
        ``coutf`` / int32 ``couti`` at ``cout_idx`` = torque, active, kappa_ref) or pass-through
        (torque limits ``cpar``). Recorder: row ``k`` of ``rec``; diagnostic ``j`` from the C
        doubles (``diag_src`` 0), ints (1) or ``diag_const`` (2) at ``diag_idx``; ``vx_col`` >= 0:
        the ECU's ``vx_est`` column, overwritten by the controller's own speed estimate,
        diagnostic ``vx_diag``. ``motor_cmd``: the commands of motors 1.. in ``coutf`` (a
        multi-motor car's coordinator, whose state ``coutf``/``couti`` view; empty else).
        ``scratch``: :func:`loop_scratch`.
        Returns False on divergence with ``status`` = (period, state index)."""
        if v6:  # a constant: numba keeps one branch (one plant compiled, its cached entry)
            integrate = IN.INTEGRATE_MF6
        else:
            integrate = IN.INTEGRATE_MF52
        n_out = out.shape[0]
        nd = diag_src.shape[0]
        u, p4, work, uu, raw, d = scratch
        for k in range(k0, k1 + 1 if k1 == n else k1):
            t = k * ts
            vx_meas = front_axle_speed(radius, y[0], y[1])
            driver_step(dkind, k, t, vx_meas, tab, dpar, dst, d)
            if fkind != FAULT_NONE:  # DropoutDriver.apply: after the driver, before the ECU
                front = False
                for j in range(4):
                    if flost[k, j] != 0:
                        y[j] = fheld[j] if fkind == FAULT_HOLD else np.nan
                        if j < 2:
                            front = True
                    else:
                        fheld[j] = y[j]
                if front:
                    vx_meas = fradius * 0.5 * (y[0] + y[1])
            if ckind == CTL_C:
                for j in range(4):
                    cin[cin_idx[0] + j] = y[j]
                cin[cin_idx[1]] = y[4]
                cin[cin_idx[2]] = y[5]
                cin[cin_idx[3]] = y[6]
                cin[cin_idx[4]] = vx_meas
                cin[cin_idx[5]] = d[0]
                cin[cin_idx[6]] = d[1]
                cin[cin_idx[7]] = d[2]
                if g_col >= 0:
                    cin[cin_idx[8]] = gval[0]
                _call_step(cfn, cps, cpi, cpo)
                torque = coutf[cout_idx[0]]
                active = 1.0 if couti[cout_idx[1]] != 0 else 0.0
                kref = coutf[cout_idx[2]]
            else:  # PassThrough: supervisor.driver_torque
                req = d[0]
                if not math.isfinite(req):
                    torque = 0.0
                else:
                    torque = cpar[0] if req < cpar[0] else (cpar[1] if req > cpar[1] else req)
                active = 0.0
                kref = 0.0
            row = rec[k]
            for j in range(n_out):
                row[j] = out[j]
            e = n_out
            for j in range(N_RAW):
                row[e + j] = y[j]
            row[e + 7] = vx_meas
            row[e + 8] = d[0]
            row[e + 9] = d[1]
            row[e + 10] = d[2]
            row[e + 11] = torque
            row[e + 12] = active
            row[e + 13] = kref
            e += N_ECU
            for j in range(nd):
                s = diag_src[j]
                if s == 0:
                    row[e + j] = coutf[diag_idx[j]]
                elif s == 1:
                    row[e + j] = couti[diag_idx[j]]
                else:
                    row[e + j] = diag_const[j]
            if vx_col >= 0:
                row[vx_col] = row[e + vx_diag]
            if g_col >= 0:
                row[g_col] = gval[0]
            if k == n:
                break
            u[0] = torque
            u[1] = d[1]
            u[2] = d[2]
            for j in range(motor_cmd.shape[0]):  # motors 1.. of a multi-motor car
                u[3 + j] = coutf[motor_cmd[j]]
            bad = integrate(x, t, u, par, dbuf, dpos, n_sub, dt, out, p4, work, uu)
            if bad >= 0:
                status[0] = k
                status[1] = bad
                return False
            for j in range(N_RAW):
                raw[j] = out[RAW_INDEX[j]]
            sample_into(sbuf, spos, dw, di, q, noise[k], raw, y)
            if g_col >= 0:
                gval[0] = ground_sample(gbuf, gpos, gdelay, out[LY.O_VX], gnoise[k])
        return True

    return run_periods


def loop_scratch(par: np.ndarray) -> tuple[np.ndarray, ...]:
    """The scratch arrays of ``run_periods`` for the plant parameters ``par``: plant inputs,
    the tire rows and the integrator's work (:func:`wheelslip.vehicle.integrate.new_work`:
    nothing to reuse yet), its inputs, the raw sensor vector and the driver's inputs."""
    return (np.empty(LY.NU), D.tire_rows_entry(par), IN.new_work(), np.empty(LY.NU),
            np.empty(N_RAW), np.empty(3))


#: The compiled loops, indexed by :func:`wheelslip.vehicle.integrate.tire_version`.
_LOOPS = (_loop_of(False), _loop_of(True))
_F1, _F2, _I1 = "f8[::1]", "f8[:, ::1]", "i8[::1]"
#: ``run_periods``'s signature (its arguments in order; the one :func:`run_loop` passes)
RUN_PERIODS_SIGNATURE = "b1(" + ", ".join((
    "i8", "i8", "i8", "f8", _F1, _F1, _F2, _I1, "i8", "f8", _F1,  # periods, plant
    _F2, _I1, "i8", "i8", "f8", "f8", _F2, _F1,  # sensors
    _F1, _I1, "i8", _F1, _F1, "i8",  # ground-speed sensor
    "i8", _F2, _F1, _F1, "i8", "u1[:, ::1]", _F1, "f8",  # driver, dropouts
    "i8", "i8", "i8", "i8", "i8", _F1, _I1, _F1, "i4[::1]", _I1, _F1,  # controller
    _F2, _I1, _I1, _F1, "i8", "i8", _I1, _I1,  # recorder, motors, status
    f"Tuple(({_F1}, {_F2}, {_F2}, {_F1}, {_F1}, {_F1}))",  # scratch
)) + ")"
#: ... as called from Python (built ahead of time, :mod:`wheelslip.aot`)
_LOOP_ENTRIES = ahead_versions("run_periods", _LOOPS, RUN_PERIODS_SIGNATURE)
pedal_to_torque_array_entry = ahead("pedal_to_torque_array", pedal_to_torque_array,
                                    "f8[::1](f8[::1], f8, f8)")


def loop_for(par: np.ndarray):
    """The compiled ``run_periods`` for the tire version of the plant parameter vector ``par``."""
    return _LOOP_ENTRIES[IN.tire_version(par)]


@dataclass
class DriverTables:
    """A driver as the compiled loop runs it (:func:`driver_step`), with its wheel-speed
    dropouts (``fault`` :data:`FAULT_NONE`, or the lost samples ``lost[k, wheel]``)."""

    kind: int
    tab: np.ndarray  #: (3, n + 1) per-period tables
    par: np.ndarray
    state: np.ndarray
    fault: int = FAULT_NONE
    lost: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((1, 4), np.uint8))
    held: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(4))
    radius: float = 0.0


def knows_driver(driver: Any) -> bool:
    """Whether :func:`driver_setup` runs ``driver``: a :data:`DRIVERS` type (exact: a subclass
    may change ``step``), or a dropout wrapper (``compiled_dropouts``, the sweep's
    :class:`~wheelslip.sweep.faults.DropoutDriver`) around one."""
    if getattr(type(driver), "compiled_dropouts", None) is not None:
        driver = getattr(driver, "inner", None)
    return type(driver) in DRIVERS


def driver_setup(driver: Any, limits: TorqueLimits, t: np.ndarray) -> DriverTables | None:
    """Tables, parameters and state of a reset ``driver`` at the period times ``t`` (s), or
    None for a driver the compiled loop does not know (:func:`knows_driver`)."""
    if getattr(type(driver), "compiled_dropouts", None) is not None:
        inner, lost, nan_mode, radius = driver.compiled_dropouts(t.shape[0])
        tables = driver_setup(inner, limits, t)
        if tables is None:
            return None
        tables.fault = FAULT_NAN if nan_mode else FAULT_HOLD
        tables.lost = np.ascontiguousarray(lost, dtype=np.uint8)
        tables.radius = float(radius)
        return tables
    kind = type(driver)
    if kind is ProfileDriver:
        throttle = np.interp(t, driver.throttle.t, driver.throttle.value)
        brake = np.interp(t, driver.brake.t, driver.brake.value)
        tab = np.vstack([pedal_to_torque_array_entry(throttle, limits.drive, limits.regen),
                         np.minimum(1.0, np.maximum(0.0, brake)),
                         np.interp(t, driver.steering.t, driver.steering.value)])
        return DriverTables(DRV_TABLE, tab, np.zeros(1), np.zeros(1))
    if kind is SpeedCycleDriver:
        par = np.array([driver.v_low, driver.v_high, driver.throttle, driver.regen,
                        limits.drive, limits.regen], dtype=np.float64)
        state = np.array([1.0 if driver.accelerating else 0.0])
        return DriverTables(DRV_SPEED_CYCLE, np.zeros((3, 1)), par, state)
    if kind is SpeedTraceDriver:
        brake = np.interp(t, driver.brake.t, driver.brake.value)
        tab = np.vstack([np.interp(t, driver.speed.t, driver.speed.value),
                         np.minimum(1.0, np.maximum(0.0, brake)),
                         np.interp(t, driver.steering.t, driver.steering.value)])
        par = np.array([driver.kp, driver.ki, limits.drive, limits.regen], dtype=np.float64)
        return DriverTables(DRV_SPEED_TRACE, tab, par, np.array([driver._integral,
                                                                  driver._t_last]))
    return None


#: The driver types the compiled loop runs (:func:`driver_step`).
DRIVERS = (ProfileDriver, SpeedCycleDriver, SpeedTraceDriver)


def _double_index(struct: type, name: str) -> int:
    """Index of double field ``name`` of a ctypes ``struct`` in its float64 view."""
    off = getattr(struct, name).offset
    assert off % 8 == 0, name  # doubles of the double build are 8-byte aligned
    return off // 8


def _view(address: int, struct: type, dtype: Any) -> np.ndarray:
    """The struct of type ``struct`` at ``address`` as an array of ``dtype`` (no copy)."""
    n = ctypes.sizeof(struct) // np.dtype(dtype).itemsize
    return np.ctypeslib.as_array((np.ctypeslib.as_ctypes_type(dtype) * n).from_address(address))


class ControllerSetup:
    """The controller side of ``run_periods``: a C library's step function with this run's
    own (initialised) structs, or pass-through within the torque ``limits`` (min, max; N m)
    recording the ``constants`` as its diagnostics. Raises KeyError if a diagnostic has no C
    field. (Nothing of :mod:`wheelslip.control` is imported here: this module's imports stamp
    its numba cache.)"""

    def __init__(self, diag_names: tuple[str, ...] = (), *, c_ctrl: Any = None,
                 limits: tuple[float, float] = (0.0, 0.0),
                 constants: dict[str, Any] | None = None, multi: Any = None) -> None:
        self.diag_names = diag_names
        self.c_ctrl = c_ctrl
        nd = len(diag_names)
        self.diag_src = np.full(nd, 2, dtype=np.int64)
        self.diag_idx = np.zeros(nd, dtype=np.int64)
        self.diag_const = np.zeros(nd)
        self.cpar = np.zeros(2)
        self.motor_cmd = np.zeros(0, dtype=np.int64)
        if multi is not None:
            self._multi(multi)
        elif c_ctrl is not None:
            h = c_ctrl.kernel_handles()
            ti, to = h["inputs_type"], h["outputs_type"]
            self.kind = CTL_C
            # this run's own structs (a shared controller object may serve several runs)
            self._structs = (h["state_type"](), ti(), to())
            if h.get("params") is not None:  # the run-time-parameter build: this configuration
                self._structs[0].prm = h["params"]
            h["init"](ctypes.byref(self._structs[0]))  # configured parameters, cleared memory
            self.fn = h["step"]
            self.ps, self.pi, self.po = (ctypes.addressof(x) for x in self._structs)
            self.cin = _view(self.pi, ti, np.float64)
            self.coutf = _view(self.po, to, np.float64)
            self.couti = _view(self.po, to, np.int32)
            self.cin_idx = np.array([_double_index(ti, f) for f in C_INPUTS], dtype=np.int64)
            # no reading until the loop writes one (a car without the sensor: never)
            self.cin[self.cin_idx[C_INPUTS.index("ground_speed")]] = math.nan
            for j, name in enumerate(diag_names):
                self.diag_src[j], self.diag_idx[j] = _diag_source(to, name)
            self.cout_idx = np.array([_double_index(to, "motor_torque"),
                                      to.active.offset // 4,
                                      _double_index(to, "kappa_ref")], dtype=np.int64)
        else:
            self.kind = CTL_PASS
            self.fn = self.ps = self.pi = self.po = 0
            self.cin = self.coutf = np.zeros(1)
            self.couti = np.zeros(1, dtype=np.int32)
            self.cin_idx = np.zeros(len(C_INPUTS), dtype=np.int64)
            self.cout_idx = np.zeros(3, dtype=np.int64)
            self.cpar[:] = limits
            const = constants or {}
            self.diag_const[:] = [float(const[name]) for name in diag_names]

    def _multi(self, mc: Any) -> None:
        """A multi-motor car's C coordinator ``mc`` (:class:`~wheelslip.codegen.multi.
        MultiController`): its step with its state, this run's inputs and outputs; the loop
        reads the commands and the recorded diagnostics (``mc.diag_names``, as the Python
        coordinator names them) from the coordinator's state."""
        assert LY.motor_input(1) == 3  # run_periods writes motor j's command at u[2 + j]
        ti, st, to = mc.inputs_type, mc.state_type, mc.outputs_type
        self.kind = CTL_C
        self.c_ctrl = mc
        self.diag_names = mc.diag_names
        self._structs = (mc, ti(), mc.multi_outputs_type())
        self.fn = mc.step_address
        self.ps = ctypes.addressof(mc.state)
        self.pi, self.po = (ctypes.addressof(x) for x in self._structs[1:])
        self.cin = _view(self.pi, ti, np.float64)
        self.coutf = _view(self.ps, st, np.float64)
        self.couti = _view(self.ps, st, np.int32)
        self.cin_idx = np.array([_double_index(ti, f) for f in C_INPUTS], dtype=np.int64)
        self.cin[self.cin_idx[C_INPUTS.index("ground_speed")]] = math.nan
        speed, n_out = st.speed_out.offset, ctypes.sizeof(to)
        at = [_diag_source(to, "vx_est", speed), _diag_source(to, "vx_var", speed)]
        for j in range(len(mc.motor_names)):
            at += [_diag_source(to, k, st.out.offset + j * n_out) for k in mc.diagnostics
                   if k not in ("vx_est", "vx_var")]
            at += [_diag_source(st, "active", index=j), _diag_source(st, "cmd", index=j)]
        assert len(at) == len(self.diag_names), (len(at), self.diag_names)
        self.diag_src = np.array([a for a, _ in at], dtype=np.int64)
        self.diag_idx = np.array([b for _, b in at], dtype=np.int64)
        self.diag_const = np.zeros(len(at))
        self.cout_idx = np.array([_diag_source(st, "cmd")[1], _diag_source(st, "any_active")[1],
                                  _diag_source(to, "kappa_ref", st.out.offset)[1]],
                                 dtype=np.int64)
        self.motor_cmd = np.array([_diag_source(st, "cmd", index=j)[1]
                                   for j in range(1, len(mc.motor_names))], dtype=np.int64)


def _diag_source(struct: Any, name: str, base: int = 0, index: int = 0) -> tuple[int, int]:
    """Where the loop reads diagnostic ``name`` (an output field, :data:`C_DIAG_FIELD`) of a
    ctypes ``struct`` that sits ``base`` bytes into the viewed memory (element ``index`` of an
    array field): ``(1, int32 index)`` for an int field, ``(0, double index)`` else. KeyError
    if the struct has no such field."""
    f = C_DIAG_FIELD.get(name, name)
    kinds = dict(struct._fields_)
    if f not in kinds:
        raise KeyError(f"diagnostic {name}: no C output field {f}")
    kind = kinds[f]
    if issubclass(kind, ctypes.Array):  # an array field: its element's
        kind = kind._type_
    offset = base + getattr(struct, f).offset + index * ctypes.sizeof(kind)
    if kind is ctypes.c_int32:
        return 1, offset // 4
    assert offset % 8 == 0, name  # doubles of the double build are 8-byte aligned
    return 0, offset // 8


def run_loop(plant: Plant, drv: DriverTables, ctl: ControllerSetup, rec: np.ndarray, n: int,
             seed: int, progress: Any = None) -> tuple[int, int] | None:
    """Run the closed loop from a freshly reset ``plant`` (its first measurement is in its
    sensors) for ``n`` periods, recording into ``rec`` (rows 0..n); None, or (period, state
    index) of a divergence. ``progress`` is called about a hundred times. A car with a
    ground-speed sensor (reset here with the sensor ``seed``, from the plant's first speed)
    records its reading in the last column."""
    loop = loop_for(plant.par)
    scratch = loop_scratch(plant.par)
    ts = plant.ts
    sens = plant.sensors
    if sens.params.ground_speed:
        ground = GroundSpeedSensor(sens.params)
        gval = np.array([ground.reset(float(plant.outputs[LY.O_VX]), seed)])
        gbuf, gpos, gdelay, gnoise = ground.buf, ground.pos, ground.delay, ground.take_noise(n)
        g_col = rec.shape[1] - 1
    else:
        gval = np.array([math.nan])
        gbuf, gpos, gdelay, gnoise, g_col = np.zeros(1), np.zeros(1, np.int64), 0, np.zeros(1), -1
    y = plant.sample.copy()
    drv.held[:] = y[:4]  # a dropout in the first period holds the first sample
    noise = sens.take_noise(n)
    n_plant = len(plant.channels)
    has_vx = "vx_est" in ctl.diag_names  # the controller's own speed estimate is the ECU's
    vx_col = n_plant + 7 if has_vx else -1
    vx_diag = ctl.diag_names.index("vx_est") if has_vx else -1
    status = np.zeros(2, dtype=np.int64)
    every = n + 1 if progress is None else max(1, n // 100)
    k0 = 0
    while True:
        k1 = min(n, k0 + every)
        ok = loop(
            k0, k1, n, ts, plant.state, plant.par, plant.delay_buf, plant.delay_pos, plant.n_sub,
            plant.dt, plant.outputs,
            sens.buf, sens.pos, sens.delay_wheel, sens.delay_imu, sens.quantisation,
            sens.radius, noise, y,
            gbuf, gpos, gdelay, gnoise, gval, g_col,
            drv.kind, drv.tab, drv.par, drv.state, drv.fault, drv.lost, drv.held, drv.radius,
            ctl.kind, ctl.fn, ctl.ps, ctl.pi, ctl.po, ctl.cin, ctl.cin_idx, ctl.coutf, ctl.couti,
            ctl.cout_idx, ctl.cpar,
            rec, ctl.diag_src, ctl.diag_idx, ctl.diag_const, vx_col, vx_diag, ctl.motor_cmd,
            status, scratch,
        )
        if not ok:
            plant.set_period(int(status[0]) + 1)
            return int(status[0]), int(status[1])
        if progress is not None and k1 < n:
            progress(k1 / n)
        if k1 == n:
            break
        k0 = k1
    plant.set_period(n)
    return None
