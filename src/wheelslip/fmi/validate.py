"""FMPy's validation of an FMU file (modelDescription against the schema, variable names,
model structure, start values, units): the check ``export-fmu`` runs on what it writes."""

from __future__ import annotations

from pathlib import Path

from ..errors import FmuError


def validate(fmu: str | Path) -> list[str]:
    """The problems FMPy's ``validate_fmu`` finds in ``fmu`` (empty: none)."""
    try:
        from fmpy.validation import validate_fmu
    except ImportError:
        raise FmuError("validating an FMU needs FMPy (pip install fmpy), not installed") from None
    return list(validate_fmu(str(fmu)))
