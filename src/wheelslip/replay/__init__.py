"""Replay of logged data through the controller (``wheelslip replay``): logs (CSV, MDF4, CAN with
a DBC), channel maps, sample-and-hold resampling onto the controller period. See docs/replay.md."""

from .inputs import ECU_INPUTS, measurements_from, sample_and_hold
from .logs import ChannelMap, identity_map, load_map, read_log
from .run import REPLAY_COLUMNS, Replay, replay, write_outputs

__all__ = [
    "ECU_INPUTS",
    "REPLAY_COLUMNS",
    "ChannelMap",
    "Replay",
    "identity_map",
    "load_map",
    "measurements_from",
    "read_log",
    "replay",
    "sample_and_hold",
    "write_outputs",
]
