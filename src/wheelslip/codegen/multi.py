"""The C coordinator of a car with more than one motor (``wheelslip_multi.c``): one slip
controller per motor under the coordinator of :class:`wheelslip.control.multi.MultiMotorController`,
generated from templates with the car's layout (which wheels each motor drives, the front
motors, the wheel-motor pairs) as constants and its numbers in a parameter struct.

The coordinator calls each motor's controller and the shared speed estimator
(``wheelslip_ctrl_speed``) through function pointers in its state, so the same coordinator
serves the simulator, whose motors' controllers are the run-time-parameter libraries of
:mod:`wheelslip.sim.c_controller` (one per structure, possibly different per motor; set up by
:class:`MultiController`), and the ECU export (:func:`write_car`), whose motors share one
library and whose numbers are constants of ``wheelslip_car.c``.

Why C and not a compiled Python twin: the coordinator is ECU code like the controllers it
drives, and the simulator runs what the ECU runs (the tests hold it equal to the Python
coordinator bit for bit).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..control.multi import MotorChannel, YawLimit
from ..errors import CodegenError
from ..version import __version__
from .builder import build_atomically, compile_flags, compile_in
from .generate import SHARED_FLAGS
from .layout import REALS

#: The coordinator library of the simulator (double build).
LIB_NAME = "libwheelslip_multi.so"
SOURCES = ("wheelslip_multi.h", "wheelslip_multi.c")
SIZEOF_STATE, SIZEOF_PARAMS, SIZEOF_OUTPUTS = 0, 1, 2


@dataclass(frozen=True)
class MultiLayout:
    """What the coordinator's code depends on: the motors' names and channels (their wheels,
    the other axle's, front or rear), the order they step in and the wheel-motor pairs."""

    channels: tuple[MotorChannel, ...]
    pairs: tuple[tuple[int, int], ...]

    @property
    def n(self) -> int:
        return len(self.channels)

    @property
    def order(self) -> list[int]:
        """The rear motors first: their stability scale limits the front ones."""
        return sorted(range(self.n), key=lambda j: self.channels[j].front)

    def structure(self) -> dict[str, Any]:
        return {"wheels": [list(c.wheels) for c in self.channels],
                "others": [list(c.others) for c in self.channels],
                "front": [c.front for c in self.channels], "pairs": [list(p) for p in self.pairs]}

    def context(self) -> dict[str, Any]:
        return {"n": self.n, "motors": [c.name for c in self.channels],
                "channels": self.channels, "order": self.order, "pairs": self.pairs,
                "version": __version__}

    def key(self, stamp: Sequence[str]) -> str:
        """Cache key of the coordinator library of this layout built with ``stamp``."""
        h = hashlib.sha256()
        for part in ("multi", json.dumps(self.structure(), sort_keys=True), *stamp):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:24]


def write_sources(layout: MultiLayout, out: Path, names: Sequence[str] = SOURCES) -> None:
    """Render the coordinator's templates ``names`` into ``out``."""
    from .generate import _environment

    env = _environment()
    ctx = layout.context()
    for name in names:
        (out / name).write_text(env.get_template(name + ".j2").render(**ctx))


def build_library(layout: MultiLayout, header_dir: Path, dest: Path, cc: str) -> None:
    """Write and compile (double, shared) the coordinator of ``layout`` into ``dest``,
    atomically, with the controllers' header from ``header_dir`` (any structure's: the
    coordinator reads only the inputs and outputs, which every structure shares)."""

    def fill(tmp: Path) -> None:
        shutil.copy(header_dir / "wheelslip_ctrl.h", tmp / "wheelslip_ctrl.h")
        write_sources(layout, tmp)
        compile_in([*compile_flags("double"), *SHARED_FLAGS, "-o", LIB_NAME, "wheelslip_multi.c",
                    "-lm"], tmp, "coordinator build", cc, needs=(*SOURCES, "wheelslip_ctrl.h"))
        (tmp / "manifest.json").write_text(json.dumps(
            {"generator": "wheelslip simulator (coordinator)", "wheelslip_version": __version__,
             "structure": layout.structure()}, indent=2) + "\n")

    build_atomically(dest, fill)


def struct_types(n: int, inputs: Any, outputs: Any, real: str = "double"
                 ) -> tuple[type[ctypes.Structure], ...]:
    """The ctypes mirrors of ``wheelslip_multi_params``, ``_state`` and ``_outputs`` for ``n``
    motors, with the controllers' ``inputs`` and ``outputs`` structs."""
    rt = REALS[real]
    i32, vp = ctypes.c_int32, ctypes.c_void_p
    params = type("wheelslip_multi_params", (ctypes.Structure,), {"_fields_": [
        ("drive_max", rt * n), ("regen_max", rt * n), ("share_drive", rt * n),
        ("share_regen", rt * n), ("yaw_limit", i32), ("yaw_tolerance", rt), ("yaw_band", rt),
        ("wheelbase", rt), ("understeer", rt), ("yaw_v_min", rt)]})
    state = type("wheelslip_multi_state", (ctypes.Structure,), {"_fields_": [
        ("motor", vp * n), ("step", vp * n), ("speed_state", vp), ("speed", vp),
        ("prm", params), ("view", inputs * n), ("out", outputs * n), ("speed_out", outputs),
        ("cmd", rt * n), ("active", i32 * n), ("any_active", i32), ("u_prev", rt)]})
    outs = type("wheelslip_multi_outputs", (ctypes.Structure,), {"_fields_": [
        ("motor_torque", rt * n), ("active", i32 * n), ("kappa_ref", rt * n), ("vx_est", rt),
        ("any_active", i32), ("motor", outputs * n)]})
    return params, state, outs


def multi_params(channels: Sequence[MotorChannel],
                 shares: tuple[Sequence[float], Sequence[float]], yaw: YawLimit
                 ) -> dict[str, Any]:
    """The car's numbers, field by field of ``wheelslip_multi_params`` in its order: per-motor
    lists, then scalars (``yaw_limit`` an int)."""
    return {"drive_max": [c.drive_max for c in channels],
            "regen_max": [c.regen_max for c in channels],
            "share_drive": list(shares[0]), "share_regen": list(shares[1]),
            "yaw_limit": int(yaw.on), "yaw_tolerance": yaw.tolerance, "yaw_band": yaw.band,
            "wheelbase": yaw.wheelbase, "understeer": yaw.understeer, "yaw_v_min": yaw.v_min}


def fill_params(prm: ctypes.Structure, numbers: dict[str, Any]) -> None:
    """:func:`multi_params`' numbers into a ``wheelslip_multi_params``."""
    for name, value in numbers.items():
        if isinstance(value, list):
            getattr(prm, name)[:] = value
        else:
            setattr(prm, name, value)


class MultiController:
    """A run's coordinator in C: the coordinator library ``lib_path`` of the run's layout over
    each motor's bound controller (``motors``, :class:`~.loader.BoundController`) and the
    shared speed estimator's (``speed``: its library has ``wheelslip_ctrl_speed``), each
    with its own initialised state; compiled code calls ``wheelslip_multi_step`` at
    :attr:`step_address` on :attr:`state` (:class:`~wheelslip.sim.compiled.ControllerSetup`)."""

    _libs: dict[str, ctypes.CDLL] = {}

    def __init__(self, lib_path: Path, layout: MultiLayout, motors: Sequence[Any], speed: Any,
                 shares: tuple[Sequence[float], Sequence[float]], yaw: YawLimit,
                 diagnostics: Sequence[str]) -> None:
        #: the motors' names and each controller's recorded diagnostics (numeric)
        self.motor_names = tuple(c.name for c in layout.channels)
        self.diagnostics = tuple(diagnostics)
        lib = self._libs.get(str(lib_path))
        if lib is None:
            try:
                lib = self._libs[str(lib_path)] = ctypes.CDLL(str(lib_path))
            except OSError as err:
                raise CodegenError(f"{lib_path}: cannot load the library: {err}") from None
            lib.wheelslip_multi_sizeof.argtypes = [ctypes.c_int32]
            lib.wheelslip_multi_sizeof.restype = ctypes.c_size_t
            lib.wheelslip_multi_reset.argtypes = [ctypes.c_void_p]
        self._lib = lib
        h = [m.kernel_handles() for m in motors]
        hs = speed.kernel_handles()
        if hs["speed"] is None:
            raise CodegenError("the shared speed estimator's library has no wheelslip_ctrl_speed")
        self.inputs_type, self.outputs_type = h[0]["inputs_type"], h[0]["outputs_type"]
        self.params_type, self.state_type, self.multi_outputs_type = struct_types(
            layout.n, self.inputs_type, self.outputs_type)
        for which, cls in ((SIZEOF_STATE, self.state_type), (SIZEOF_PARAMS, self.params_type),
                           (SIZEOF_OUTPUTS, self.multi_outputs_type)):
            if lib.wheelslip_multi_sizeof(which) != ctypes.sizeof(cls):
                raise CodegenError(f"{lib_path}: sizeof({cls.__name__}) is "
                                   f"{lib.wheelslip_multi_sizeof(which)}, expected "
                                   f"{ctypes.sizeof(cls)}")
        self.state = self.state_type()
        self._own: list[Any] = []
        for j, hj in enumerate(h):
            st = self._controller_state(hj)
            self.state.motor[j] = ctypes.addressof(st)
            self.state.step[j] = hj["step"]
        sst = self._controller_state(hs)
        self.state.speed_state = ctypes.addressof(sst)
        self.state.speed = hs["speed"]
        fill_params(self.state.prm, multi_params(layout.channels, shares, yaw))
        lib.wheelslip_multi_reset(ctypes.byref(self.state))
        self.step_address = ctypes.cast(lib.wheelslip_multi_step, ctypes.c_void_p).value

    @property
    def diag_names(self) -> tuple[str, ...]:
        """The recorded diagnostics as :attr:`MultiMotorController.diagnostics` names them:
        the speed estimate, then per motor its controller's, its active flag and command."""
        own = [k for k in self.diagnostics if k not in ("vx_est", "vx_var")]
        return ("vx_est", "vx_var", *(f"{m}_{k}" for m in self.motor_names
                                      for k in (*own, "active", "torque_cmd")))

    def _controller_state(self, h: dict[str, Any]) -> ctypes.Structure:
        """A controller's own state with this run's parameters, initialised (kept alive)."""
        st = h["state_type"]()
        st.prm = h["params"]
        h["init"](ctypes.byref(st))
        self._own.append(st)
        return st


#: The files of a multi-motor car's ECU export (:func:`write_car`) besides its manifest.
CAR_SOURCES = ("wheelslip_ctrl.h", "wheelslip_ctrl.c", "wheelslip_multi.h", "wheelslip_multi.c",
               "wheelslip_car.h", "wheelslip_car.c", "car_main.c", "Makefile")
CAR_LIB = "libwheelslip_car.so"


def _literal(value: Any, kind: str) -> str:
    from .generate import c_real

    return str(int(value)) if kind == "int" else c_real(value)


def _params_literals(rp: Any) -> dict[str, Any]:
    """A run-time build's parameters (:class:`~.generate.RuntimeParams`) as C literals."""
    return {"fields": [(name, _literal(v, kind))
                       for (name, kind), v in zip(rp.fields, rp.values, strict=True)],
            "gains": [_literal(g, "real") for g in rp.gains]}


def write_car(out_dir: str | Path, layout: MultiLayout, motors: Sequence[Any], speed: Any,
              shares: tuple[Sequence[float], Sequence[float]], yaw: YawLimit, *,
              car: str, radius: float, source: dict[str, Any]) -> Path:
    """The ECU export of a car with more than one motor into ``out_dir``: the controllers'
    C (the run-time-parameter build every motor's controller shares, :data:`CAR_SOURCES`), the
    coordinator, ``wheelslip_car.[ch]`` with each motor's parameters, the shared estimator's
    and the coordinator's as constants, a smoke test, a Makefile and ``manifest.json``.
    ``motors``/``speed``: the compiled parameters (:class:`~wheelslip.control.stack.
    ControllerParams`) of each motor's controller and of the estimator; ``car``: its name,
    ``radius``: its wheel radius (m, the smoke test's). CodegenError if the motors'
    controllers differ in structure (one build must serve them all)."""
    from .generate import (
        CFLAGS,
        FLOAT_FLAGS,
        RUNTIME_SOURCES,
        RuntimeBuild,
        c_real,
        runtime_params,
    )

    rps = [runtime_params(cp) for cp in motors]
    srp = runtime_params(speed)
    base = rps[0].structure()
    for c, rp in zip(layout.channels[1:], rps[1:], strict=True):
        if rp.structure() != base:
            raise CodegenError(
                f"export-c: motor {c.name}'s controller differs in structure from motor "
                f"{layout.channels[0].name}'s ({_difference(rp.structure(), base)}); the ECU "
                "export takes motors whose controllers share one build")
    if srp.structure() != base:  # pragma: no cover - coordination() gives it the motors' build
        raise CodegenError("export-c: the shared speed estimator's build differs from the "
                           f"motors' ({_difference(srp.structure(), base)})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    key = rps[0].cache_key((config_stamp(source),))
    tmp = Path(tempfile.mkdtemp(prefix=".ctrl-", dir=out))
    try:  # the controllers' sources: the run-time-parameter build (its manifest replaced)
        RuntimeBuild(motors[0], rps[0], key).write(tmp)
        for name in RUNTIME_SOURCES:
            if name != "wheelslip_bench.c":
                shutil.move(str(tmp / name), out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_sources(layout, out)
    from .generate import _environment

    env = _environment()
    multi = {k: ([c_real(x) for x in v] if isinstance(v, list) else
                 (str(v) if isinstance(v, int) else c_real(v)))
             for k, v in multi_params(layout.channels, shares, yaw).items()}
    ctx = {**layout.context(), "car": car, "name": motors[0].name, "config_hash": key,
           "motor_params": [_params_literals(rp) for rp in rps],
           "speed_params": _params_literals(srp), "multi": multi,
           "drive_max0": f"{layout.channels[0].drive_max:g}", "radius": c_real(radius),
           "spin_wheels": layout.channels[0].wheels, "cflags": CFLAGS,
           "float_flags": FLOAT_FLAGS, "shared_flags": SHARED_FLAGS, "lib": CAR_LIB}
    for name, template in (("wheelslip_car.h", "wheelslip_car.h.j2"),
                           ("wheelslip_car.c", "wheelslip_car.c.j2"),
                           ("car_main.c", "car_main.c.j2"), ("Makefile", "car_Makefile.j2")):
        (out / name).write_text(env.get_template(template).render(**ctx))
    manifest = {"generator": "wheelslip export-c (a car with more than one motor)",
                "wheelslip_version": __version__, "controller": motors[0].name,
                "config_hash": key, "source": source, "car": car,
                "motors": [{"name": c.name, "wheels": list(c.wheels), "front": c.front,
                            "drive_max": c.drive_max, "regen_max": c.regen_max}
                           for c in layout.channels],
                "sample_time": motors[0].config.model.Ts,
                "files": [*CAR_SOURCES, "manifest.json"],
                "build": {"cflags": list(CFLAGS), "library": CAR_LIB}}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return out


def config_stamp(source: dict[str, Any]) -> str:
    """What the export's ``config_hash`` follows besides the controllers' structure: the
    car's whole configuration."""
    return str(source.get("full_config_hash", ""))


def _difference(a: dict[str, Any], b: dict[str, Any]) -> str:
    """The first part of two structures that differs, for the error message."""
    for k in sorted(set(a) | set(b)):
        if a.get(k) != b.get(k):
            return f"{k}: {a.get(k)!r} against {b.get(k)!r}"
    return "equal"


def build_car(out_dir: str | Path, *, real: str = "double", cc: str | None = None) -> Path:
    """Compile the car export's shared library in ``out_dir``; returns its path."""
    out = Path(out_dir)
    lib = CAR_LIB if real == "double" else CAR_LIB.replace(".so", "_float.so")
    compile_in([*compile_flags(real), *SHARED_FLAGS, "-o", lib, "wheelslip_ctrl.c",
                "wheelslip_multi.c", "wheelslip_car.c", "-lm"], out, f"car build ({real})", cc,
               needs=CAR_SOURCES[:6])
    return out / lib


def build_car_smoke(out_dir: str | Path, *, real: str = "double", cc: str | None = None) -> Path:
    """Compile the car export's smoke test (``car_main.c``); returns the executable."""
    out = Path(out_dir)
    exe = "smoke" if real == "double" else "smoke_float"
    compile_in([*compile_flags(real), "-o", exe, "car_main.c", "wheelslip_ctrl.c",
                "wheelslip_multi.c", "wheelslip_car.c", "-lm"], out, f"car smoke build ({real})",
               cc, needs=CAR_SOURCES[:7])
    return out / exe


class CarController:
    """A car export's library (:func:`build_car`) behind the controller interface
    (``reset()``, ``step(measurement) -> Command`` with ``motor_torques``), for tests and
    replays: the ECU's code stepped from Python."""

    def __init__(self, library: str | Path, motors: Sequence[str], real: str = "double"
                 ) -> None:
        from .layout import INPUT_FIELDS, OUTPUT_FIELDS, ctypes_struct

        self.motors = tuple(motors)

        self._lib = lib = ctypes.CDLL(str(library))
        lib.wheelslip_car_sizeof.restype = ctypes.c_size_t
        self._car = ctypes.create_string_buffer(lib.wheelslip_car_sizeof())
        self._in = ctypes_struct("wheelslip_ctrl_inputs", INPUT_FIELDS, real)()
        outputs = ctypes_struct("wheelslip_ctrl_outputs", OUTPUT_FIELDS, real)
        self._out = struct_types(len(self.motors), type(self._in), outputs, real)[2]()
        for fn in ("wheelslip_car_init", "wheelslip_car_reset", "wheelslip_car_step"):
            getattr(lib, fn).restype = None
        lib.wheelslip_car_init(self._car)

    def reset(self) -> None:
        self._lib.wheelslip_car_reset(self._car)

    def step(self, m: Any) -> Any:
        from ..signals import Command
        from .loader import fill_inputs

        fill_inputs(self._in, m)
        self._lib.wheelslip_car_step(self._car, ctypes.byref(self._in), ctypes.byref(self._out))
        o = self._out
        torques = tuple(float(o.motor_torque[j]) for j in range(len(self.motors)))
        return Command(motor_torque=torques[0], active=bool(o.any_active),
                       kappa_ref=float(o.kappa_ref[0]), motor_torques=torques)

    @property
    def diagnostics(self) -> dict[str, Any]:
        """The speed estimate and per motor its controller's telemetry of the last step, named
        as the simulator records them (``<motor>_kappa_hat``, ``<motor>_mode_id``, ...)."""
        o = self._out
        out: dict[str, Any] = {"vx_est": float(o.vx_est)}
        for j, m in enumerate(self.motors):
            c = o.motor[j]
            out.update({f"{m}_kappa_ref": float(c.kappa_ref), f"{m}_kappa_hat": float(c.kappa_hat),
                        f"{m}_mode_id": int(c.mode), f"{m}_esc_enabled": int(c.esc_enabled),
                        f"{m}_fault_code": int(c.fault_code), f"{m}_active": int(o.active[j]),
                        f"{m}_torque_cmd": float(o.motor_torque[j])})
        return out
