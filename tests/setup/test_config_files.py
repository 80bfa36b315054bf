"""Reading a configuration file: each read is the file as it is now, and the caller's own."""

from __future__ import annotations

import os

import pytest

from wheelslip.config import read_toml
from wheelslip.errors import ConfigError


def test_a_read_is_the_file_as_it_is_now_and_the_callers_own(tmp_path):
    f = tmp_path / "car.toml"
    f.write_text('[vehicle.body]\nmass = 300.0\n')
    first = read_toml(f)
    first["vehicle"]["body"]["mass"] = -1.0  # the caller's dict: the next read is not touched
    assert read_toml(f) == {"vehicle": {"body": {"mass": 300.0}}}
    st = f.stat()
    f.write_text('[vehicle.body]\nmass = 301.0\n')  # the same size, and the same time forced:
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 1))  # the least change that is seen
    assert read_toml(f)["vehicle"]["body"]["mass"] == 301.0
    f.write_text('[vehicle.body\nmass = 1\n')
    with pytest.raises(ConfigError, match="invalid TOML"):
        read_toml(f)
    f.unlink()
    with pytest.raises(ConfigError, match="file not found"):
        read_toml(f)
