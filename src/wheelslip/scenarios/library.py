"""The built-in manoeuvres: open-loop basics and the paper's three results.

Throttle is a pedal fraction in [-1, 1] (negative: regenerative braking through the motor), mapped
onto the car's motor torque limits; ``brake`` is the hydraulic brake pedal (0..1).
"""

from __future__ import annotations

from dataclasses import replace

from .driver import Profile, ProfileDriver, SpeedCycleDriver
from .scenario import Scenario, register

steps = Profile.steps

register(
    Scenario(
        name="launch",
        description="Full-torque launch from 0.5 m/s on mu = 0.6 (wheels spin without control)",
        duration=6.0,
        vx0=0.5,
        make_driver=lambda: ProfileDriver(throttle=steps((0.0, 0.0), (0.1, 1.0))),
        road={"mu": 0.6},
    )
)

register(
    Scenario(
        name="coast-down",
        description="Coast-down from 60 m/s with no torque and no brakes on mu = 1.0 (road loads)",
        duration=40.0,
        vx0=60.0,
        make_driver=ProfileDriver,
        road={"mu": 1.0},
    )
)

register(
    Scenario(
        name="step-steer",
        description="Steering step of 0.015 rad at 1 s, 30 m/s, light throttle, mu = 1.0",
        duration=6.0,
        vx0=30.0,
        make_driver=lambda: ProfileDriver(
            throttle=Profile.constant(0.08), steering=steps((0.0, 0.0), (1.0, 0.015), ramp=0.1)
        ),
        road={"mu": 1.0},
    )
)

register(
    Scenario(
        name="paper-braking-mu-drop",
        description="Straight-line regenerative braking from 50 m/s, mu = 0.6 to 4 s, 0.4 after",
        duration=8.0,
        vx0=50.0,
        make_driver=lambda: ProfileDriver(throttle=steps((0.0, 0.0), (0.2, -1.0))),
        road={"mu": 0.6, "time_steps": [[4.0, 0.4, 0.4]]},
        paper="Fig. MPC_results (MPC vs PID, friction drop at 4 s)",
        v_max=50.0,
        scaled=lambda sc, s: replace(sc, vx0=sc.vx0 * s),
    )
)

register(
    Scenario(
        name="paper-esc-cycles",
        description="Repeated full acceleration and regenerative braking between 20 and 60 m/s "
        "for 100 s on mu = 0.6; ESC starts from kappa_hat = 3 %",
        duration=100.0,
        vx0=20.0,
        make_driver=lambda: SpeedCycleDriver(v_low=20.0, v_high=60.0),
        road={"mu": 0.6},
        controller={"esc": {"kappa_init": 0.03}},
        paper="Fig. ESC_results (operating points on the mu-kappa curve)",
        v_max=60.0,
        scaled=lambda sc, s: replace(
            sc, vx0=sc.vx0 * s, make_driver=lambda: SpeedCycleDriver(v_low=20.0 * s,
                                                                    v_high=60.0 * s)),
    )
)

register(
    Scenario(
        name="paper-tuning-manoeuvre",
        description="Repeated acceleration and braking from 25 m/s: mu 0.6 -> 0.4 at 5 s and back "
        "at 7 s, steering 8-10 s, hydraulic braking 10-12 s",
        duration=14.0,
        vx0=25.0,
        make_driver=lambda: ProfileDriver(
            throttle=steps(
                (0.0, 0.0), (0.2, 1.0), (3.0, -1.0), (4.5, 1.0), (10.0, -1.0), (12.0, 1.0)
            ),
            brake=steps((0.0, 0.0), (10.0, 0.1), (12.0, 0.0)),
            steering=steps((0.0, 0.0), (8.0, 0.007), (10.0, 0.0), ramp=0.3),
        ),
        road={"mu": 0.6, "time_steps": [[5.0, 0.4, 0.4], [7.0, 0.6, 0.6]]},
        paper="Fig. cGLISpTuning (the manoeuvre used to compare parameter sets)",
    )
)
