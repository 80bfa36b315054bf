"""The exported FMU's ``modelDescription.xml`` (FMI 2.0 co-simulation), rendered from
:func:`wheelslip.fmi.variables.fmu_variables`: every variable with its value reference,
causality, description, unit and start value, the units' SI definitions, the controller period
as the default experiment's step, and the sources a host tool can build."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from .variables import C_UNITS, Variable

#: The sources an importing tool compiles (``sources/``), in build order.
SOURCE_FILES = ("wheelslip_fmu.c", "wheelslip_ctrl.c")


def _value(v: float | int | bool) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def model_description(
    variables: Sequence[Variable], *, model_identifier: str, guid: str, model_name: str,
    description: str, version: str, tool: str, step: float,
) -> str:
    """The XML text. ``step`` is the controller period (s): the default experiment's step size;
    the FMU steps the controller once per period (a communication step is a whole number of
    periods)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model_name, "guid": guid, "description": description,
        "generationTool": tool, "version": version, "variableNamingConvention": "flat",
        "numberOfEventIndicators": "0",
    })
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "false",
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false", "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false", "providesDirectionalDerivative": "false",
    })
    files = ET.SubElement(cs, "SourceFiles")
    for f in SOURCE_FILES:
        ET.SubElement(files, "File", {"name": f})
    used = sorted({v.unit for v in variables if v.unit is not None}, key=list(C_UNITS).index)
    if used:
        units = ET.SubElement(root, "UnitDefinitions")
        for u in used:
            _, fmi_name, base = C_UNITS[u]
            unit = ET.SubElement(units, "Unit", {"name": fmi_name})
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in base.items()})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": repr(step)})
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        attrs = {"name": v.name, "valueReference": str(v.vr), "causality": v.causality,
                 "description": v.description}
        if v.causality == "input":
            attrs["variability"] = "continuous" if v.type == "Real" else "discrete"
        elif v.causality == "output":
            attrs["variability"] = "discrete"
            attrs["initial"] = "exact"
        else:
            attrs["variability"] = "tunable"
            attrs["initial"] = "exact"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        typ = {"start": _value(v.start)}
        if v.unit is not None and v.type == "Real":
            typ["unit"] = C_UNITS[v.unit][1]
        ET.SubElement(sv, v.type, typ)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for v in variables:
        if v.causality == "output":  # the outputs change at doStep only: no direct feedthrough
            ET.SubElement(outs, "Unknown", {"index": str(v.vr + 1), "dependencies": ""})
    ET.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"
