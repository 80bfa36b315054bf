"""The build's one step beyond pyproject.toml: the compiled functions a run calls from Python,
built ahead of time into ``wheelslip._aot`` (:mod:`wheelslip.aot`; about 45 s on the 2-core
machine). Without a C compiler, Python headers or numba's AOT compiler the package installs
without it, and numba compiles on first use instead."""

import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildAheadOfTime(build_ext):
    def build_extension(self, ext: Extension) -> None:
        sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))
        try:
            from wheelslip import aot

            print("wheelslip: compiling the simulation kernels ahead of time (about 45 s)")
            aot.build(Path(self.get_ext_fullpath(ext.name)))
        except Exception as exc:  # noqa: BLE001 - the package works without it, only slower
            print(f"wheelslip: kernels not built ahead of time ({type(exc).__name__}: {exc}); "
                  "numba compiles them on first use", file=sys.stderr)


setup(ext_modules=[Extension("wheelslip._aot", sources=[])],
      cmdclass={"build_ext": BuildAheadOfTime})
