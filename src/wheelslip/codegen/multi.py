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
import os
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..control.multi import MotorChannel, YawLimit
from ..errors import CodegenError
from ..version import __version__
from .builder import compile_flags, compile_in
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
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}-", dir=dest.parent))
    try:
        shutil.copy(header_dir / "wheelslip_ctrl.h", tmp / "wheelslip_ctrl.h")
        write_sources(layout, tmp)
        compile_in([*compile_flags("double"), *SHARED_FLAGS, "-o", LIB_NAME, "wheelslip_multi.c",
                    "-lm"], tmp, "coordinator build", cc, needs=(*SOURCES, "wheelslip_ctrl.h"))
        (tmp / "manifest.json").write_text(json.dumps(
            {"generator": "wheelslip simulator (coordinator)", "wheelslip_version": __version__,
             "structure": layout.structure()}, indent=2) + "\n")
        try:
            os.rename(tmp, dest)
        except OSError:
            if not (dest / "manifest.json").is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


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
        ("any_active", i32)]})
    return params, state, outs


def fill_params(prm: ctypes.Structure, channels: Sequence[MotorChannel],
                shares: tuple[Sequence[float], Sequence[float]], yaw: YawLimit) -> None:
    """The car's numbers into a ``wheelslip_multi_params``."""
    for j, c in enumerate(channels):
        prm.drive_max[j] = c.drive_max
        prm.regen_max[j] = c.regen_max
        prm.share_drive[j] = shares[0][j]
        prm.share_regen[j] = shares[1][j]
    prm.yaw_limit = int(yaw.on)
    prm.yaw_tolerance = yaw.tolerance
    prm.yaw_band = yaw.band
    prm.wheelbase = yaw.wheelbase
    prm.understeer = yaw.understeer
    prm.yaw_v_min = yaw.v_min


class MultiController:
    """A run's coordinator in C: the coordinator library ``lib_path`` of the run's layout over
    each motor's bound controller (``motors``, :class:`~.loader.BoundController`) and the
    shared speed estimator's (``speed``: its library has ``wheelslip_ctrl_speed``), each
    with its own initialised state; :meth:`kernel_handles` gives compiled code what it needs
    to call ``wheelslip_multi_step``."""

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
        fill_params(self.state.prm, layout.channels, shares, yaw)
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
