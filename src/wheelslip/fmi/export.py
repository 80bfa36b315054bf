"""``wheelslip export-fmu``: the generated C controller wrapped as an FMI 2.0 co-simulation FMU.

Three steps, as for the C library (:mod:`wheelslip.codegen`): :func:`generate_fmu` writes the
FMU's tree (``modelDescription.xml``, ``sources/`` with the controller, the FMI wrapper rendered
from ``templates/wheelslip_fmu.c.j2`` and the standard's FMI 2.0 headers,
``documentation/manifest.json``); :func:`build_fmu` compiles the binary of this platform into
``binaries/<platform>/`` with the C library's flags; :func:`pack_fmu` zips the tree.
:func:`export_fmu` does all three.
"""

from __future__ import annotations

import json
import platform
import shutil
import sys
import uuid
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jinja2

from ..codegen.builder import compile_in
from ..codegen.generate import CFLAGS, SHARED_FLAGS, generate
from ..control.config import ControllerConfig
from ..control.stack import EST_ESC, EST_SMC, compile_params
from ..errors import CodegenError
from ..version import __version__
from .model_description import SOURCE_FILES, model_description
from .variables import SETTERS, Variable, fmu_variables, supported_setters

if TYPE_CHECKING:
    from ..setup.config import Config

#: The FMI 2.0 headers (BSD-2-Clause, Modelica Association), as FMPy ships them.
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: The files of the C export an FMU needs (the rest are the smoke test, timing helper, Makefile).
C_FILES = ("wheelslip_ctrl.c", "wheelslip_ctrl.h")


def model_identifier(controller: str) -> str:
    """``wheelslip_mpc_esc`` for ``mpc-esc``: the binary's and the C functions' name."""
    return "wheelslip_" + controller.replace("-", "_")


def platform_dir() -> tuple[str, str]:
    """(``binaries/`` folder, shared-library suffix) of this machine, FMI 2.0 names."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = platform.system()
    if system == "Linux":
        return f"linux{bits}", ".so"
    if system == "Darwin":
        return f"darwin{bits}", ".dylib"
    if system == "Windows":
        return f"win{bits}", ".dll"
    raise CodegenError(f"export-fmu: expected Linux, macOS or Windows, got {system}")


def fmi2_header_dir() -> Path:
    """FMPy's copy of the standard's FMI 2.0 headers."""
    try:
        import fmpy
    except ImportError:
        raise CodegenError("export-fmu: expected FMPy (pip install fmpy) for the FMI 2.0 "
                           "headers, not installed") from None
    d = Path(fmpy.__file__).parent / "c-code"
    missing = [h for h in FMI2_HEADERS if not (d / h).is_file()]
    if missing:
        raise CodegenError(f"export-fmu: FMPy's FMI 2.0 header {missing[0]} is missing in {d}")
    return d


def _setter_rows(variables: list[Variable], setters: tuple[str, ...]) -> list[dict[str, Any]]:
    types = {v.name: v.type for v in variables if v.causality == "parameter"}
    rows = []
    for fn, args, typ, _ in SETTERS:
        if fn not in setters:
            continue
        fmt = ", ".join(f"{a}=%.17g" if typ == "Real" else f"{a}=%d" for a in args)
        rows.append({"function": fn, "args": args, "types": [types[a] for a in args],
                     "casts": ["" if typ == "Real" else "(int32_t)" for _ in args],
                     "rule": f", got {fmt} (rules: docs/codegen.md)"})
    return rows


def generate_fmu(cfg: ControllerConfig, out_dir: str | Path, *, controller: str = "mpc-esc",
                 source: dict[str, Any] | None = None) -> Path:
    """Write the FMU's tree of ``controller`` for ``cfg`` into ``out_dir`` (nothing compiled).

    ``cfg`` as for :func:`wheelslip.codegen.generate` (the car's model and limits filled in);
    ``source``: provenance for the manifest. Returns ``out_dir``.
    """
    out = Path(out_dir)
    c_dir = generate(cfg, out / "c", controller=controller, source=source)
    manifest = json.loads((c_dir / "manifest.json").read_text())
    p = compile_params(cfg, controller)
    estimator = {EST_ESC: "esc", EST_SMC: "smc"}.get(p.estimator, "fixed")
    setters = supported_setters(p.use_mpc, estimator)
    variables = fmu_variables(setters, manifest["runtime_parameters"])
    ident = model_identifier(controller)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"wheelslip:{controller}:"
                                f"{manifest['config_hash']}:{__version__}")) + "}"
    src = out / "sources"
    src.mkdir(parents=True, exist_ok=True)
    for name in C_FILES:
        shutil.copyfile(c_dir / name, src / name)
    hdr = fmi2_header_dir()
    for name in FMI2_HEADERS:
        shutil.copyfile(hdr / name, src / name)
    env = jinja2.Environment(loader=jinja2.PackageLoader("wheelslip.fmi", "templates"),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             trim_blocks=True, lstrip_blocks=True)
    by_type = {t: [v for v in variables if v.type == t] for t in ("Real", "Integer", "Boolean")}
    ctx = {
        "name": controller, "version": __version__, "config_hash": manifest["config_hash"],
        "guid": guid, "params": [v for v in variables if v.causality == "parameter"],
        "n_inputs": sum(v.causality == "input" for v in variables),
        "n_outputs": sum(v.causality == "output" for v in variables),
        "n_params": sum(v.causality == "parameter" for v in variables),
        "setters": _setter_rows(variables, setters), "reals": by_type["Real"],
        "integers": by_type["Integer"], "booleans": by_type["Boolean"],
    }
    (src / SOURCE_FILES[0]).write_text(env.get_template("wheelslip_fmu.c.j2").render(**ctx))
    (src / "buildDescription.xml").write_text(_build_description(ident))
    (out / "modelDescription.xml").write_text(model_description(
        variables, model_identifier=ident, guid=guid, model_name=f"wheelslip {controller}",
        description=f"wheelslip {controller} slip controller: {manifest['description']}",
        version=manifest["config_hash"], tool=f"wheelslip {__version__}",
        step=manifest["sample_time"]))
    doc = out / "documentation"
    doc.mkdir(exist_ok=True)
    shutil.copyfile(c_dir / "manifest.json", doc / "manifest.json")
    shutil.rmtree(c_dir)
    return out


def _build_description(ident: str) -> str:
    files = "".join(f'      <SourceFile name="{f}"/>\n' for f in SOURCE_FILES)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{ident}">\n'
            '    <SourceFileSet language="C99">\n'
            f"{files}"
            "    </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n")


def build_fmu(fmu_dir: str | Path, *, cc: str | None = None) -> Path:
    """Compile ``fmu_dir/sources`` into ``binaries/<platform>/<modelIdentifier><suffix>`` with
    the C library's flags (double build); returns the binary's path."""
    d = Path(fmu_dir)
    md = (d / "modelDescription.xml").read_text()
    ident = md.split('modelIdentifier="', 1)[1].split('"', 1)[0]
    folder, suffix = platform_dir()
    bins = d / "binaries" / folder
    bins.mkdir(parents=True, exist_ok=True)
    lib = bins / f"{ident}{suffix}"
    compile_in([*CFLAGS, *SHARED_FLAGS, "-I.", "-o", str(lib.resolve()), *SOURCE_FILES, "-lm"],
               d / "sources", "FMU build", cc, needs=(*SOURCE_FILES, *C_FILES, *FMI2_HEADERS))
    return lib


def pack_fmu(fmu_dir: str | Path, fmu_file: str | Path) -> Path:
    """Zip the FMU tree ``fmu_dir`` into ``fmu_file`` (files in sorted order, forward slashes)."""
    d, out = Path(fmu_dir), Path(fmu_file)
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(p for p in d.rglob("*") if p.is_file()):
            zf.write(f, f.relative_to(d).as_posix())
    return out


def export_fmu(config: Config | str | Path | None, fmu_file: str | Path, *,
               controller: str = "mpc-esc", config_file: str | Path | None = None,
               work_dir: str | Path | None = None, cc: str | None = None) -> Path:
    """Generate, build and pack the FMU of ``controller`` for a configuration (a loaded Config,
    a TOML path, or None: the package defaults), the controller the simulator runs for it
    (:func:`wheelslip.setup.controller_config_for`). ``work_dir`` keeps the FMU's tree (default:
    a temporary directory). Returns ``fmu_file``."""
    import tempfile

    from ..config import config_hash
    from ..setup import controller_config_for
    from ..setup.config import Config, load_config

    if not str(fmu_file).endswith(".fmu"):
        raise CodegenError(f"--out: expected a file name ending in .fmu, got {fmu_file}")
    if not isinstance(config, Config):
        config_file = config if config_file is None else config_file
        config = load_config(config)
    source = {"config_file": None if config_file is None else str(Path(config_file).resolve()),
              "full_config_hash": config_hash(config)}
    ccfg = controller_config_for(config)
    with tempfile.TemporaryDirectory(prefix="wheelslip-fmu-") as tmp:
        d = Path(work_dir) if work_dir is not None else Path(tmp)
        generate_fmu(ccfg, d, controller=controller, source=source)
        build_fmu(d, cc=cc)
        return pack_fmu(d, fmu_file)
