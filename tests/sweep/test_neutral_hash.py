"""Controller settings declared HASH_NEUTRAL (added with defaults that leave every result as it
was): at their defaults a configuration hashes as without them, and the sweeps' noise seeds (the
condition's, not the controller's) never take them."""

from __future__ import annotations

import copy

from wheelslip.config import HASH_NEUTRAL, config_hash, deep_merge
from wheelslip.control.config import DiagnosisConfig
from wheelslip.setup import load_config
from wheelslip.setup.config import Config
from wheelslip.sweep.runs import plan_runs
from wheelslip.sweep.spec import parse_sweep

from .conftest import SMALL

NEUTRAL = [n for n, f in DiagnosisConfig.model_fields.items()
           if f.json_schema_extra == HASH_NEUTRAL]


def _with(diag: dict) -> Config:
    base = load_config()
    return Config.model_validate(deep_merge(base.model_dump(exclude_unset=True),
                                            {"controller": {"diagnosis": diag}}))


def test_a_neutral_setting_hashes_as_absent_at_its_default_and_counts_otherwise():
    assert "step_min" in NEUTRAL and "torque_tolerance" in NEUTRAL
    base = config_hash(load_config())
    f = DiagnosisConfig.model_fields["step_min"]
    assert config_hash(_with({"step_min": f.default})) == base
    assert config_hash(_with({"step_min": 2.0 * f.default})) != base
    assert config_hash(_with({"enabled": False})) != base  # a setting not declared neutral


def test_the_noise_seeds_do_not_take_the_controllers_neutral_settings():
    other = copy.deepcopy(SMALL)
    other["parameters"]["controller.diagnosis.torque_tolerance"] = {"values": [0.08]}
    seeds = [r.seed for r in plan_runs(parse_sweep(SMALL))]
    moved = [r.seed for r in plan_runs(parse_sweep(other))]
    assert seeds == moved
