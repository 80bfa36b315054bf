"""Every controller stack the CLI and the figures name runs from the Python API, with the CLI's
meaning: a paper stack is its built-in stack on the paper's scheme (wheelslip.setup.stacks)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import wheelslip as ws
from wheelslip import cli, figures
from wheelslip.codegen import find_compiler
from wheelslip.control.config import controller_config
from wheelslip.errors import ControllerError
from wheelslip.setup import controller_config_for, resolve
from wheelslip.setup.stacks import (
    PAPER_SCHEME,
    PAPER_STACKS,
    STACK_NAMES,
    paper_controller,
    paper_scheme,
    stack_for,
)

BRAKING = "paper-braking-mu-drop"
GT_CAR = Path(__file__).resolve().parents[2] / "examples" / "gt_car.toml"


def _same(a: ws.SimResult, b: ws.SimResult) -> bool:
    """Every channel of ``a`` and ``b`` equal, bit for bit (NaN where NaN)."""
    return set(a.channels) == set(b.channels) and all(
        np.array_equal(a.channels[k], b.channels[k], equal_nan=True) for k in a.channels)


def test_the_api_takes_every_stack_the_cli_and_the_figures_name():
    assert cli.SIM_CONTROLLERS == STACK_NAMES  # the CLI spells the names out to start light
    assert set(figures.LABEL) <= set(STACK_NAMES)
    for name in STACK_NAMES:
        res = ws.simulate("launch", controller=name, duration=0.05)
        assert res.meta["controller"] == name
        assert ws.make_controller(name).name == stack_for(name, ws.load_config())[0]


def test_a_paper_stack_is_its_built_in_stack_on_the_papers_scheme():
    for name, stack in (("mpc-esc-paper", "mpc-esc"), ("mpc-paper", "mpc")):
        res = ws.simulate(BRAKING, controller=name, duration=1.0, seed=3)
        ref = ws.simulate(BRAKING, controller=stack, duration=1.0, seed=3,
                          config=paper_scheme(ws.load_config()))
        assert _same(res, ref)
        assert res.meta["stack"] == stack and "stack" not in ref.meta
        assert res.meta["config_hash"] == ref.meta["config_hash"]


def test_the_papers_scheme_goes_over_what_the_user_set():
    cfg = ws.load_config(overrides={"controller": {"mpc": {"P": 77.0},
                                                   "esc": {"robust": True}}})
    name, paper = stack_for("mpc-esc-paper", cfg)
    assert name == "mpc-esc" and paper.controller.mpc.P == 77.0
    assert paper.controller.esc.robust is PAPER_SCHEME["esc"]["robust"] is False
    assert stack_for("mpc-esc", cfg) == ("mpc-esc", cfg)  # a built-in as it is
    assert resolve(cfg, "launch", "mpc-esc-paper").params.name == "mpc-esc"


def test_the_front_doors_paper_controller_is_the_one_simulate_runs():
    """ws.make_controller of a paper stack for a Config is the controller simulate runs for
    that name and configuration, bit for bit; for a controller configuration, the paper's
    scheme over it."""
    cfg = ws.load_config(GT_CAR)
    for name in PAPER_STACKS:
        ctrl = ws.make_controller(name, cfg)
        assert ctrl.config == resolve(cfg, BRAKING, name).controller
        by_name = ws.simulate(BRAKING, controller=name, config=cfg, duration=1.0,
                              backend="python")
        by_obj = ws.simulate(BRAKING, controller=ctrl, config=cfg, duration=1.0)
        assert _same(by_name, by_obj)
    ccfg = controller_config_for(cfg)
    assert ws.make_controller("mpc-paper", ccfg).config == paper_controller(ccfg)
    part = {"pid": {"kp": 12.0}}
    assert ws.make_controller("mpc-paper", part).config == paper_controller(controller_config(part))


@pytest.mark.skipif(find_compiler() is None, reason="no C compiler")
def test_a_paper_stack_runs_compiled_as_in_python():
    for name in PAPER_STACKS:
        cl = ws.simulate(BRAKING, controller=name, duration=1.0, backend="compiled")
        py = ws.simulate(BRAKING, controller=name, duration=1.0, backend="python")
        assert cl.meta["loop"] == "compiled, C controller" and py.meta["loop"] == "python"
        assert _same(cl, py)


def test_an_unknown_stack_names_every_one():
    with pytest.raises(ControllerError, match="mpc-esc-paper"):
        ws.simulate("launch", controller="lqr-paper", duration=0.05)
    with pytest.raises(ControllerError, match="mpc-paper"):
        ws.make_controller("lqr")


def test_the_paper_scheme_sweep_runs_the_paper_scheme():
    """examples/sweep_friction_paper.toml's base controller settings are PAPER_SCHEME, every
    field of it (the README's "the paper's scheme" figure comes from that sweep)."""
    from wheelslip.config import read_toml

    root = Path(__file__).resolve().parents[2]
    base = read_toml(root / "examples" / "sweep_friction_paper.toml")["base"]["controller"]
    assert base == PAPER_SCHEME
