"""The installed package's version (``wheelslip.__version__``), importable from any layer."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("wheelslip")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"
