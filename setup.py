"""The build's one step beyond pyproject.toml: the compiled functions a run calls from Python,
built ahead of time into ``wheelslip._aot`` and ``wheelslip._aot_mf6`` (:mod:`wheelslip.aot`;
about 25 s on the 2-core machine). Without a C compiler, Python headers or numba's AOT compiler
(or with ``WHEELSLIP_AOT=0``) the package installs without them, and numba compiles on first
use instead."""

import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))
from wheelslip.aot import EXTENSIONS  # noqa: E402 - the package's source, before it is installed


class BuildAheadOfTime(build_ext):
    def build_extensions(self) -> None:
        if os.environ.get("WHEELSLIP_AOT", "1") == "0":
            print("wheelslip: WHEELSLIP_AOT=0, kernels not built ahead of time")
            self.extensions = []  # nothing to install
            return
        try:
            from wheelslip import aot

            print("wheelslip: compiling the simulation kernels ahead of time (about 25 s)")
            aot.build({part: Path(self.get_ext_fullpath(name))
                       for part, name in EXTENSIONS.items()})
        except Exception as exc:  # noqa: BLE001 - the package works without them, only slower
            print(f"wheelslip: kernels not built ahead of time ({type(exc).__name__}: {exc}); "
                  "numba compiles them on first use", file=sys.stderr)
            self.extensions = []  # nothing to install


setup(ext_modules=[Extension(name, sources=[]) for name in EXTENSIONS.values()],
      cmdclass={"build_ext": BuildAheadOfTime})
