"""The named rules and shared validators (wheelslip.rules) and their users."""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip import rules, slip
from wheelslip.errors import ConfigError, TunerError
from wheelslip.tune import labels


def test_weight_scalar_and_matrix():
    assert np.array_equal(rules.check_weight("P", 2.0), 2.0 * np.eye(2))
    m = [[2.0, 1.0], [1.0, 2.0]]
    assert np.array_equal(rules.check_weight("Q", m), np.array(m))
    assert rules.check_weight("R", 1.0, size=1).shape == (1, 1)
    assert np.array_equal(rules.check_weight("Q", [[1.0, 1.0], [1.0, 1.0]]), np.ones((2, 2)))


@pytest.mark.parametrize(("value", "strict", "match"), [
    (-1.0, False, r"P: expected a finite weight >= 0"),
    (0.0, True, r"P: expected a finite weight > 0"),
    (float("nan"), False, r"P: expected a finite weight"),
    ([[1.0, 2.0], [0.0, 1.0]], False, r"P: expected a finite symmetric matrix"),
    ([[1.0, 2.0], [2.0, 1.0]], False, r"P: expected a positive semidefinite matrix"),
    ([[1.0, 1.0], [1.0, 1.0]], True, r"P: expected a positive definite matrix"),
    ([1.0, 2.0, 3.0], False, r"P: expected a scalar or a 2x2 matrix"),
    ("heavy", False, r"P: expected a number or a 2x2 matrix"),
    (None, False, r"P: expected a number or a 2x2 matrix, got None"),
    (np.array(-1.0), False, r"P: expected a finite weight >= 0"),
])
def test_weight_refusals_name_the_weight(value, strict, match):
    with pytest.raises(ValueError, match=match):
        rules.check_weight("P", value, strict=strict)


def test_zero_dimensional_arrays_are_scalars():
    assert np.array_equal(rules.check_weight("Q", np.array(3.0)), 3.0 * np.eye(2))
    assert np.array_equal(rules.check_weight("R", np.float64(1.0), size=1), np.eye(1))


def test_lateral_order():
    rules.check_lateral_order(0.0, 1.0)
    for ak, a0 in ((2.0, 1.0), (1.0, 1.0), (-0.1, 1.0), (0.0, float("inf"))):
        with pytest.raises(ValueError, match="lateral map: expected 0 <= a_kappa < a_0"):
            rules.check_lateral_order(ak, a0)


def test_delay_samples():
    assert rules.delay_samples(0.0, 0.005, "d") == 0
    assert rules.delay_samples(0.03, 0.005, "d") == 6
    with pytest.raises(ConfigError, match=r"sensors.imu_delay: expected a multiple of the period"):
        rules.delay_samples(0.012, 0.005, "sensors.imu_delay")


def test_slip_functions_use_the_clamp():
    assert slip.driving_to_iso_scalar(rules.SLIP_CLAMP) == rules.SPUN_ISO_SLIP
    below = np.nextafter(rules.SLIP_CLAMP, 0.0)
    assert slip.driving_to_iso_scalar(below) == pytest.approx(below / (1 - below))
    assert slip.slip_velocity_reference_scalar(1.5, 10.0) == pytest.approx(
        1.5 * 10.0 / (1.0 - rules.SLIP_CLAMP))
    assert float(slip.slip_velocity_reference(1.5, 10.0)) == pytest.approx(
        slip.slip_velocity_reference_scalar(1.5, 10.0))


def test_paper_values_are_the_tuning_reference():
    from wheelslip.tune.defaults import PAPER_VALUES

    assert PAPER_VALUES == (rules.PAPER_P, rules.PAPER_Q, float(rules.PAPER_N))


def test_one_answer_validation():
    assert [labels.parse_preference(v) for v in ("a", " B better ", "same", -1, np.int64(1))] == [
        1, -1, 0, -1, 1]
    for bad in (True, 2, 0.0, "maybe"):
        with pytest.raises(TunerError, match="preference: expected"):
            labels.parse_preference(bad)
        with pytest.raises(TunerError, match="pref: expected -1"):
            labels.check_preference_code(bad)
    assert labels.check_labels((True, np.bool_(False)), "b") == (True, False)
    with pytest.raises(TunerError, match="b_labels: expected .* two booleans"):
        labels.check_labels((1, 0), "b_labels")
    assert labels.check_flag(1, "f") is True
    with pytest.raises(TunerError, match="f: expected True or False"):
        labels.check_flag(2, "f")
