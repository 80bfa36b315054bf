"""An FMU (FMI 2.0 co-simulation) as a wheelslip controller: ``reset()``, ``step(measurement)
-> Command`` and ``diagnostics``, the interface the simulator runs every built-in controller
through, so manoeuvres, metrics, the loss-of-control judgement, sweeps, replay and SIL take it
as they are. FMPy loads, instantiates and steps the FMU.

Each sample: the mapped measurement channels are set (converted from SI into the FMU's units),
one ``fmi2DoStep`` of one controller period is taken, and the mapped outputs are read back as the
command applied from this sample on, as the built-in controllers' commands are.

The object holds a loaded library and is not picklable; a sweep sends the controller's name
(``fmu:PATH?map=MAP``) to its workers, and each worker loads the FMU itself.
"""

from __future__ import annotations

import atexit
import ctypes
import math
import shutil
import zipfile
from pathlib import Path
from typing import Any

from ..control.config import ControllerConfig
from ..control.supervisor import MODE_NAMES
from ..errors import FmuError
from ..signals import Command, Measurement
from .channel_map import FmuMap, FmuVar, build_map
from .spec import FmuSpec

_extracted: dict[tuple[str, int, int], Path] = {}


def _fmpy():
    try:
        import fmpy
        import fmpy.fmi2
    except ImportError:
        raise FmuError("fmu: controllers need FMPy (pip install fmpy), not installed") from None
    return fmpy


def read_fmu(path: Path):
    """The modelDescription of the FMU file ``path``, checked to be FMI 2.0 co-simulation;
    FmuError naming the file and the problem otherwise."""
    fmpy = _fmpy()
    if not path.is_file():
        raise FmuError(f"fmu:{path}: file not found" if not path.exists()
                       else f"fmu:{path}: expected an .fmu file, got a directory")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"fmu:{path}: not an FMU (expected a zip archive with "
                       "modelDescription.xml)")
    _check_kind(path)
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as err:  # noqa: BLE001 - FMPy raises plain exceptions for bad XML
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise FmuError(f"fmu:{path}: unreadable modelDescription.xml ({first})") from None
    if md.fmiVersion != "2.0":
        raise FmuError(f"fmu:{path}: FMI version {md.fmiVersion}, expected 2.0 (co-simulation)")
    if md.coSimulation is None:
        raise FmuError(f"fmu:{path}: a model-exchange-only FMU, expected co-simulation (the "
                       "controller's own solver and sample period); export it for co-simulation")
    return md


def _check_kind(path: Path) -> None:
    """FmuError unless the modelDescription says FMI 2.0 with co-simulation (read before FMPy,
    which parses each FMI version its own way)."""
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except KeyError:
        raise FmuError(f"fmu:{path}: not an FMU (no modelDescription.xml in the archive)"
                       ) from None
    except (ET.ParseError, zipfile.BadZipFile) as err:
        raise FmuError(f"fmu:{path}: unreadable modelDescription.xml ({err})") from None
    version = root.get("fmiVersion")
    if version != "2.0":
        raise FmuError(f"fmu:{path}: FMI version {version}, expected 2.0 (co-simulation)")
    if root.find("CoSimulation") is None:
        kind = "a model-exchange-only FMU" if root.find("ModelExchange") is not None else \
            "no co-simulation interface"
        raise FmuError(f"fmu:{path}: {kind}, expected co-simulation (the controller with its own "
                       "sample period); export it for co-simulation")


def _unzip(path: Path) -> Path:
    """The FMU extracted once per process (and file state) into a directory removed at exit."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    d = _extracted.get(key)
    if d is None:
        d = Path(_fmpy().extract(str(path)))
        atexit.register(shutil.rmtree, d, True)
        _extracted[key] = d
    return d


class FmuController:
    """The FMU ``spec`` as a controller for the configuration ``config`` (its period ``Ts`` is
    the communication step; its limits are what :func:`wheelslip.check_controller` holds it to).

    Attributes: ``name`` (the controller name, ``fmu:...``), ``config``, ``map``
    (:class:`~wheelslip.fmi.channel_map.FmuMap`), ``model_description`` (FMPy's).
    """

    def __init__(self, spec: FmuSpec, config: ControllerConfig) -> None:
        self.name = spec.name
        self.config = config
        self.spec = spec
        self.ts = float(config.model.Ts)
        path = spec.path
        md = read_fmu(path)
        self.model_description = md
        de = md.defaultExperiment
        step = getattr(de, "stepSize", None) if de is not None else None
        if step is not None and abs(float(step) - self.ts) > 1e-9 * self.ts:
            raise FmuError(f"fmu:{path}: its step is {float(step):g} s, expected the controller "
                           f"period {self.ts:g} s ([simulation] ts)")
        variables = {v.name: FmuVar(v.name, int(v.valueReference), v.causality, v.type,
                                    v.unit or (v.declaredType.unit if v.declaredType else None))
                     for v in md.modelVariables}
        tool = md.generationTool or ""
        self.map: FmuMap = build_map(spec.map, variables, path,
                                     wheelslip_fmu=tool.startswith("wheelslip"))
        self._log: list[str] = []
        self._open(path, md)
        #: the built-in controller a wheelslip FMU holds (its manifest), for the metrics that
        #: depend on the estimator; None for another tool's FMU
        self.stack: str | None = self._stack(path) if tool.startswith("wheelslip") else None
        self._k = 0
        self._cmd = Command()
        self._diag: dict[str, Any] = {b.channel: 0.0 for b in self.map.diagnostics}
        self._ref_diag = any(b.channel == "kappa_ref" for b in self.map.outputs)
        if self._ref_diag:  # as the C library's diagnostics have it
            self._diag["kappa_ref"] = 0.0
        if "mode_id" in self._diag:
            self._diag["mode"] = MODE_NAMES[0]
        self._initialised = False

    # -- FMPy -------------------------------------------------------------------------------

    def _open(self, path: Path, md) -> None:
        fmpy = _fmpy()
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        def logger(env, instance, status, category, message):  # noqa: ARG001
            if status >= 2 and len(self._log) < 20:  # discard, error, fatal
                self._log.append((message or b"").decode("utf-8", "replace"))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        defaults = fmpy.fmi2.defaultCallbacks
        cb.allocateMemory = defaults.allocateMemory
        cb.freeMemory = defaults.freeMemory
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
        except Exception:  # noqa: BLE001 - then the unformatted message is logged
            pass
        self._callbacks = cb
        try:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(_unzip(path)),
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName="wheelslip")
            fmu.instantiate(callbacks=cb)
        except Exception as err:  # noqa: BLE001 - FMPy: OSError, Exception("Failed to ...")
            raise FmuError(f"fmu:{path}: cannot load or instantiate it ({self._why(err)})"
                           ) from None
        self._fmu = fmu
        m = self.map
        self._in = self._arrays(m.inputs)
        self._out = self._arrays(m.outputs + m.diagnostics)

    @staticmethod
    def _arrays(bindings) -> dict[str, tuple[list, Any, Any]]:
        """Per FMI type: (bindings, value-reference array, value array)."""
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        ctype = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean}
        out = {}
        for t, ct in ctype.items():
            bs = [b for b in bindings if b.var.type == t]
            if bs:
                out[t] = (bs, (fmi2ValueReference * len(bs))(*[b.var.vr for b in bs]),
                          (ct * len(bs))())
        return out

    @staticmethod
    def _stack(path: Path) -> str | None:
        import json

        try:
            doc = json.loads((_unzip(path) / "documentation" / "manifest.json").read_text())
        except (OSError, ValueError):
            return None
        name = doc.get("controller") if isinstance(doc, dict) else None
        return name if isinstance(name, str) else None

    def _why(self, err: BaseException) -> str:
        said = "; ".join(self._log[-2:])
        return f"{err}" + (f"; the FMU says: {said}" if said else "")

    def _call(self, what: str, fn, *args) -> None:
        try:
            fn(*args)
        except Exception as err:  # noqa: BLE001 - FMPy's FMICallException and friends
            t = self._k * self.ts
            raise FmuError(f"{self.name}: {what} at t = {t:.3f} s failed: {self._why(err)}"
                           ) from None

    # -- the controller interface -------------------------------------------------------------

    def reset(self) -> None:
        """Back to the state after instantiation, then initialised with the map's parameters."""
        fmu = self._fmu
        if self._initialised:
            self._call("fmi2Reset", fmu.reset)
        self._call("fmi2SetupExperiment", fmu.setupExperiment, None, 0.0)
        self._call("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        for var, value in self.map.parameters:
            setter = {"Real": fmu.setReal, "Integer": fmu.setInteger,
                      "Boolean": fmu.setBoolean}[var.type]
            self._call(f"setting parameter {var.name}", setter, [var.vr], [value])
        self._call("fmi2ExitInitializationMode", fmu.exitInitializationMode)
        self._initialised = True
        self._k = 0

    def step(self, measurement: Measurement) -> Command:
        """One controller period: inputs set, ``fmi2DoStep(t, Ts)``, outputs read."""
        if not self._initialised:
            self.reset()
        m = measurement
        w = m.wheel_speed
        si = {"meas_omega_FL": w[0], "meas_omega_FR": w[1], "meas_omega_RL": w[2],
              "meas_omega_RR": w[3], "meas_ax": m.ax, "meas_ay": m.ay,
              "meas_yaw_rate": m.yaw_rate, "vx_est": m.vx_est,
              "torque_request": m.torque_request, "brake_pedal": m.brake_pedal,
              "steering": m.steering, "meas_ground_speed": m.ground_speed}
        fmu = self._fmu
        for t, (bs, vr, val) in self._in.items():
            for i, b in enumerate(bs):
                x = float(si[b.channel])
                x = x if b.identity else (x - b.offset) / b.gain
                val[i] = x if t == "Real" else int(round(x)) if math.isfinite(x) else 0
            fn = {"Real": fmu.fmi2SetReal, "Integer": fmu.fmi2SetInteger,
                  "Boolean": fmu.fmi2SetBoolean}[t]
            self._call("setting the inputs", fn, fmu.component, vr, len(bs), val)
        self._call("fmi2DoStep", fmu.fmi2DoStep, fmu.component, self._k * self.ts, self.ts,
                   1)
        self._k += 1
        values: dict[str, float] = {}
        for t, (bs, vr, val) in self._out.items():
            fn = {"Real": fmu.fmi2GetReal, "Integer": fmu.fmi2GetInteger,
                  "Boolean": fmu.fmi2GetBoolean}[t]
            self._call("reading the outputs", fn, fmu.component, vr, len(bs), val)
            for i, b in enumerate(bs):
                x = float(val[i])
                values[b.channel] = x if b.identity else x * b.gain + b.offset
        torque = values["motor_torque_cmd"]
        self._cmd = Command(torque, bool(values.get("ctrl_active", 0.0) > 0.5),
                            values.get("kappa_ref", 0.0))
        if self._ref_diag:
            self._diag["kappa_ref"] = self._cmd.kappa_ref
        for b in self.map.diagnostics:
            v = values[b.channel]
            self._diag[b.channel] = int(v) if b.var.type != "Real" else v
        if "mode_id" in self._diag:
            i = int(self._diag["mode_id"])
            self._diag["mode"] = MODE_NAMES[i] if 0 <= i < len(MODE_NAMES) else str(i)
        return self._cmd

    @property
    def diagnostics(self) -> dict[str, Any]:
        """The mapped diagnostic outputs of the last step (``mode`` named from ``mode_id``)."""
        return dict(self._diag)

    def close(self) -> None:
        """Terminate and free the FMU instance (also at garbage collection)."""
        fmu = getattr(self, "_fmu", None)
        if fmu is not None:
            self._fmu = None
            try:
                if self._initialised:
                    fmu.terminate()
                fmu.freeInstance()
            except Exception:  # noqa: BLE001 - nothing to do about a failing FMU at the end
                pass

    def __del__(self) -> None:
        self.close()
