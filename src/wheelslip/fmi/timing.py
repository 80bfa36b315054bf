"""The ``fmu_step_ns`` figure of ``wheelslip bench``: the cost of one communication step of the
exported FMU as a master pays it, beside ``c_step_ns`` (one ``wheelslip_ctrl_step`` of the C
library) measured the same way.

What is timed: a C loop (``templates/fmu_bench.c``, compiled here) of ``n`` steps, each
``fmi2SetReal`` of the 11 measurement inputs + ``fmi2DoStep`` of one controller period +
``fmi2GetReal`` of the torque command and the slip reference, on the FMU's binary loaded by
FMPy; the same active operating point as ``c_step_ns`` (slip control and ESC running, default
car, ``mpc-esc``), best of 3 after a warm-up. FMPy's own per-call Python overhead (tens of
microseconds) is not in the figure: a Simulink or CarMaker master calls the FMU from C.
"""

from __future__ import annotations

import ctypes
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from ..codegen.builder import compile_in
from ..codegen.generate import CFLAGS, SHARED_FLAGS
from ..signals import Measurement
from .export import FMI2_HEADERS, fmi2_header_dir


def _bench_library(work: Path) -> ctypes.CDLL:
    import importlib.resources
    import shutil

    src = importlib.resources.files("wheelslip.fmi") / "templates" / "fmu_bench.c"
    (work / "fmu_bench.c").write_text(src.read_text())
    for h in FMI2_HEADERS:
        shutil.copyfile(fmi2_header_dir() / h, work / h)
    compile_in([*CFLAGS, *SHARED_FLAGS, "-I.", "-o", "libfmu_bench.so", "fmu_bench.c"], work,
               "FMU timing helper", None, needs=("fmu_bench.c", *FMI2_HEADERS))
    lib = ctypes.CDLL(str(work / "libfmu_bench.so"))
    p = ctypes.c_void_p
    lib.wheelslip_fmu_bench.argtypes = [p, p, p, p, p, ctypes.c_size_t, p, p, ctypes.c_size_t,
                                        p, ctypes.c_double, ctypes.c_long]
    lib.wheelslip_fmu_bench.restype = None
    return lib


def fmu_step_ns(fmu: str | Path | None = None, *, n: int = 1_000_000, repeats: int = 3) -> float:
    """Mean nanoseconds of one FMU communication step (see the module docstring); ``fmu``
    defaults to the ``mpc-esc`` FMU of the package's defaults, exported here."""
    from ..setup import controller_config_for, default_config
    from .adapter import FmuController
    from .export import export_fmu
    from .spec import FmuSpec

    ccfg = controller_config_for(default_config())
    r = ccfg.model.wheel_radius
    meas = Measurement(wheel_speed=np.array([30.0 / r, 30.0 / r, 32.0 / r, 32.2 / r]),
                       vx_est=30.0, torque_request=0.8 * ccfg.limits.torque_max)
    with tempfile.TemporaryDirectory(prefix="wheelslip-fmu-bench-") as tmp:
        work = Path(tmp)
        path = Path(fmu) if fmu is not None else export_fmu(None, work / "bench.fmu")
        ctrl = FmuController(FmuSpec(path), ccfg)
        lib = _bench_library(work)
        ctrl.reset()
        ctrl.step(meas)  # the inputs' values, in the FMU's units
        real_in = ctrl._in["Real"]
        bs, vr_in, u = real_in
        outs = [b for b in ctrl.map.outputs if b.var.type == "Real"]
        vr_out = (ctypes.c_uint * len(outs))(*[b.var.vr for b in outs])
        y = (ctypes.c_double * len(outs))()
        fmu_ = ctrl._fmu
        fn = {name: ctypes.cast(getattr(fmu_.dll, name), ctypes.c_void_p)
              for name in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")}
        best = math.inf
        try:
            for k in range(repeats + 1):
                ctrl.reset()
                t0 = time.perf_counter()
                lib.wheelslip_fmu_bench(fn["fmi2SetReal"], fn["fmi2DoStep"], fn["fmi2GetReal"],
                                        ctypes.c_void_p(fmu_.component), vr_in, len(bs), u,
                                        vr_out, len(outs), y, ctrl.ts, n)
                dt = time.perf_counter() - t0
                if k:  # k = 0 is the warm-up
                    best = min(best, dt)
        finally:
            ctrl.close()
        return 1e9 * best / n


def fmu_step_ns_figure() -> float | None:
    """:func:`fmu_step_ns` rounded to 0.1 ns; None without a C compiler or FMPy."""
    from ..codegen.builder import find_compiler

    try:
        import fmpy  # noqa: F401
    except ImportError:
        return None
    return None if find_compiler() is None else round(fmu_step_ns(), 1)
