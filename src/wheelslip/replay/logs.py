"""Reading logs for replay: CSV, MDF4 (asammdf) and CAN logs (python-can + a DBC, cantools),
and MAP.toml, which names a foreign log's channels, their units and offsets (docs/replay.md)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ReplayError
from ..units import UNITS, Source, parse_source
from .inputs import ECU_INPUTS

#: Channel -> (dimension, SI unit, plausible range in SI). Outside it, the map's unit is wrong.
CHANNELS: dict[str, tuple[str, str, tuple[float, float]]] = {
    **{f"meas_omega_{p}": ("angular speed", "rad/s", (-500.0, 1000.0))
       for p in ("FL", "FR", "RL", "RR")},
    "meas_ax": ("acceleration", "m/s^2", (-60.0, 60.0)),
    "meas_ay": ("acceleration", "m/s^2", (-60.0, 60.0)),
    "meas_yaw_rate": ("angular speed", "rad/s", (-10.0, 10.0)),
    "torque_request": ("torque", "N m", (-5000.0, 5000.0)),
    "brake_pedal": ("fraction", "-", (0.0, 1.0)),
    "steering": ("angle", "rad", (-1.6, 1.6)),
}
assert set(CHANNELS) == set(ECU_INPUTS)

#: Logged channels plotted against the replay when the log has them (same names or mapped).
LOGGED_EXTRA = ("motor_torque_cmd",)


@dataclass(frozen=True)
class ChannelMap:
    """The whole map: ECU input -> :class:`Source`, the time channel (CSV) and its unit, a time
    offset (s) and the staleness limit ``stale_after`` (s) of sample and hold."""

    sources: dict[str, Source]
    time: Source
    stale_after: float = 0.05
    extra: dict[str, Source] | None = None


def identity_map() -> ChannelMap:
    """Our own channel names in SI units (simulate's result.csv and the ECU DBC)."""
    return ChannelMap(
        sources={c: Source(c, CHANNELS[c][1]) for c in ECU_INPUTS},
        time=Source("t", "s"), extra={c: Source(c, "N m") for c in LOGGED_EXTRA},
    )


def _source(where: str, entry: object, dimension: str, default_unit: str) -> Source:
    return parse_source(where, entry, dimension, default_unit, ReplayError, "log channel")


def load_map(path: Path) -> ChannelMap:
    """Read MAP.toml (see docs/replay.md); channels it leaves out keep our names and SI units."""
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ReplayError(f"--map {path}: not valid TOML ({err})") from None
    unknown = set(data) - {"time", "channels", "log"}
    if unknown:
        raise ReplayError(f"--map {path}: unknown section [{sorted(unknown)[0]}]; expected "
                          "[time], [channels], [log]")
    base = identity_map()
    chans = data.get("channels", {})
    bad = set(chans) - set(CHANNELS) - set(LOGGED_EXTRA)
    if bad:
        raise ReplayError(f"--map {path}: [channels] {sorted(bad)[0]!r} is not an ECU input; "
                          f"expected one of {', '.join(ECU_INPUTS + LOGGED_EXTRA)}")
    sources = dict(base.sources)
    extra = dict(base.extra or {})
    for c, entry in chans.items():
        dim, si, _ = CHANNELS.get(c, ("torque", "N m", None))
        (sources if c in CHANNELS else extra)[c] = _source(f"--map [channels] {c}", entry, dim, si)
    time = _source("--map [time]", data["time"], "time", "s") if "time" in data else base.time
    stale = data.get("log", {}).get("stale_after", base.stale_after)
    if isinstance(stale, bool) or not isinstance(stale, int | float) or not stale > 0:
        raise ReplayError(f"--map [log] stale_after: expected a positive number of seconds, "
                          f"got {stale!r}")
    return ChannelMap(sources, time, float(stale), extra)


#: One logged channel: timestamps (s, ascending) and values in the log's own units.
Series = tuple[np.ndarray, np.ndarray]


def read_csv(path: Path, cmap: ChannelMap) -> dict[str, Series]:
    """The columns of a CSV log, all stamped with its time column (``cmap.time``)."""
    import pandas as pd

    try:
        df = pd.read_csv(path)
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as err:
        raise ReplayError(f"LOG {path}: not a readable CSV ({str(err).splitlines()[0]})") from None
    if cmap.time.name not in df.columns:
        raise ReplayError(f"LOG {path}: no time column {cmap.time.name!r} (set [time] name in "
                          f"--map); columns: {', '.join(map(str, df.columns[:12]))}")
    t = pd.to_numeric(df[cmap.time.name], errors="coerce").to_numpy(float)
    t = t * UNITS[cmap.time.unit][1] * cmap.time.scale + cmap.time.offset
    out = {}
    for col in df.columns:
        v = pd.to_numeric(df[col], errors="coerce").to_numpy(float)
        out[str(col)] = (t, v)
    return out


def read_mdf(path: Path) -> dict[str, Series]:
    """The channels of an MDF4 file (asammdf), each with its own master timestamps (s)."""
    from asammdf import MDF

    try:
        mdf = MDF(str(path))
    except Exception as err:  # asammdf raises many types for a bad file
        raise ReplayError(f"LOG {path}: not a readable MDF4 file ({err})") from None
    out: dict[str, Series] = {}
    with mdf:
        for name in mdf.channels_db:
            try:
                sig = mdf.get(name)
            except Exception:  # noqa: S112 - an ambiguous or non-numeric channel: not ours
                continue
            if sig.samples.dtype.kind in "fiub":
                out[name] = (np.asarray(sig.timestamps, float), np.asarray(sig.samples, float))
    return out


def write_mdf(t: np.ndarray, channels: dict[str, np.ndarray], path: Path) -> Path:
    """Write ``channels`` (SI, one array per name) stamped ``t`` (s) as an MDF4 file (one group,
    float64 samples, units from :data:`CHANNELS`), e.g. the ECU channels of a result.csv."""
    from asammdf import MDF, Signal

    units = {c: u for c, (_, u, _) in CHANNELS.items()}
    sigs = [Signal(np.asarray(v, float), np.asarray(t, float), name=c, unit=units.get(c, ""))
            for c, v in channels.items()]
    mdf = MDF(version="4.10")
    mdf.append(sigs, comment="wheelslip")
    mdf.save(str(path), overwrite=True)
    mdf.close()
    return path


def read_can(path: Path, dbc: Path) -> dict[str, Series]:
    """The signals of a CAN log (candump .log, .asc, .blf: python-can) decoded with ``dbc``
    (cantools), each stamped with its frames' times (s). Frames the DBC does not know are
    skipped."""
    import can
    import cantools

    try:
        db = cantools.database.load_file(str(dbc))
    except Exception as err:  # cantools raises parser-specific errors
        raise ReplayError(f"--dbc {dbc}: not a readable DBC file ({err})") from None
    if not isinstance(db, cantools.database.can.Database):
        raise ReplayError(f"--dbc {dbc}: a diagnostics database, expected a CAN database (DBC)")
    known = {m.frame_id: m for m in db.messages}
    stamps: dict[str, list[float]] = {}
    values: dict[str, list[float]] = {}
    try:
        for msg in can.LogReader(str(path)):
            m = known.get(msg.arbitration_id)
            if m is None or msg.is_error_frame or msg.is_remote_frame:
                continue
            try:
                dec = m.decode_simple(bytes(msg.data), decode_choices=False)
            except Exception:  # noqa: S112 - a short or corrupt frame: lost, as on the bus
                continue
            for k, v in dec.items():
                stamps.setdefault(k, []).append(msg.timestamp)
                # numbers only without decode_choices; cantools types values more broadly
                values.setdefault(k, []).append(float(v))  # type: ignore[arg-type]
    except (ValueError, OSError) as err:
        raise ReplayError(f"LOG {path}: not a readable CAN log ({err})") from None
    return {k: (np.asarray(stamps[k]), np.asarray(values[k])) for k in stamps}


def read_log(path: Path, cmap: ChannelMap, dbc: Path | None = None) -> dict[str, Series]:
    """Any supported log by its suffix: .csv, .mf4/.mdf, or a CAN log (.log, .asc, .blf) with
    ``dbc``."""
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path, cmap)
    if suffix in (".mf4", ".mdf"):
        return read_mdf(path)
    if suffix in (".log", ".asc", ".blf"):
        if dbc is None:
            raise ReplayError(f"--dbc: expected a DBC file to decode the CAN log {path}")
        return read_can(path, dbc)
    raise ReplayError(f"LOG {path}: expected a .csv, .mf4 or CAN log (.log, .asc, .blf), "
                      f"got {suffix or 'no suffix'}")


def to_si(path: Path, logged: dict[str, Series], cmap: ChannelMap) -> dict[str, Series]:
    """The ECU inputs (and extras the log has) in SI units, checked present and in range."""
    out = {}
    for c, src in cmap.sources.items():
        if src.name not in logged:
            raise ReplayError(f"LOG {path}: channel {c} missing: no log channel {src.name!r} "
                              "(name it in --map [channels])")
        t, v = logged[src.name]
        si = (
            v * (UNITS[src.unit][1] * src.scale) + src.offset
            if (src.unit != CHANNELS[c][1] or src.scale != 1.0 or src.offset != 0.0)
            else v
        )
        lo, hi = CHANNELS[c][2]
        bad = np.flatnonzero((si < lo) | (si > hi))
        if bad.size:
            k = int(bad[0])
            raise ReplayError(f"LOG {path}: channel {c} (log {src.name!r}, unit {src.unit}) out "
                              f"of range: {si[k]:.6g} {CHANNELS[c][1]} at t = {t[k]:.6g} s, "
                              f"expected {lo:g}..{hi:g} {CHANNELS[c][1]} (check its unit and "
                              "offset in --map)")
        out[c] = (t, si)
    for c, src in (cmap.extra or {}).items():
        if src.name in logged:
            t, v = logged[src.name]
            out[c] = (t, v * (UNITS[src.unit][1] * src.scale) + src.offset)
    return out
