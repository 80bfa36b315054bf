"""The exported FMU: FMPy's validation, the modelDescription against the C API, the sources,
and the FMU stepped by FMPy along a recorded run equal to the C library bit for bit."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.codegen.layout import INPUT_FIELDS, OUTPUT_FIELDS
from wheelslip.fmi.export import model_identifier
from wheelslip.fmi.variables import SETTERS
from wheelslip.replay.inputs import measurements_from
from wheelslip.setup.config import load_config
from wheelslip.sim.runner import simulate

runner = CliRunner()
CONTROLLERS = ("mpc-esc", "pid-smc")


@pytest.mark.parametrize("name", CONTROLLERS)
def test_the_fmu_passes_fmpys_validation(fmu, name):
    assert validate_fmu(str(fmu(name))) == []


def test_the_model_description_has_every_c_input_output_and_setter(fmu):
    md = read_model_description(str(fmu("mpc-esc")))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None and md.modelExchange is None
    assert float(md.defaultExperiment.stepSize) == load_config().simulation.ts
    by = {v.name: v for v in md.modelVariables}
    n_in = sum(f.length or 1 for f in INPUT_FIELDS)
    n_out = sum(f.length or 1 for f in OUTPUT_FIELDS)
    causal = [v.causality for v in md.modelVariables]
    assert causal.count("input") == n_in and causal.count("output") == n_out
    assert {a for _, args, _, _ in SETTERS for a in args} <= set(by)  # mpc-esc has every setter
    assert all(by[a].variability == "tunable" for _, args, _, _ in SETTERS for a in args)
    assert by["wheel_speed_RL"].unit == "rad/s" and by["motor_torque"].unit == "N.m"
    assert by["ax"].unit == "m/s2" and by["vx_est"].unit == "m/s" and by["steering"].unit == "rad"
    assert all(v.description for v in md.modelVariables)
    assert all(v.start is not None for v in md.modelVariables)


def test_the_pid_fmu_has_only_its_setters(fmu):
    names = {v.name for v in read_model_description(str(fmu("pid-smc"))).modelVariables}
    assert "gain_set" not in names and "esc_on" not in names
    assert {"kappa_min", "torque_max", "enabled", "a_0"} <= names


def test_the_parameters_start_at_the_controllers_own_values(fmu, tmp_path):
    """The modelDescription's start values are what the C library's init sets (read back)."""
    path = fmu("mpc-esc")
    md = read_model_description(str(path))
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(tmp_path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate()
    try:
        for v in md.modelVariables:
            if v.causality == "parameter":
                get = {"Real": s.getReal, "Integer": s.getInteger, "Boolean": s.getBoolean}
                got = get[v.type]([v.valueReference])[0]
                start = {"Real": float, "Integer": int,
                         "Boolean": lambda x: str(x).lower() == "true"}[v.type](v.start)
                assert got == start, v.name
    finally:
        s.freeInstance()


def test_the_zip_holds_sources_binary_and_no_allocation_in_a_step(fmu):
    path = fmu("mpc-esc")
    ident = model_identifier("mpc-esc")
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        wrapper = z.read("sources/wheelslip_fmu.c").decode()
        ET.fromstring(z.read("sources/buildDescription.xml"))
    assert {"modelDescription.xml", f"binaries/linux64/{ident}.so", "sources/wheelslip_ctrl.c",
            "sources/wheelslip_ctrl.h", "sources/fmi2Functions.h",
            "documentation/manifest.json"} <= names
    assert "malloc" not in wrapper and "calloc" not in wrapper
    # the importer's allocator is called in fmi2Instantiate only
    inst = wrapper.split("fmi2Component fmi2Instantiate(")[1].split("\n}\n")[0]
    assert wrapper.count("allocateMemory(") == inst.count("allocateMemory(") == 1


def _step_with_fmpy(path, tmp_path, meas) -> np.ndarray:
    """The torque of the FMU stepped by FMPy (no wheelslip code) on the measurements."""
    md = read_model_description(str(path))
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = ["wheel_speed_FL", "wheel_speed_FR", "wheel_speed_RL", "wheel_speed_RR", "ax", "ay",
             "yaw_rate", "vx_est", "torque_request", "brake_pedal", "steering"]
    vin = [vr[n] for n in names]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(tmp_path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    h = float(md.defaultExperiment.stepSize)
    out = np.empty(len(meas))
    for k, m in enumerate(meas):
        w = m.wheel_speed
        s.setReal(vin, [w[0], w[1], w[2], w[3], m.ax, m.ay, m.yaw_rate, m.vx_est,
                        m.torque_request, m.brake_pedal, m.steering])
        s.doStep(k * h, h)
        out[k] = s.getReal([vr["motor_torque"]])[0]
    s.terminate()
    s.freeInstance()
    return out


@pytest.mark.parametrize("name", CONTROLLERS)
def test_fmpy_along_esc_cycles_equals_the_c_library_bit_for_bit(fmu, tmp_path, name):
    """paper-esc-cycles (100 s) closed with the C library (compiled loop); its recorded ECU
    inputs stepped through the FMU by FMPy give the same torque on every sample."""
    res = simulate("paper-esc-cycles", controller=name, backend="compiled")
    assert res.meta["loop"] == "compiled, C controller"
    meas = measurements_from(res.t, res.channels, load_config().vehicle.sensors.wheel_radius)
    torque = _step_with_fmpy(fmu(name, "paper-esc-cycles"), tmp_path, meas)
    c = res["motor_torque_cmd"]
    assert np.count_nonzero(c != 0.0) > 1000  # slip control ran
    assert np.array_equal(torque, c)  # == on every sample, NaN-free


def test_export_fmu_command(compiler, tmp_path):
    out = tmp_path / "ctrl.fmu"
    res = runner.invoke(app, ["export-fmu", "--controller", "pid-smc", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert res.output.strip() == (f"wrote pid-smc FMU (FMI 2.0 co-simulation) to {out} "
                                  "(FMPy's validation passed)")
    assert read_model_description(str(out)).coSimulation.modelIdentifier == "wheelslip_pid_smc"


@pytest.mark.parametrize("args, msg", [
    (["--out", "x.zip"], "--out: expected a file name ending in .fmu, got x.zip"),
    (["--out", "x.fmu", "--controller", "none"], "--controller: expected one of mpc-esc, mpc, "
     "pid-smc, pid, got 'none'"),
])
def test_export_fmu_refuses_in_one_line(tmp_path, args, msg, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["export-fmu", *args])
    assert res.exit_code == 2
    assert res.output.strip().splitlines() == [f"error: {msg}"]
