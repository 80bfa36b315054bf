"""The channel map of an FMU controller: which FMU variable carries each of wheelslip's channels,
in which unit. A TOML file (docs/fmi.md)::

    [inputs]        # measurement channel = FMU input
    meas_omega_RL = { name = "wRL", unit = "rpm" }
    torque_request = "TqReq"               # a name alone: the FMU variable's declared unit, or SI
    [outputs]       # command channel = FMU output (motor_torque_cmd required)
    motor_torque_cmd = "TqCmd"
    ctrl_active = "TcActive"
    [diagnostics]   # recorded as ctrl_<name>
    kappa_hat = "slipOpt"
    [parameters]    # FMU parameter = value (the FMU's units), set before initialisation
    TcGain = 1.2

An entry's value in SI is ``value * unit factor * scale + offset`` (:mod:`wheelslip.units`). For
an FMU exported by wheelslip every channel has its default (:func:`default_entries`, the C API's
own names); a map then changes only what it names.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..codegen.layout import ECU_CHANNELS
from ..errors import FmuError
from ..units import UNITS, Source, dimension_of, parse_source
from .variables import C_UNITS, fmu_variables

SECTIONS = ("inputs", "outputs", "diagnostics", "parameters")
_VARS = fmu_variables()
#: Measurement channels a controller reads (the FMU's inputs) and the command channels it writes.
INPUT_CHANNELS = tuple(str(v.channel) for v in _VARS if v.causality == "input")
COMMAND_CHANNELS = tuple(c for c in ECU_CHANNELS if c not in INPUT_CHANNELS)
#: The SI unit (a :data:`wheelslip.units.UNITS` name) of each channel; "-" where it has none.
SI_UNIT = {v.channel: (C_UNITS[v.unit][0] or "-") if v.unit else "-" for v in _VARS if v.channel}
#: FMI unit names that are not the names of :data:`wheelslip.units.UNITS`.
FMI_UNIT_ALIASES = {"1": "-", "N.m": "N m", "m/s2": "m/s^2"}


@dataclass(frozen=True)
class FmuVar:
    """An FMU variable as the map needs it (from the modelDescription)."""

    name: str
    vr: int
    causality: str
    type: str  #: "Real", "Integer", "Boolean", ...
    unit: str | None = None


@dataclass(frozen=True)
class Binding:
    """One mapped channel: wheelslip ``channel`` <-> FMU ``var`` read as ``source`` (its unit,
    scale and offset); SI = value * gain + offset."""

    channel: str
    var: FmuVar
    source: Source

    @property
    def gain(self) -> float:
        return self.source.gain

    @property
    def offset(self) -> float:
        return self.source.offset

    @property
    def identity(self) -> bool:
        return self.gain == 1.0 and self.offset == 0.0


@dataclass(frozen=True)
class FmuMap:
    """The whole map: inputs (channel -> FMU input), outputs (FMU output -> command channel),
    diagnostics (FMU output -> ``ctrl_<name>``), parameters (FMU parameter -> value)."""

    inputs: tuple[Binding, ...]
    outputs: tuple[Binding, ...]
    diagnostics: tuple[Binding, ...]
    parameters: tuple[tuple[FmuVar, float | int | bool], ...]


def default_entries() -> dict[str, dict[str, str]]:
    """The map of an FMU exported by wheelslip: each channel to the C API's variable name."""
    out: dict[str, dict[str, str]] = {"inputs": {}, "outputs": {}, "diagnostics": {}}
    for v in _VARS:
        if v.causality == "input":
            out["inputs"][v.channel] = v.name  # type: ignore[index]
        elif v.causality == "output":
            sec = "outputs" if v.channel in COMMAND_CHANNELS else "diagnostics"
            out[sec][v.channel] = v.name  # type: ignore[index]
    return out


def read_map(path: Path | None) -> dict[str, dict]:
    """The sections of a map file (empty without a file); FmuError naming a bad file or section."""
    if path is None:
        return {}
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FmuError(f"--map {path}: file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise FmuError(f"--map {path}: cannot read it ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise FmuError(f"--map {path}: not valid TOML ({err})") from None
    for key, val in data.items():
        if key not in SECTIONS:
            raise FmuError(f"--map {path}: unknown section [{key}]; expected "
                           f"{', '.join(f'[{s}]' for s in SECTIONS)}")
        if not isinstance(val, dict):
            raise FmuError(f"--map {path}: [{key}]: expected a table, got {val!r}")
    return data


def _si_unit(fmu_unit: str | None) -> str | None:
    if fmu_unit is None:
        return None
    u = FMI_UNIT_ALIASES.get(fmu_unit, fmu_unit)
    return u if u in UNITS else None


def _bind(where: str, channel: str, entry: object, variables: dict[str, FmuVar],
          causalities: tuple[str, ...], fmu: Path) -> Binding:
    entry = {"name": entry} if isinstance(entry, str) else entry
    name = entry.get("name") if isinstance(entry, dict) else None
    if not isinstance(entry, dict) or not isinstance(name, str):
        parse_source(where, entry, "fraction", "-", FmuError, "FMU variable")  # its message
        raise FmuError(f"{where}: expected an FMU variable name")  # (not reached)
    var = variables.get(name)
    if var is None:
        which = sorted(v.name for v in variables.values() if v.causality in causalities)
        raise FmuError(f"{where}: {fmu.name} has no variable {name!r} (its "
                       f"{'/'.join(causalities)} variables: {', '.join(which[:12]) or 'none'})")
    if var.causality not in causalities:
        raise FmuError(f"{where}: {name!r} is an {var.causality} of {fmu.name}, expected "
                       f"{' or '.join(causalities)}")
    if var.type not in ("Real", "Integer", "Boolean"):
        raise FmuError(f"{where}: {name!r} is a {var.type}, expected Real, Integer or Boolean")
    si = SI_UNIT.get(channel, "-")
    dim = dimension_of(si) if si in UNITS else "fraction"
    declared = _si_unit(var.unit)
    if declared is not None and dimension_of(declared) != dim and "unit" not in entry:
        raise FmuError(f"{where}: {name!r} is declared in {var.unit} ({dimension_of(declared)}), "
                       f"expected a unit of {dim} for {channel}")
    default = declared if declared is not None and dimension_of(declared) == dim else si
    src = parse_source(where, entry, dim, default, FmuError, "FMU variable")
    return Binding(channel, var, src)


def build_map(path: Path | None, variables: dict[str, FmuVar], fmu: Path, *,
              wheelslip_fmu: bool) -> FmuMap:
    """The map of ``fmu`` (its ``variables`` by name): the defaults of a wheelslip FMU (where it
    has the variable) updated by the file ``path``. FmuError names the entry that cannot be used."""
    data = read_map(path)
    where0 = f"--map {path}" if path is not None else f"{fmu.name} (default map)"
    base = default_entries() if wheelslip_fmu else {"inputs": {}, "outputs": {}, "diagnostics": {}}
    out: dict[str, list[Binding]] = {}
    for sec, causalities, known in (("inputs", ("input",), INPUT_CHANNELS),
                                    ("outputs", ("output",), COMMAND_CHANNELS),
                                    ("diagnostics", ("output", "local"), None)):
        entries = {c: n for c, n in base[sec].items() if n in variables}
        for c, e in data.get(sec, {}).items():
            if known is not None and c not in known:
                raise FmuError(f"{where0}: [{sec}] {c!r} is not a wheelslip channel of that kind; "
                               f"expected one of {', '.join(known)}")
            if sec == "diagnostics" and (c in COMMAND_CHANNELS or c == "mode"):
                raise FmuError(f"{where0}: [diagnostics] {c!r}: expected a diagnostic name, not "
                               "a command channel or 'mode' (map mode_id)")
            entries[c] = e
        out[sec] = [_bind(f"{where0} [{sec}] {c}", c, e, variables, causalities, fmu)
                    for c, e in entries.items()]
    if not any(b.channel == "motor_torque_cmd" for b in out["outputs"]):
        raise FmuError(f"{where0}: [outputs] motor_torque_cmd: expected the FMU output that "
                       "carries the motor torque command, none named")
    params = []
    for pname, value in data.get("parameters", {}).items():
        var = variables.get(pname)
        if var is None or var.causality != "parameter":
            raise FmuError(f"{where0}: [parameters] {pname!r}: {fmu.name} has no parameter of "
                           "that name")
        ok = (isinstance(value, bool) if var.type == "Boolean" else
              isinstance(value, int) and not isinstance(value, bool) if var.type == "Integer"
              else isinstance(value, int | float) and not isinstance(value, bool))
        if not ok:
            raise FmuError(f"{where0}: [parameters] {pname}: expected a {var.type} value, got "
                           f"{value!r}")
        params.append((var, value))
    return FmuMap(tuple(out["inputs"]), tuple(out["outputs"]), tuple(out["diagnostics"]),
                  tuple(params))
