"""wheelslip: wheel-slip control for electric race cars.

Simulator (Magic Formula 5.2 tires, rear-wheel-drive electric car), analytic MPC with integral
action, extremum-seeking optimal-slip estimation, preference-based tuning and C export.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("wheelslip")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]

# numba's cache keyed on every package source a compiled function depends on (before any is
# compiled; see wheelslip.sim.jit_cache)
from .sim import jit_cache as _jit_cache  # noqa: E402

_jit_cache.install()
