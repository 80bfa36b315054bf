"""Loading: the compiled library through ctypes, wrapped as a controller with the Python interface
(``reset()``, ``step(measurement) -> Command``, ``diagnostics``), so the runner can use it in
place of the Python controller.

ctypes is in the standard library and a handful of plain structs needs nothing more (cffi would
add a dependency and a C parser for the same result). The structs are built from
:mod:`.layout` and checked against the library's own ``sizeof`` when it is loaded.
"""

from __future__ import annotations

import ctypes
import json
import math
import time
from pathlib import Path
from typing import Any

from ..control.config import ControllerConfig, controller_config
from ..control.supervisor import MODE_NAMES
from ..errors import CodegenError, ControllerError
from ..rules import SLIP_CLAMP
from ..signals import Command, Measurement
from .generate import LIB_NAMES, RuntimeParams
from .layout import (
    INPUT_FIELDS,
    OUTPUT_FIELDS,
    SIZEOF_INPUTS,
    SIZEOF_OUTPUTS,
    SIZEOF_REAL,
    SIZEOF_STATE,
    STATE_FIELDS,
    ctypes_struct,
)

OK, EINVAL, EUNSUPPORTED = 0, -1, -2


def load(path: str | Path, *, real: str = "double") -> CController:
    """Load a compiled controller: ``path`` is the library, or the export directory (then
    ``real`` picks ``libwheelslip_ctrl.so`` or ``libwheelslip_ctrl_float.so``). The
    ``manifest.json`` next to it supplies the name and the configuration.

    A library is loaded once per path and process (``dlopen``); build into a new directory to
    load changed code.
    """
    p = Path(path)
    if p.is_dir():
        if real not in LIB_NAMES:
            raise CodegenError(f"real: expected 'double' or 'float', got {real!r}")
        p = p / LIB_NAMES[real]
    if not p.is_file():
        raise CodegenError(f"{p}: expected a compiled controller library, file not found")
    mpath = p.parent / "manifest.json"
    try:
        manifest = json.loads(mpath.read_text())
    except FileNotFoundError:
        raise CodegenError(f"{mpath}: expected the manifest next to the library, none") from None
    except json.JSONDecodeError as err:
        raise CodegenError(f"{mpath}: invalid JSON: {err}") from None
    return CController(p, manifest)


def params_struct(structure: dict[str, Any], real: str = "double") -> type[ctypes.Structure]:
    """The ``wheelslip_ctrl_params`` struct of a run-time-parameter build's ``structure``
    (:meth:`wheelslip.codegen.generate.RuntimeParams.structure`): its fields in order, ints
    as ``int32_t``, then the MPC gain row."""
    rt = ctypes.c_float if real == "float" else ctypes.c_double
    spec: list[tuple[str, Any]] = [(name, ctypes.c_int32 if kind == "int" else rt)
                                   for name, kind in structure["fields"]]
    if structure["gain_row"]:
        spec.append(("mpc_gains", rt * structure["gain_row"] * 1))
    return type("wheelslip_ctrl_params", (ctypes.Structure,), {"_fields_": spec})


class CController:
    """The compiled controller behind the Python controller interface.

    Attributes
    ----------
    name : controller name from the manifest (``mpc-esc``, ...).
    config : the ControllerConfig the code was generated from.
    real : ``"double"`` or ``"float"`` (from the library's ``sizeof(ws_real)``).
    manifest : the parsed ``manifest.json``.
    """

    def __init__(self, library: str | Path, manifest: dict[str, Any]) -> None:
        try:
            lib = ctypes.CDLL(str(library))
        except OSError as err:
            raise CodegenError(f"{library}: cannot load the library: {err}") from None
        lib.wheelslip_ctrl_sizeof.argtypes = [ctypes.c_int]
        lib.wheelslip_ctrl_sizeof.restype = ctypes.c_size_t
        size_real = lib.wheelslip_ctrl_sizeof(SIZEOF_REAL)
        real = {8: "double", 4: "float"}.get(size_real)
        if real is None:
            raise CodegenError(f"{library}: sizeof(ws_real) = {size_real}, expected 8 or 4")
        self.real = real
        self._State = ctypes_struct("wheelslip_ctrl_state", STATE_FIELDS, real)
        #: the run-time-parameter build's ``wheelslip_ctrl_params`` (None for an export)
        self.structure: dict[str, Any] | None = manifest.get("structure")
        self.params_type: type[ctypes.Structure] | None = None
        if self.structure is not None:
            self.params_type = params_struct(self.structure, real)
            self._State = type("wheelslip_ctrl_state", (ctypes.Structure,), {
                "_fields_": [*self._State._fields_, ("prm", self.params_type)]})
        self._Inputs = ctypes_struct("wheelslip_ctrl_inputs", INPUT_FIELDS, real)
        self._Outputs = ctypes_struct("wheelslip_ctrl_outputs", OUTPUT_FIELDS, real)
        for which, cls in ((SIZEOF_STATE, self._State), (SIZEOF_INPUTS, self._Inputs),
                           (SIZEOF_OUTPUTS, self._Outputs)):
            if lib.wheelslip_ctrl_sizeof(which) != ctypes.sizeof(cls):
                raise CodegenError(
                    f"{library}: sizeof({cls.__name__}) is {lib.wheelslip_ctrl_sizeof(which)}, "
                    f"expected {ctypes.sizeof(cls)} (layout.py and the library disagree)"
                )
        lib.wheelslip_ctrl_config_hash.restype = ctypes.c_char_p
        chash = lib.wheelslip_ctrl_config_hash().decode()
        if chash != manifest.get("config_hash"):
            raise CodegenError(
                f"{library}: config hash {chash} does not match the manifest's "
                f"{manifest.get('config_hash')!r} (stale build?)"
            )
        rt = ctypes.c_float if real == "float" else ctypes.c_double
        ps, pi, po = (ctypes.POINTER(c) for c in (self._State, self._Inputs, self._Outputs))
        for fn, args, res in (
            ("wheelslip_ctrl_init", [ps], None),
            ("wheelslip_ctrl_reset", [ps], None),
            ("wheelslip_ctrl_step", [ps, pi, po], None),
            ("wheelslip_ctrl_set_lateral_map", [ps, rt, rt], ctypes.c_int32),
            ("wheelslip_ctrl_set_esc_enabled", [ps, ctypes.c_int32], ctypes.c_int32),
            ("wheelslip_ctrl_set_slip_limits", [ps, rt, rt], ctypes.c_int32),
            ("wheelslip_ctrl_set_torque_limits", [ps, rt, rt], ctypes.c_int32),
            ("wheelslip_ctrl_set_enabled", [ps, ctypes.c_int32], ctypes.c_int32),
            ("wheelslip_ctrl_select_gain_set", [ps, ctypes.c_int32], ctypes.c_int32),
            ("wheelslip_ctrl_bench", [ps, pi, po, ctypes.c_long], None),
        ):
            f = getattr(lib, fn)
            f.argtypes = args
            f.restype = res
        #: ``wheelslip_ctrl_speed`` (the speed estimate a multi-motor car shares), if it has it
        self._speed = getattr(lib, "wheelslip_ctrl_speed", None)
        if self._speed is not None:
            self._speed.argtypes = [ps, pi, rt, rt, po]
            self._speed.restype = None
        self._lib = lib
        self.library = Path(library)
        self.manifest = manifest
        self.name: str = manifest["controller"]
        #: the configuration the code was generated from (None: a run-time-parameter build,
        #: whose configuration is what :meth:`set_params` set)
        self.config: ControllerConfig | None = (
            controller_config(manifest["config"], "manifest.json") if "config" in manifest
            else None)
        self.state = self._State()
        self._in = self._Inputs()
        self._out = self._Outputs()
        self._ps = ctypes.byref(self.state)
        self._pi = ctypes.byref(self._in)
        self._po = ctypes.byref(self._out)
        lib.wheelslip_ctrl_init(self._ps)

    def params(self, rp: Any) -> ctypes.Structure:
        """A ``wheelslip_ctrl_params`` holding ``rp``
        (:class:`wheelslip.codegen.generate.RuntimeParams`) for a state's ``prm``;
        CodegenError if this is not a run-time-parameter build of ``rp``'s structure."""
        if self.params_type is None or rp.structure() != self.structure:
            raise CodegenError(f"{self.library}: expected a run-time-parameter build of the "
                               "configuration's structure")
        obj = self.params_type(*rp.values)
        if rp.gain_row:
            obj.mpc_gains[0][:] = rp.gains  # type: ignore[attr-defined]
        return obj

    def set_params(self, rp: Any) -> None:
        """Run-time-parameter build: the configuration's constants ``rp`` into the state, then
        :meth:`init` (run-time parameters to those values, memory reset)."""
        self.state.prm = self.params(rp)  # type: ignore[attr-defined]
        self.init()

    def init(self) -> None:
        """Run-time parameters back to their configured values, then :meth:`reset`."""
        self._lib.wheelslip_ctrl_init(self._ps)

    def reset(self) -> None:
        """Clear the controller memory (keeps the values set with the setters)."""
        self._lib.wheelslip_ctrl_reset(self._ps)

    def step(self, measurement: Measurement) -> Command:
        """One sample through the compiled ``wheelslip_ctrl_step``."""
        fill_inputs(self._in, measurement)
        self._lib.wheelslip_ctrl_step(self._ps, self._pi, self._po)
        o = self._out
        return Command(float(o.motor_torque), bool(o.active), float(o.kappa_ref))

    @property
    def diagnostics(self) -> dict[str, Any]:
        """The keys of :attr:`SlipControlStack.diagnostics`, from the C outputs of the last step."""
        o = self._out
        return {
            "kappa_hat": float(o.kappa_hat),
            "xi": float(o.xi),
            "mode": MODE_NAMES[o.mode],
            "mode_id": int(o.mode),
            "esc_enabled": bool(o.esc_enabled),
            "kappa_est": float(o.kappa_est),
            "kappa_ref": float(o.kappa_ref),
            "smc_s": float(o.smc_s),
            "stability_scale": float(o.stability_scale),
            "beta_est": float(o.beta_est),
            "yaw_rate_error": float(o.yaw_rate_error),
            "esc_hold": int(o.esc_hold),
            "vx_est": float(o.vx_est),
            "vx_var": float(o.vx_var),
            "fault_code": int(o.fault_code),
        }

    def kernel_handles(self) -> dict[str, Any]:
        """What compiled code needs to call ``wheelslip_ctrl_step`` itself (see
        :mod:`wheelslip.sim.compiled`): ``step`` (the function's address), ``init`` (the ctypes
        function ``wheelslip_ctrl_init``), ``speed`` (``wheelslip_ctrl_speed``'s address, None
        if the library has none) and ``state_type``, ``inputs_type``, ``outputs_type``
        (the ctypes struct classes, for allocating a run's own structs and the field offsets)."""
        return {
            "step": ctypes.cast(self._lib.wheelslip_ctrl_step, ctypes.c_void_p).value,
            "speed": (ctypes.cast(self._speed, ctypes.c_void_p).value
                      if self._speed is not None else None),
            "init": self._lib.wheelslip_ctrl_init,
            "state_type": self._State,
            "inputs_type": self._Inputs,
            "outputs_type": self._Outputs,
        }

    def _check(self, rc: int, what: str) -> None:
        if rc == EUNSUPPORTED:
            raise ControllerError(f"{what}: controller {self.name} has no such parameter")
        if rc != OK:
            raise ControllerError(f"{what}: rejected by the controller")

    def set_lateral_map(self, a_kappa: float, a_0: float) -> None:
        """Lateral map (m/s^2); ControllerError unless ``0 <= a_kappa < a_0`` (finite)."""
        rc = self._lib.wheelslip_ctrl_set_lateral_map(self._ps, a_kappa, a_0)
        self._check(rc, f"lateral map: expected 0 <= a_kappa < a_0 (finite), got a_kappa="
                        f"{a_kappa}, a_0={a_0}")

    def set_esc_enabled(self, on: bool) -> None:
        """Extremum seeking on or off (off: the estimate is held)."""
        self._check(self._lib.wheelslip_ctrl_set_esc_enabled(self._ps, int(bool(on))), "esc on/off")

    def set_torque_limits(self, torque_min: float, torque_max: float) -> None:
        """Derate the torque limits (N m) within the configured ones; ControllerError if not
        ``TORQUE_MIN <= torque_min <= 0 <= torque_max <= TORQUE_MAX``."""
        rc = self._lib.wheelslip_ctrl_set_torque_limits(self._ps, torque_min, torque_max)
        self._check(rc, f"torque limits: expected TORQUE_MIN <= torque_min <= 0 <= torque_max <= "
                        f"TORQUE_MAX, got ({torque_min}, {torque_max})")

    def set_enabled(self, on: bool) -> None:
        """Master switch: slip control on, or off (the driver's request within the limits)."""
        self._check(self._lib.wheelslip_ctrl_set_enabled(self._ps, int(bool(on))), "on/off")

    def select_gain_set(self, index: int) -> None:
        """Use MPC gain set ``index`` (0: the exported configuration) from the next step."""
        rc = self._lib.wheelslip_ctrl_select_gain_set(self._ps, int(index))
        n = len(self.manifest.get("gain_sets") or [0])
        self._check(rc, f"gain set: expected 0 <= index < {n}, got {index}")

    def set_slip_limits(self, kappa_min: float, kappa_max: float) -> None:
        """Slip search range of the estimator (-); it must contain the estimator's kappa_init."""
        rc = self._lib.wheelslip_ctrl_set_slip_limits(self._ps, kappa_min, kappa_max)
        self._check(rc, "slip limits: expected 0 <= kappa_min <= kappa_init <= kappa_max < "
                        f"{SLIP_CLAMP}, got ({kappa_min}, {kappa_max})")

    def bench_ns(self, measurement: Measurement, n: int = 1_000_000, repeats: int = 3) -> float:
        """Mean nanoseconds of one compiled step (``n`` steps in one C loop, best of
        ``repeats``, after a warm-up); resets the controller before each run."""
        self.step(measurement)  # fills the inputs struct
        best = math.inf
        for k in range(repeats + 1):
            self.reset()
            t0 = time.perf_counter()
            self._lib.wheelslip_ctrl_bench(self._ps, self._pi, self._po, n)
            dt = time.perf_counter() - t0
            if k:  # k = 0 is the warm-up
                best = min(best, dt)
        return 1e9 * best / n


def fill_inputs(i: ctypes.Structure, measurement: Measurement) -> None:
    """A ``wheelslip_ctrl_inputs`` struct ``i`` from ``measurement``."""
    w = measurement.wheel_speed
    ws = i.wheel_speed  # type: ignore[attr-defined]
    ws[0], ws[1], ws[2], ws[3] = float(w[0]), float(w[1]), float(w[2]), float(w[3])
    i.ax = measurement.ax  # type: ignore[attr-defined]
    i.ay = measurement.ay  # type: ignore[attr-defined]
    i.yaw_rate = measurement.yaw_rate  # type: ignore[attr-defined]
    i.vx_est = measurement.vx_est  # type: ignore[attr-defined]
    i.torque_request = measurement.torque_request  # type: ignore[attr-defined]
    i.brake_pedal = measurement.brake_pedal  # type: ignore[attr-defined]
    i.steering = measurement.steering  # type: ignore[attr-defined]
    i.ground_speed = measurement.ground_speed  # type: ignore[attr-defined]


class BoundController:
    """A structure's library with one configuration's parameters: what the compiled loop's
    :class:`~wheelslip.sim.compiled.ControllerSetup` takes (each run gets its own structs, the
    parameters copied into its state before ``wheelslip_ctrl_init``)."""

    def __init__(self, library: CController, params: RuntimeParams) -> None:
        self.library = library
        self.params = params
        self.name = library.name

    @property
    def diagnostics(self) -> dict[str, Any]:
        """The diagnostics' names and types (:attr:`CController.diagnostics`)."""
        return self.library.diagnostics

    def kernel_handles(self) -> dict[str, Any]:
        """:meth:`CController.kernel_handles` and ``params``, this configuration's
        ``wheelslip_ctrl_params`` for the state's ``prm``."""
        return {**self.library.kernel_handles(), "params": self.library.params(self.params)}
