"""Defaults of a tuning: the tuned parameters and their bounds, the manoeuvre, what is shown."""

from __future__ import annotations

from wheelslip.rules import PAPER_PQN

#: Names of the tuned parameters, in the optimiser's order.
PARAMETERS = ("P", "Q", "N")
#: Default bounds (user units). P, Q: weights on the slip velocity; N: horizon in samples.
#: Linear scaling, as the paper's round values 250/250/1450 suggest; N is an integer.
DEFAULT_LOWER = (1.0, 1.0, 10.0)
DEFAULT_UPPER = (1000.0, 1000.0, 2000.0)
DEFAULT_INTEGER = (2,)
#: The paper's result after 50 C-GLISp iterations.
PAPER_VALUES = tuple(float(v) for v in PAPER_PQN)
DEFAULT_SCENARIO = "paper-tuning-manoeuvre"
DEFAULT_CONTROLLER = "mpc-esc"
#: Channels sent to the interfaces (decimated): the paper's slip of both rear wheels and its
#: reference, motor torque (actual, commanded, driver request), road friction, activity, speed.
TRACE_CHANNELS = (
    "kappa_RL", "kappa_RR", "kappa_ref", "motor_torque", "motor_torque_cmd", "torque_request",
    "mu_RL", "mu_RR", "ctrl_active", "vx",
)
#: Largest number of points per trace sent to an interface.
MAX_TRACE_POINTS = 1000
#: Cut-off of the high-pass filter of the oscillation index (Hz).
OSCILLATION_CUTOFF_HZ = 10.0

#: Metrics shown next to the plots (key, label, scale to display units, unit).
KEY_METRICS = (
    ("slip_rms_error", "slip RMS error", 100.0, "pp"),
    ("overshoot_onset_pp", "overshoot at onset", 1.0, "pp"),
    ("overshoot_mu_change_pp", "overshoot after mu change", 1.0, "pp"),
    ("settling_time_s", "settling time", 1.0, "s"),
    ("torque_rate_rms_Nmps", "torque-rate RMS", 1.0, "N m/s"),
    ("oscillation_index", "oscillation index", 100.0, "% of T_max"),
    ("esc_event_end_error_rms", "optimal-slip error (event ends, RMS)", 100.0, "pp"),
)
