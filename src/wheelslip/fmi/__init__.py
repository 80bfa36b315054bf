"""FMI 2.0: the controller exported as an FMU, and FMUs run as controllers."""
