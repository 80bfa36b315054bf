"""The sweep file: parameter paths checked against the configuration model, grids and draws."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import ConfigError
from wheelslip.sweep import load_sweep, parse_sweep, plan_runs, run_sweep

from .conftest import SMALL, write_sweep


def _with(**params):
    d = copy.deepcopy(SMALL)
    d["parameters"] = params
    return d


@pytest.mark.parametrize(
    ("path", "hint"),
    [
        ("vehicle.body.masss", "no field 'masss'"),
        ("road.muu", "no field 'muu'"),
        ("tire.LXX", "no field 'LXX'"),
        ("controller.mpc.NN", "no field 'NN'"),
        ("faults.dropout", "no field 'dropout'"),
        ("wheels.mass", "unknown section 'wheels'"),
        ("base_dir", "unknown section 'base_dir'"),
        ("road", "whole section"),
        ("controller.mpc", "whole section"),
        ("road.mu.x", "is a value"),
    ],
)
def test_unknown_parameter_refused_naming_it(path: str, hint: str) -> None:
    with pytest.raises(ConfigError, match="unknown parameter") as ei:
        parse_sweep(_with(**{path: {"values": [1.0, 2.0]}}), source="s.toml")
    msg = str(ei.value)
    assert f"'{path}'" in msg and hint in msg and "\n" not in msg


@pytest.mark.parametrize(
    "path",
    ["road.mu", "road.time_steps", "tire.LKX", "tire.LMUX", "vehicle.body.mass",
     "vehicle.aero.downforce_area", "vehicle.sensors.wheel_speed_noise",
     "vehicle.motor.time_constant", "vehicle.motor.delay", "controller.mpc.N",
     "controller.esc.gain", "simulation.dt", "faults.wheel_dropout_prob"],
)
def test_known_parameters_accepted(path: str) -> None:
    spec = parse_sweep(_with(**{path: {"values": [1.0, 2.0]}}))
    assert list(spec.parameters) == [path]


def test_unknown_parameter_refused_before_anything_runs(tmp_path: Path) -> None:
    f = write_sweep(tmp_path / "bad.toml", _with(**{"vehicle.body.masss": {"values": [1, 2]}}))
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["sweep", str(f), "--out", str(out)])
    assert res.exit_code == 2
    assert "unknown parameter 'vehicle.body.masss'" in res.output
    assert not out.exists()  # nothing ran, nothing was written


def test_bad_value_refused_before_anything_runs(tmp_path: Path) -> None:
    spec = parse_sweep(_with(**{"road.mu": {"values": [0.5, 5.0]}}), source="s.toml")
    with pytest.raises(ConfigError, match=r'run \{"road.mu": 5.0\}.*road.mu'):
        run_sweep(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("param", "match"),
    [
        ({"values": []}, "non-empty"),
        ({"values": [0.5, 0.5]}, "distinct"),
        ({"values": [0.5], "uniform": [0.1, 0.2]}, "exactly one"),
        ({}, "exactly one"),
        ({"uniform": [0.9, 0.1]}, "lo < hi"),
        ({"uniform": [0.1]}, "uniform"),
        ({"loguniform": [0.0, 1.0]}, "0 < lo"),
        ({"values": [0.5, 0.6], "n": 3}, "'n' applies to random"),
        ({"choice": []}, "non-empty"),
        ({"grid": [1, 2]}, "unknown key"),
        ([0.5, 0.6], "expected a table"),
    ],
)
def test_bad_grids_refused(param, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_sweep(_with(**{"road.mu": param}), source="s.toml")


def test_sample_count_rules() -> None:
    d = _with(**{"tire.LKX": {"uniform": [0.8, 1.2]}})
    del d["sweep"]["samples"]
    with pytest.raises(ConfigError, match="sweep.samples"):
        parse_sweep(d)
    d["parameters"]["tire.LKX"]["n"] = 4
    assert parse_sweep(d).n_samples == 4
    d["parameters"]["tire.LMUX"] = {"uniform": [0.9, 1.1], "n": 5}
    with pytest.raises(ConfigError, match=r"one number of draws.*\[4, 5\]"):
        parse_sweep(d)
    only_grid = parse_sweep(_with(**{"road.mu": {"values": [0.4, 0.6]}}))
    assert only_grid.n_samples == 1 and len(only_grid.points()) == 2  # samples ignored


def test_sweep_section_checked() -> None:
    for key, val, match in [
        ("controllers", ["mpc-esc", "lqr"], "lqr"),
        ("controllers", [], "at least 1"),
        ("seed", -1, "sweep.seed"),
        ("duration", 0.0, "sweep.duration"),
        ("scenarios", "x", "unknown key"),
    ]:
        d = copy.deepcopy(SMALL)
        d["sweep"][key] = val
        with pytest.raises(ConfigError, match=match):
            parse_sweep(d)
    with pytest.raises(ConfigError, match="unknown section 'param'"):
        parse_sweep({**SMALL, "param": {}})


def test_grid_product_times_joint_draws() -> None:
    d = _with(
        **{
            "road.mu": {"values": [0.3, 0.6, 0.9]},
            "vehicle.body.mass": {"values": [1100.0, 1300.0]},
            "tire.LKX": {"uniform": [0.8, 1.2]},
            "controller.mpc.N": {"randint": [10, 12]},
            "vehicle.aero.downforce_area": {"loguniform": [1.0, 4.0]},
            "vehicle.sensors.wheel_speed_delay": {"choice": [0.0, 0.005]},
        }
    )
    d["sweep"]["samples"] = 50
    spec = parse_sweep(d)
    pts = spec.points()
    assert len(pts) == 3 * 2 * 50
    grid = {(p["road.mu"], p["vehicle.body.mass"]) for p in pts}
    assert len(grid) == 6
    # every grid point sees the same 50 joint draws
    first = [(p["tire.LKX"], p["controller.mpc.N"]) for p in pts[:50]]
    assert first == [(p["tire.LKX"], p["controller.mpc.N"]) for p in pts[50:100]]
    lkx = np.array([p["tire.LKX"] for p in pts[:50]])
    assert np.all((lkx >= 0.8) & (lkx < 1.2)) and len(set(lkx)) == 50
    n = [p["controller.mpc.N"] for p in pts[:50]]
    assert set(n) == {10, 11, 12} and all(isinstance(x, int) for x in n)
    cl = np.array([p["vehicle.aero.downforce_area"] for p in pts[:50]])
    assert np.all((cl >= 1.0) & (cl <= 4.0))
    assert {p["vehicle.sensors.wheel_speed_delay"] for p in pts} == {0.0, 0.005}


def test_draws_seeded_and_independent_per_parameter() -> None:
    base = {"tire.LKX": {"uniform": [0.8, 1.2]}}
    a = parse_sweep(_with(**base)).points()
    assert a == parse_sweep(_with(**base)).points()  # same seed, same draws
    b = parse_sweep(_with(**base, **{"tire.LMUX": {"uniform": [0.9, 1.1]}})).points()
    assert [p["tire.LKX"] for p in a] == [p["tire.LKX"] for p in b]  # adding one changes none
    d = _with(**base)
    d["sweep"]["seed"] = 8
    assert parse_sweep(d).points() != a


def test_nested_tables_equal_quoted_keys(tmp_path: Path) -> None:
    quoted = tmp_path / "q.toml"
    quoted.write_text(
        '[sweep]\nscenario = "launch"\ncontrollers = ["pid"]\n'
        '[parameters]\n"vehicle.body.mass" = { values = [1000.0, 1100.0] }\n'
    )
    nested = tmp_path / "n.toml"
    nested.write_text(
        '[sweep]\nscenario = "launch"\ncontrollers = ["pid"]\n'
        "[parameters.vehicle.body.mass]\nvalues = [1000.0, 1100.0]\n"
    )
    assert load_sweep(quoted).parameters == load_sweep(nested).parameters


def test_example_sweep_file_is_valid() -> None:
    spec = load_sweep(Path(__file__).parents[2] / "examples" / "sweep_friction.toml")
    assert len(spec.points()) == 2 * 3 * 24
    runs = plan_runs(spec)
    assert len(runs) == 2 * 3 * 24 * 2 and len({r.key for r in runs}) == len(runs)


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[2] / "examples").glob(
    "sweep_*.toml")), ids=lambda p: p.name)
def test_every_example_sweep_plans_the_runs_its_header_states(path):
    """Each example sweep loads, and plans as many runs as its header's ``= N runs`` says."""
    import re

    runs = plan_runs(load_sweep(path))
    stated = re.search(r"= (\d+) runs", path.read_text())
    assert runs and (stated is None or len(runs) == int(stated.group(1)))
