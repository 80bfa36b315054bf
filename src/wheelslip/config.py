"""Configuration: strict pydantic models loaded from TOML, validated once, hashed for provenance.

Every section model derives from :class:`StrictModel` (unknown keys rejected, frozen). Validation
errors become a one-line :class:`~wheelslip.errors.ConfigError` naming the field (dotted path), what
was expected and what was received.
"""

from __future__ import annotations

import copy
import difflib
import functools
import hashlib
import json
import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from .errors import ConfigError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys are errors, instances are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


_PYDANTIC_WORDS = {
    "Input should be greater than or equal to": "expected a number >=",
    "Input should be greater than": "expected a number >",
    "Input should be less than or equal to": "expected a number <=",
    "Input should be less than": "expected a number <",
    "Input should be a valid number, unable to parse string as a number": "expected a number",
    "Input should be a valid integer": "expected an integer",
    "Input should be a valid boolean": "expected true or false",
    "Input should be a valid string": "expected a string",
    "Input should be a valid list": "expected a list",
    "Input should be": "expected",
}


def _fields_at(model: type[BaseModel] | None, loc: tuple) -> list[str] | None:
    """The keys valid at ``loc`` (a path of field names below ``model``), if known."""
    for part in loc:
        if isinstance(part, int) and model is not None:  # an entry of a list of models
            continue
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return None
        ann = model.model_fields[part].annotation
        args = [a for a in getattr(ann, "__args__", ()) if isinstance(a, type)]
        model = next((a for a in [ann, *args] if isinstance(a, type)
                      and issubclass(a, BaseModel)), None)
    return None if model is None else [k for k in model.model_fields if k != "base_dir"]


def format_validation_error(err: ValidationError, source: str = "", model: type[BaseModel] | None
                            = None, prefix: str = "") -> str:
    """One line: ``source: field.path: expected ..., got value`` for the first error (+N more);
    an unknown key lists the valid keys (when ``model`` is given). ``prefix`` goes before the
    dotted path (``vehicle.``)."""
    errors = err.errors()
    # an unknown key comes first: a misspelt key is also reported as the key it missed
    first = next((e for e in errors if e.get("type") == "extra_forbidden"), errors[0])
    loc_t = tuple(first["loc"])
    loc = prefix + ".".join(str(p) for p in loc_t) if loc_t else prefix.rstrip(".") or "<root>"
    msg = str(first["msg"]).removeprefix("Value error, ")
    last = str(loc_t[-1]) if loc_t else ""
    msg = msg.removeprefix(f"{last}: ") if last else msg
    named = re.match(r"([A-Za-z_]\w*): ", msg)  # a model validator naming its key: tire.LMUX
    if named and first.get("type") == "value_error":
        loc, msg = f"{loc}.{named[1]}", msg[named.end():]
    got = first.get("input")
    if first.get("type") == "extra_forbidden":
        valid = _fields_at(model, loc_t[:-1])
        near = difflib.get_close_matches(last, valid or [], n=1)
        msg = (f"unknown key {last!r}" + (f" (valid keys: {', '.join(valid)})" if valid else "")
               + (f"; did you mean {near[0]!r}?" if near else ""))
        got_s = ""
    else:
        for long, short in _PYDANTIC_WORDS.items():
            if msg.startswith(long):
                msg = short + msg[len(long):]
                break
        said = " got " in f" {msg}" or "received" in msg
        got_s = "" if isinstance(got, dict) or said else f", got {got!r}"
    more = f" [+{err.error_count() - 1} more]" if err.error_count() > 1 else ""
    src = f"{source}: " if source else ""
    return f"{src}{loc}: {msg}{got_s}{more}"


def validate(model: type[M], data: dict[str, Any], source: str = "", prefix: str = "") -> M:
    """Validate ``data`` against ``model``; raise ConfigError with a one-line message on failure
    (``prefix``: the dotted path of ``model`` in the file, e.g. ``vehicle.``)."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source, model, prefix)) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing file or a syntax error is a one-line ConfigError. The caller
    owns the dict it gets (a copy of the file's parse, which is kept while the file's size and
    modification time stay: a sweep reads the same car file for each of its runs)."""
    p = Path(path)
    try:
        st = p.stat()
        return copy.deepcopy(_parsed_toml(str(p.resolve()), st.st_mtime_ns, st.st_size))
    except FileNotFoundError:
        raise ConfigError(f"{p}: file not found") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: invalid TOML: {err}") from None


@functools.lru_cache(maxsize=64)
def _parsed_toml(path: str, mtime_ns: int, size: int) -> dict[str, Any]:
    """The parse of the TOML file ``path`` as of ``mtime_ns`` and ``size`` (the cache's key)."""
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Recursively merge ``override`` into a copy of ``base`` (tables merge, values replace)."""
    out = dict(base)
    for key, val in override.items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], val)
        else:
            out[key] = val
    return out


#: ``json_schema_extra`` of a controller setting added with a default that leaves every result
#: as it was: at its default it hashes as if absent (every configuration's hash stays), and the
#: sweeps' noise seeds, which are the condition's and not the controller's, never take it.
HASH_NEUTRAL: dict[str, Any] = {"hash": "omit-default"}


def prune_neutral(model: BaseModel, dump: dict[str, Any], always: bool = False) -> dict[str, Any]:
    """``dump`` (a JSON dump of ``model``, whole or ``exclude_unset``) less its
    :data:`HASH_NEUTRAL` fields: those at their defaults, or with ``always`` every one."""
    for name, f in type(model).model_fields.items():
        value = getattr(model, name)
        if f.json_schema_extra == HASH_NEUTRAL and (always or value == f.default):
            dump.pop(name, None)
        elif isinstance(value, BaseModel) and isinstance(dump.get(name), dict):
            prune_neutral(value, dump[name], always)
    return dump


def config_hash(model: BaseModel, always_neutral: bool = False) -> str:
    """Short SHA-256 of a model's canonical JSON (sorted keys), for provenance and caching;
    :data:`HASH_NEUTRAL` fields left out at their defaults (``always_neutral``: every one)."""
    dump = prune_neutral(model, model.model_dump(mode="json"), always_neutral)
    blob = json.dumps(dump, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
