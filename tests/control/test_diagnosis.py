"""Sensor fault detection and diagnosis: each fault kind detected and named within 0.1 s, the
code latched until reset, the degraded modes, no false alarm on a representative subset of the
false-alarm check (benchmarks/fault_detection.py runs all of it), the configuration's errors.

The faults are injected by editing the Measurement the controller sees (:class:`Faulty`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import wheelslip as ws
from wheelslip.config import deep_merge
from wheelslip.control import diagnosis as D
from wheelslip.control.config import controller_config
from wheelslip.errors import ConfigError
from wheelslip.setup import load_config
from wheelslip.setup.config import Config
from wheelslip.setup.resolve import resolve

ROOT = Path(__file__).resolve().parents[2]
WHEELS = ("FL", "FR", "RL", "RR")


class Faulty:
    """The controller ``ctrl`` seeing ``channel`` faulty (``kind``) from ``t0`` on."""

    def __init__(self, ctrl, channel: str, kind: str, t0: float, value: float = 0.0,
                 until: float = np.inf) -> None:
        self.ctrl, self.channel, self.kind, self.t0, self.value = ctrl, channel, kind, t0, value
        self.until = until
        self.name = ctrl.name
        self.reset()

    def reset(self) -> None:
        self.ctrl.reset()
        self.held = None
        self.rng = np.random.default_rng(1)

    def _bad(self, x: float) -> float:
        if self.kind == "stuck":
            self.held = x if self.held is None else self.held
            return self.held
        return {"zero": 0.0, "gain": x * (1.0 - self.value), "sign": -x,
                "offset": x + self.value,
                "noise": x + self.value * float(self.rng.standard_normal())}[self.kind]

    def step(self, m):
        if self.t0 <= m.t + 1e-9 < self.until:
            w = np.array(m.wheel_speed, dtype=float)
            m = dataclasses.replace(m, wheel_speed=w)
            if self.channel in WHEELS:
                w[WHEELS.index(self.channel)] = self._bad(w[WHEELS.index(self.channel)])
            else:
                setattr(m, self.channel, self._bad(getattr(m, self.channel)))
        return self.ctrl.step(m)

    @property
    def diagnostics(self):
        return self.ctrl.diagnostics


def _run(scenario, channel=None, kind="zero", t0=2.0, value=0.0, duration=None,
         controller="mpc-esc", cfg=None, until=np.inf):
    cfg = cfg if cfg is not None else load_config()
    ctrl = ws.make_controller(controller, resolve(cfg, scenario).controller)
    if channel is not None:
        ctrl = Faulty(ctrl, channel, kind, t0, value, until)
    return ws.simulate(scenario, controller_obj=ctrl, config=cfg, seed=3, duration=duration), ctrl


def _first(res, t0):
    code = res.channels["ctrl_fault_code"]
    hit = np.nonzero(code)[0]
    return (res.t[hit[0]] - t0 if hit.size else None), int(code[-1])


# (scenario, channel, kind, value, onset, the bits it must name)
CASES = [
    ("launch", "FL", "zero", 0.0, 2.0, ("WHEEL_FL",)),
    ("launch", "RR", "sign", 0.0, 2.0, ("WHEEL_RR", "WHEEL_STEP")),
    ("launch", "RL", "stuck", 0.0, 2.0, ("WHEEL_RL", "WHEEL_STUCK")),
    ("launch", "FR", "gain", 0.03, 3.0, ("WHEEL_FR",)),
    ("paper-braking-mu-drop", "FL", "gain", 0.03, 2.0, ("WHEEL_FL", "WHEEL_STEP")),
    ("paper-braking-mu-drop", "RL", "noise", 15.0, 2.0, ("WHEEL_RL",)),
    ("paper-braking-mu-drop", "RR", "noise", 2.0, 2.0, ("WHEEL_RR", "WHEEL_ERRATIC")),
    ("step-steer", "RR", "gain", 0.03, 2.5, ("WHEEL_RR", "WHEEL_STEP")),
    ("launch", "RL", "offset", 3.0, 3.0, ("WHEEL_RL", "WHEEL_STEP")),
    ("launch", "ax", "offset", 2.0, 2.0, ("AX",)),
    ("paper-braking-mu-drop", "ay", "offset", 2.0, 2.0, ("AY",)),
    ("step-steer", "yaw_rate", "offset", 0.1, 2.5, ("YAW",)),
    ("step-steer", "steering", "zero", 0.0, 2.5, ("STEER",)),
]
D_CFG = controller_config().diagnosis
#: A steering sensor falling to 0 in a steady corner looks like the driver unwinding until the
#: yaw rate fails to follow the steering's lagged yaw rate down to 1 - steering_margin of it.
UNWIND = D_CFG.yaw_response_time * float(np.log(1.0 / (1.0 - D_CFG.steering_margin)))


@pytest.mark.parametrize("scenario,channel,kind,value,t0,names", CASES)
def test_each_fault_is_named_within_a_tenth_of_a_second(scenario, channel, kind, value, t0,
                                                         names):
    res, _ = _run(scenario, channel, kind, t0, value, duration=t0 + 0.6)
    dt, code = _first(res, t0)
    bound = 0.1 + (UNWIND if channel == "steering" else 0.0)
    assert dt is not None and dt <= bound + 1e-9, (dt, D.fault_names(code))
    assert set(names) <= set(D.fault_names(code)), D.fault_names(code)
    assert not code & D.FAULT_FALLBACK  # one sensor: no fallback


@pytest.mark.parametrize("event", [
    {"kind": "lost", "channel": "motor_torque", "start": 1.0},
    {"kind": "limit", "channel": "motor_torque", "share": 0.3, "start": 1.0},
    {"kind": "offset", "channel": "motor_torque", "share": 0.2, "start": 3.5},
])
def test_a_motor_torque_fault_is_named_within_a_tenth_of_a_second(event):
    """The torque the rear wheels get is not the command's: TORQUE, and the fallback ramp."""
    from wheelslip.faults import FaultsConfig

    t0 = event["start"]
    res = ws.simulate("paper-tuning-manoeuvre", controller="mpc-esc", seed=3,
                      faults=FaultsConfig(events=[event]), duration=t0 + 1.0)
    dt, code = _first(res, t0)
    assert dt is not None and dt <= 0.1 + 1e-9 and code == D.FAULT_TORQUE, (dt, code)
    limit = load_config().vehicle.motor.torque_max * D_CFG.fallback_torque
    after = res.t >= t0 + dt + D_CFG.fallback_time + 0.01
    assert np.max(np.abs(res.channels["motor_torque_cmd"][after])) <= limit + 1e-9


def test_a_wheel_spun_up_with_its_partner_is_no_step():
    """The light car's rear wheels spun up together by a torque reversal (a one-sample kink
    of both, paper-esc-cycles at 15.3 s) and a rear tire grabbing on a friction swap: no code."""
    cfg = load_config(ROOT / "examples/light_car.toml")
    res = ws.simulate("paper-esc-cycles", controller="pid-smc", config=cfg, seed=3,
                      duration=16.0)
    assert not np.any(res.channels["ctrl_fault_code"])


def test_a_steering_sensor_stuck_before_the_turn_is_named_once_the_car_turns():
    """Stuck at 0 before the driver steers (8 s): no information until the yaw rate grows; named
    within 0.1 s of the yaw rate passing the check's 0.05 rad/s."""
    res, _ = _run("paper-tuning-manoeuvre", "steering", "stuck", 7.5, duration=9.0)
    yaw = res.channels["yaw_rate"]
    t_obs = res.t[np.nonzero(np.abs(yaw) > D_CFG.steering_yaw_rate_min)[0]]
    t_obs = t_obs[t_obs >= 8.0][0]
    dt, code = _first(res, t_obs)
    assert code == D.FAULT_STEER and dt is not None and dt <= 0.1 + 1e-9



def test_the_code_is_latched_until_reset():
    """A wheel that reads 0 for 0.1 s and then recovers: the code stays; reset() clears it."""
    res, ctrl = _run("launch", "RL", "zero", 2.0, until=2.1, duration=3.0)
    code = res.channels["ctrl_fault_code"]
    i = int(round(2.1 / 0.005))
    assert code[i] != 0 and np.all(code[i:] == code[i])
    ctrl.reset()
    assert ctrl.diagnostics["fault_code"] == 0


def test_a_failed_rear_wheel_is_replaced_by_the_other():
    """RL at 0 in a launch: slip from the remaining rear wheel; the car is kept and the launch
    reaches the speed of the run without the fault to within 5 %."""
    ok, _ = _run("launch", duration=5.0)
    res, _ = _run("launch", "RL", "zero", 2.0, duration=5.0)
    assert int(res.channels["ctrl_fault_code"][-1]) & D.FAULT_WHEEL_RL
    m = ws.compute_metrics(res)
    assert not m["lost_control"]
    assert res.channels["vx"][-1] == pytest.approx(ok.channels["vx"][-1], rel=0.05)


def test_two_faults_ramp_the_torque_down_to_the_fallback():
    res, _ = _run("launch", "FL", "zero", 2.0, duration=4.0)  # FL, then the yaw rate too
    cfg = load_config()
    ctrl = ws.make_controller("mpc-esc", resolve(cfg, "launch").controller)
    two = Faulty(Faulty(ctrl, "FL", "zero", 2.0), "RR", "sign", 2.0)
    two.name = "mpc-esc"
    res = ws.simulate("launch", controller_obj=two, config=cfg, seed=3, duration=4.0)
    code = int(res.channels["ctrl_fault_code"][-1])
    assert code & D.FAULT_FALLBACK and code & D.FAULT_WHEEL_FL and code & D.FAULT_WHEEL_RR
    limit = cfg.vehicle.motor.torque_max * D_CFG.fallback_torque
    after = res.t >= 2.0 + 0.1 + D_CFG.fallback_time
    assert np.max(np.abs(res.channels["motor_torque_cmd"][after])) <= limit + 1e-9


def test_an_ax_offset_freezes_the_esc_estimate():
    res, _ = _run("paper-tuning-manoeuvre", "ax", "offset", 3.0, 2.0, duration=6.0)
    code = res.channels["ctrl_fault_code"]
    k = np.nonzero(code)[0][0]
    assert code[-1] == D.FAULT_AX
    assert np.any(res.channels["ctrl_esc_enabled"][:k])  # it adapted before
    assert not np.any(res.channels["ctrl_esc_enabled"][k:])


def test_disabled_the_code_stays_zero_and_nothing_changes():
    cfg = load_config()
    data = deep_merge(cfg.model_dump(exclude_unset=True),
                      {"controller": {"diagnosis": {"enabled": False}}})
    off = Config.model_validate(data)
    res, _ = _run("launch", "RL", "zero", 2.0, duration=2.5, cfg=off)
    assert not np.any(res.channels["ctrl_fault_code"])


def _noisy(path, **change):
    base = load_config(path) if path else load_config()
    data = deep_merge(base.model_dump(exclude_unset=True),
                      {"vehicle": {"sensors": {"wheel_speed_noise": 0.05}}, **change})
    return Config.model_validate(data)


SPLIT = {"road": {"mu": 0.6, "time_steps": [[5.0, 0.8, 0.2], [7.0, 0.2, 0.8], [9.0, 0.6, 0.6]]}}


@pytest.mark.parametrize("car,scenario,controller,change", [
    (None, "paper-tuning-manoeuvre", "mpc-esc", SPLIT),
    (None, "paper-braking-mu-drop", "pid-smc", {"road": {"mu": 0.6,
                                                          "time_steps": [[3.0, 0.8, 0.2]]}}),
    ("examples/fs_car.toml", "step-steer", "mpc-esc", {}),
    ("examples/heavy_car.toml", "launch", "pid", {}),
    ("examples/gt_car.toml", "paper-tuning-manoeuvre", "mpc-esc",
     {"road": {"mu": 0.6, "time_steps": [[1.0, 0.3, 0.3]]}}),
    ("examples/gt_car.toml", "paper-tuning-manoeuvre", "pid", SPLIT),
])
def test_no_false_alarm(car, scenario, controller, change):
    """A representative subset of the false-alarm check (docs/faults.md): noisy wheel sensors,
    split friction, low grip with hydraulic braking, other cars."""
    cfg = _noisy(str(ROOT / car) if car else None, **change)
    res = ws.simulate(scenario, controller=controller, config=cfg, seed=5)
    assert not np.any(res.channels["ctrl_fault_code"])


def test_the_bits_are_declared_once():
    values = [f.value for f in D.FAULTS]
    assert len(set(values)) == len(values) and all(v & (v - 1) == 0 for v in values)
    for f in D.FAULTS:
        assert getattr(D, f"FAULT_{f.name}") == f.value
    assert D.FAULT_CODES["WHEEL_RL"] == 4 and D.fault_names(4 | 16) == ["WHEEL_RL", "AX"]
    assert D.FAULT_WHEELS == sum(D.FAULT_CODES[f"WHEEL_{w}"] for w in WHEELS)
    assert D.FAULT_CHANNELS == D.FAULT_WHEELS | D.FAULT_AX | D.FAULT_AY | D.FAULT_YAW | \
        D.FAULT_STEER
    assert D.FAULT_FREEZE_ESC == D.FAULT_AX | D.FAULT_AY
    assert D.FAULT_CAP == D.FAULT_AY | D.FAULT_YAW | D.FAULT_STEER


def test_the_docs_table_is_the_declaration():
    text = (ROOT / "docs" / "faults.md").read_text()
    assert D.fault_table_markdown() in text


@pytest.mark.parametrize("field,value", [
    ("confirm_time", -1.0), ("ratio_tolerance", 0.7), ("erratic_jumps", 1),
    ("fallback_torque", 1.0), ("degraded_cap", 1.5), ("ax_offset_max", 0.0),
])
def test_bad_settings_get_one_line_naming_the_field(field, value):
    with pytest.raises(ConfigError) as err:
        controller_config({"diagnosis": {field: value}})
    msg = str(err.value)
    assert f"diagnosis.{field}" in msg and "\n" not in msg


def test_the_car_sets_the_tracks_and_the_wheel_limit():
    cfg = load_config(ROOT / "examples/fs_car.toml")
    d = resolve(cfg, "launch").controller.diagnosis
    assert d.track_front == cfg.vehicle.body.track_front
    assert d.track_rear == cfg.vehicle.body.track_rear
    assert 2000.0 < d.wheel_accel_max < cfg.controller.plausibility.wheel_accel_max


def test_a_wheel_beside_a_failed_partner_is_not_called_noisy():
    """A sweep_friction run: lost wheel-speed frames (held) stick the rear-left reading at 1.3 s
    (WHEEL_STUCK), then grip drops from 0.9 to 0.2 at 5 s and the rear-right wheel spins up
    against a partner that no longer moves. That is no noise burst: called one, both rear
    wheels failed, the fallback took over and the car was lost (measured before the noise check
    skipped a failed partner)."""
    from wheelslip.faults import FaultsConfig

    data = deep_merge(load_config().model_dump(exclude_unset=True), {
        "road": {"mu": 0.9, "time_steps": [[5.0, 0.2, 0.2], [7.0, 0.6, 0.6]]},
        "vehicle": {"body": {"mass": 1226.6}, "aero": {"downforce_area": 1.584},
                    "sensors": {"wheel_speed_noise": 0.0289, "wheel_speed_delay": 0.01},
                    "motor": {"time_constant": 0.0148}},
        "tire": {"LKX": 0.9487, "LMUX": 1.0971}, "controller": {"mpc": {"N": 1090}}})
    faults = FaultsConfig(wheel_dropout_prob=0.01, wheel_dropout_samples=4,
                          wheel_dropout_mode="hold")
    res = ws.simulate("paper-tuning-manoeuvre", controller="mpc-esc",
                      config=Config.model_validate(data), seed=1267873942, faults=faults)
    code = res.channels["ctrl_fault_code"].astype(int)
    assert code[-1] & D.wheel_bit(2)  # the held rear-left reading, named
    assert not np.any(code & D.wheel_bit(3)) and not np.any(code & D.FAULT_FALLBACK)
    assert not ws.compute_metrics(res)["lost_control"]
