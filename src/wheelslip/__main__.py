"""``python -m wheelslip``: the command line, as the ``wheelslip`` script runs it."""

from .cli import app

app(prog_name="wheelslip")
