""".tir reading and writing: real files, malformed files, units, round trip."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from wheelslip.errors import TireFileError
from wheelslip.tire import (
    MagicFormula52,
    MagicFormula61,
    default_tire_path,
    load,
    load_default,
    save,
)
from wheelslip.tire import coefficients as C


def _default_text() -> str:
    return Path(default_tire_path()).read_text()


def _write(tmp_path: Path, text: str, name: str = "t.tir", crlf: bool = False) -> Path:
    p = tmp_path / name
    data = text.replace("\n", "\r\n") if crlf else text
    p.write_bytes(data.encode())
    return p


def test_reads_every_shared_file(shared_tires):
    files = sorted(shared_tires.glob("*.tir"))
    assert len(files) >= 3
    for f in files:
        text = f.read_bytes().decode("latin-1")
        fittyp = int(re.search(r"FITTYP\s*=\s*(\d+)", text).group(1))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = load(f)  # any version (MF 6.x: the MagicFormula61 subclass)
        assert t["FITTYP"] == fittyp and t.fittyp == fittyp
        assert isinstance(t, MagicFormula61) == (fittyp in (61, 62))
        f0 = t.forces(t["FNOMIN"], 0.1, 0.0)
        assert 0.3 * t["FNOMIN"] < float(f0.fx) < 1.5 * t["FNOMIN"]


def test_shared_mf52_values_and_crlf(shared_tires):
    f = shared_tires / "MagicFormula52_Paramerters.tir"
    assert b"\r\n" in f.read_bytes()
    with pytest.warns(UserWarning, match="Q_RE0") as rec:
        t = load(f)
    assert len(rec) == 1  # one warning listing every defaulted coefficient
    assert t["PCX1"] == 1.3605 and t["PKY1"] == -29.1 and t["FNOMIN"] == 9416.6
    assert t["UNLOADED_RADIUS"] == 0.4 and t["LONGVL"] == 15
    assert t.extra["USER_SUB_ID"] == 815 and t.extra["FILE_TYPE"] == "tir"


def test_default_tire_has_no_missing_coefficients():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t = load_default()
    assert 0.32 <= t.r0 <= 0.34
    assert 3000.0 <= t["FNOMIN"] <= 6000.0


def test_comments_quotes_and_unknown_keys_round_trip(tmp_path):
    text = (
        _default_text().replace(
            "[MODEL]",
            "[MODEL]\n! a bang comment line\nMY_TOOL_KEY = 'a $ inside quotes' $ trailing\n"
            "OTHER_NUMBER = 1.5e-3\n",
        )
        + "[SHAPE]\n{radial width}\n 1.0    0.0\n 1.0    0.4\n"
    )
    t = load(_write(tmp_path, text, crlf=True))
    assert t.extra["MY_TOOL_KEY"] == "a $ inside quotes"
    assert t.extra["OTHER_NUMBER"] == 1.5e-3
    out = tmp_path / "out.tir"
    save(t, out)
    t2 = load(out)
    assert t2 == t
    assert dict(t2.extra) == dict(t.extra)
    assert "{radial width}" in out.read_text() and " 1.0    0.4" in out.read_text()
    # scaled tire round-trips with the new value
    s = t.with_scaling(LMUX=0.6)
    save(s, out)
    assert load(out)["LMUX"] == 0.6


def test_round_trip_shared_mf52(tmp_path, shared_tires):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = load(shared_tires / "MagicFormula52_Paramerters.tir")
        save(t, tmp_path / "rt.tir")
        t2 = load(tmp_path / "rt.tir")
    assert t2 == t
    assert np.array_equal(t2.packed, t.packed)


def test_round_trip_from_dict_without_layout(tmp_path):
    coef = {k: 1.0 for k in C.SCALING_FACTORS}
    coef.update(FNOMIN=3000.0, UNLOADED_RADIUS=0.3, PCX1=1.6, PDX1=1.3, PKX1=25.0, PCY1=1.4,
                PDY1=1.2, PKY1=-20.0, MY_KEY="hello")
    with pytest.warns(UserWarning):
        t = MagicFormula52(coef)
    save(t, tmp_path / "d.tir")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the written file has every coefficient: no defaults
        back = load(tmp_path / "d.tir")
    assert back == t
    assert back.extra["MY_KEY"] == "hello"


def test_units_are_converted(tmp_path):
    text = _default_text()
    text = text.replace("LENGTH                   = 'meter'", "LENGTH = 'mm'")
    text = text.replace("FORCE                    = 'newton'", "FORCE = 'kN'")
    text = text.replace("ANGLE                    = 'radians'", "ANGLE = 'degrees'")
    text = re.sub(r"UNLOADED_RADIUS\s*=\s*0.33", "UNLOADED_RADIUS = 330", text)
    text = re.sub(r"FNOMIN\s*=\s*4000", "FNOMIN = 4", text)
    text = re.sub(r"VERTICAL_STIFFNESS\s*=\s*280000", "VERTICAL_STIFFNESS = 0.28", text)  # kN/mm
    text = re.sub(r"LONGVL\s*=\s*20", "LONGVL = 20000", text)  # mm/s
    text = re.sub(r"VXLOW\s*=\s*1 ", "VXLOW = 1000 ", text)  # mm/s
    text = re.sub(r"ALPMAX\s*=\s*0.5", "ALPMAX = 30", text)  # degrees
    text = re.sub(r"KVLOW0\s*=\s*3000", "KVLOW0 = 0.003", text)  # kN s/mm
    t = load(_write(tmp_path, text))
    ref = load_default()
    assert t["UNLOADED_RADIUS"] == pytest.approx(0.33)
    assert t["FNOMIN"] == pytest.approx(4000.0)
    assert t["VERTICAL_STIFFNESS"] == pytest.approx(280000.0)
    assert t["LONGVL"] == pytest.approx(20.0)
    assert t["KVLOW0"] == pytest.approx(3000.0)
    assert t.extra["ALPMAX"] == pytest.approx(math.radians(30))
    assert t["PKX1"] == ref["PKX1"]  # MF coefficients are dimensionless: never converted
    assert np.allclose(t.packed, ref.packed, rtol=1e-12)


def test_mass_and_time_units(tmp_path):
    text = _default_text().replace("MASS                     = 'kg'", "MASS = 'gram'")
    text = text.replace("TIME                     = 'second'", "TIME = 'millisecond'")
    text = text.replace("[DIMENSION]", "[INERTIA]\nMASS = 9000\nIYY = 1e3\n[DIMENSION]")
    t = load(_write(tmp_path, text))
    assert t.extra["MASS"] == pytest.approx(9.0)
    assert t.extra["IYY"] == pytest.approx(1.0)  # g m^2 -> kg m^2 (LENGTH still meter)
    assert t["LONGVL"] == pytest.approx(20000.0)  # m/ms -> m/s
    assert t["KVLOW0"] == pytest.approx(3000.0 * 1e-3)  # N ms/m -> N s/m


def _line_of(text: str, key: str) -> int:
    for i, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"\s*{key}\s*=", line):
            return i
    raise AssertionError(key)


@pytest.mark.parametrize("key", list(C.REQUIRED))
def test_missing_required_key_names_key_and_line(tmp_path, key):
    text = _default_text()
    lines = [ln for ln in text.splitlines() if not re.match(rf"\s*{key}\s*=", ln)]
    with pytest.raises(TireFileError, match=rf":\d+: missing required coefficient {key}\b"):
        load(_write(tmp_path, "\n".join(lines) + "\n"))


def test_missing_section_names_key_and_last_line(tmp_path):
    text = _default_text()
    cut = text.index("[LATERAL_COEFFICIENTS]")
    end = text.index("[ROLLING_COEFFICIENTS]")
    short = text[:cut] + text[end:]
    msg = r"t\.tir:\d+: missing required coefficient PCY1 and no"
    with pytest.raises(TireFileError, match=msg):
        load(_write(tmp_path, short))


def test_non_numeric_value_names_key_and_line(tmp_path):
    text = re.sub(r"PDX2\s*=\s*-0.08", "PDX2 = -0.08x", _default_text())
    line = _line_of(text, "PDX2")
    with pytest.raises(TireFileError, match=rf"t\.tir:{line}: PDX2: expected a number"):
        load(_write(tmp_path, text))
    text = re.sub(r"PDX2\s*=\s*-0.08", "PDX2 = 'steep'", _default_text())
    with pytest.raises(TireFileError, match=rf"t\.tir:{line}: PDX2: expected a number"):
        load(_write(tmp_path, text))


def test_unknown_unit_names_key_and_line(tmp_path):
    text = _default_text().replace("FORCE                    = 'newton'", "FORCE = 'poundal'")
    line = _line_of(text, "FORCE")
    with pytest.raises(TireFileError, match=rf"t\.tir:{line}: FORCE: unknown unit 'poundal'"):
        load(_write(tmp_path, text))


@pytest.mark.parametrize("value", ["5", "60", "6.1", "'six'"])
def test_unsupported_fittyp_names_key_and_line(tmp_path, value):
    text = re.sub(r"FITTYP\s*=\s*6", f"FITTYP = {value}", _default_text())
    line = _line_of(text, "FITTYP")
    with pytest.raises(TireFileError, match=rf"t\.tir:{line}: FITTYP.*unsupported value"):
        load(_write(tmp_path, text))


@pytest.mark.parametrize("value", ["61", "62"])
def test_mf52_file_labelled_mf6_names_the_missing_mf6_key(tmp_path, value):
    # an MF 5.2 parameter set with FITTYP 61/62 lacks what MF 6.x needs (pressure, carcass)
    text = re.sub(r"FITTYP\s*=\s*6", f"FITTYP = {value}", _default_text())
    with pytest.raises(TireFileError, match=r"t\.tir:\d+: missing required coefficient NOMPRES"):
        load(_write(tmp_path, text))


def test_mf61_class_refuses_mf52_file_and_points_to_load(tmp_path):
    text = _default_text()
    line = _line_of(text, "FITTYP")
    with pytest.raises(TireFileError, match=rf"t\.tir:{line}: FITTYP = 6: 6 is MF 5.2.*load\(\)"):
        load(_write(tmp_path, text), MagicFormula61)


def test_fittyp_21_accepted(tmp_path):
    text = re.sub(r"FITTYP\s*=\s*6", "FITTYP = 21", _default_text())
    assert load(_write(tmp_path, text)).fittyp == 21


def test_missing_file():
    with pytest.raises(TireFileError, match="not found"):
        load("/nonexistent/x.tir")


def test_secondary_defaults_warn_once_listing_them(tmp_path):
    text = "\n".join(
        ln for ln in _default_text().splitlines() if not re.match(r"\s*(PEX1|RBY2|QSY1)\s*=", ln)
    )
    with pytest.warns(UserWarning) as rec:
        t = load(_write(tmp_path, text))
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "PEX1=0" in msg and "RBY2=0" in msg and "QSY1=0" in msg
    assert t["PEX1"] == 0.0
