"""Exception hierarchy. Every error a user can cause is a WheelslipError with a one-line message
saying what was expected and what was received; the CLI prints it and exits non-zero."""


class WheelslipError(Exception):
    """Base class of every error wheelslip raises on purpose."""


class ConfigError(WheelslipError, ValueError):
    """Invalid configuration (TOML or keywords): names the field and the expected value."""


class TireFileError(WheelslipError, ValueError):
    """Malformed or unsupported .tir file: names the key and the line."""


class ScenarioError(WheelslipError, KeyError):
    """Unknown scenario name or invalid scenario definition."""

    def __str__(self) -> str:  # KeyError would otherwise print the message in quotes
        return str(self.args[0]) if self.args else ""


class SimulationDiverged(WheelslipError, RuntimeError):
    """The state became non-finite or left its physical range; names the time and the state."""


class ControllerError(WheelslipError, ValueError):
    """Invalid controller parameters (N < 1, negative weight, empty slip range, ...)."""


class TunerError(WheelslipError, ValueError):
    """Invalid tuner input (bounds, preference answer, stored answers that do not replay)."""


class SessionError(TunerError):
    """Unusable tuning session file (not SQLite, another application's, corrupt, or created with
    other bounds, variable types, scenario or seed than requested)."""


class ExportRefused(TunerError):
    """``tune-export`` refuses to write best.toml (the best lost a car or is worse than the
    defaults in the verification sweep); ``paths`` are the files it did write."""

    def __init__(self, message: str, paths: dict | None = None) -> None:
        super().__init__(message)
        self.paths = paths or {}


class CodegenError(WheelslipError, RuntimeError):
    """C export failed: no C compiler, a compile error, or a loaded library that does not match."""


class SweepError(WheelslipError, RuntimeError):
    """A sweep cannot go on (no executor or scheduler, unknown run key); names the cause."""


class MeasurementError(WheelslipError, ValueError):
    """Unusable measured tire data (CSV): names the file, the line and the column."""


class PathArgumentError(WheelslipError, ValueError):
    """A path a user gave cannot be used (missing, a directory where a file is expected, under a
    file, not writable): names the argument and what was expected."""


class ReplayError(WheelslipError, ValueError):
    """A log that cannot be replayed (missing or out-of-range channel, bad map, unreadable file):
    names the file, the channel and what was expected."""


class FmuError(WheelslipError, ValueError):
    """A Functional Mock-up Unit that cannot run as a controller (file missing, not FMI 2.0
    co-simulation, a channel map naming a variable it lacks, an error status from a step):
    names the file and the problem."""


class BenchError(WheelslipError, RuntimeError):
    """A command ``wheelslip bench`` times failed (its exit code and last line)."""
