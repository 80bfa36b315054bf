"""Sessions: commit, resume (also after kill -9), refusals, export."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from wheelslip.errors import SessionError, TunerError
from wheelslip.tune.labels import parse_preference
from wheelslip.tune.session import TuningSession
from wheelslip.tune.session_export import export_session
from wheelslip.tune.session_spec import SessionSpec
from wheelslip.tune.store import APPLICATION_ID, SCHEMA_VERSION

from .conftest import SMALL, answer_synthetically, synthetic_labels, synthetic_pref


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _rows(p: Path) -> list[tuple]:
    con = sqlite3.connect(p)
    try:
        return con.execute("SELECT sample, x, best, pref, feasible, satisfactory FROM answers "
                           "ORDER BY sample").fetchall()
    finally:
        con.close()


def test_file_identifies_itself_and_stores_the_spec(new_session):
    s = new_session(iterations=4)
    s.close()
    con = sqlite3.connect(s.path)
    assert con.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    meta = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
    con.close()
    assert meta["lower"] == [1.0, 1.0, 10.0] and meta["upper"] == [1000.0, 1000.0, 2000.0]
    assert meta["integer"] == [2] and meta["seed"] == 0 and meta["iterations"] == 4
    assert meta["scenario"] == "paper-tuning-manoeuvre" and "package_version" in meta


def test_comparison_one_labels_both_and_each_answer_is_committed(new_session):
    s = new_session()
    c1 = s.current()
    assert (c1.k, c1.a_index, c1.b_index, c1.a_labels) == (1, 0, 1, None)
    s.answer("B better", (True, False), (False, False))
    # committed: another connection sees both rows before anything else happens
    assert [r[:4] for r in _rows(s.path)] == [
        (0, json.dumps(c1.a.tolist()), None, None),
        (1, json.dumps(c1.b.tolist()), 0, -1),
    ]
    assert [r[4:] for r in _rows(s.path)] == [(0, 0), (1, 0)]
    c2 = s.current()
    assert (c2.k, c2.a_index, c2.b_index) == (2, 1, 2)  # B won: sample 1 is the best
    np.testing.assert_array_equal(c2.a, c1.b)
    assert c2.a_labels == (True, False)
    s.answer("a", (True, True))
    assert _rows(s.path)[-1][2:4] == (1, 1)
    assert s.current().a_index == 1


def test_resume_gives_the_same_comparison_and_candidates(new_session, tmp_path):
    ref = new_session("ref.sqlite")
    ref_shown = answer_synthetically(ref)
    assert ref.done and len(ref_shown) == SMALL["iterations"]

    s = new_session("s.sqlite")
    answer_synthetically(s, 4)
    s.close()
    again = TuningSession.open(tmp_path / "s.sqlite")
    c = again.current()
    assert c.k == 5
    np.testing.assert_array_equal(c.a, ref_shown[4].a)
    np.testing.assert_array_equal(c.b, ref_shown[4].b)
    answer_synthetically(again)
    assert _rows(tmp_path / "s.sqlite") == _rows(tmp_path / "ref.sqlite")
    again.close()


CRASHER = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    from tune_ui.conftest import SMALL, synthetic_labels, synthetic_pref
    from wheelslip.tune.session import TuningSession
    s = TuningSession.open({path!r}, **SMALL)
    while (c := s.current()) is not None:
        s.answer(synthetic_pref(c.a, c.b), synthetic_labels(c.b),
                 synthetic_labels(c.a) if c.a_labels is None else None)
        print("answered", c.k, flush=True)
        time.sleep(0.05)
""")


def test_kill_9_mid_session_loses_nothing(tmp_path, new_session):
    ref = new_session("ref.sqlite")
    ref_shown = answer_synthetically(ref)
    path = tmp_path / "crash.sqlite"
    code = CRASHER.format(tests=str(Path(__file__).parents[1]), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    answered = 0
    deadline = time.monotonic() + 60
    while answered < 3 and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        answered = int(line.split()[1])
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert answered >= 3, "the subprocess did not get far enough"
    s = TuningSession.open(path)
    assert s.n_answered >= answered  # every answer reported was committed
    c = s.current()
    np.testing.assert_array_equal(c.a, ref_shown[c.k - 1].a)
    np.testing.assert_array_equal(c.b, ref_shown[c.k - 1].b)
    answer_synthetically(s)
    s.close()
    assert _rows(path) == _rows(tmp_path / "ref.sqlite")


@pytest.mark.parametrize(
    ("given", "field"),
    [
        (dict(seed=1), "seed"),
        (dict(scenario="paper-braking-mu-drop"), "scenario"),
        (dict(lower=(1.0, 1.0, 20.0)), "lower"),
        (dict(upper=(1000.0, 900.0, 2000.0)), "upper"),
        (dict(integer=()), "integer"),
        (dict(iterations=7), "iterations"),
        (dict(duration=2.0), "duration"),
    ],
)
def test_resume_with_other_options_is_refused_and_changes_nothing(new_session, given, field):
    s = new_session()
    answer_synthetically(s, 2)
    s.close()
    before = _digest(s.path)
    with pytest.raises(SessionError, match=rf"created with {field}=.*requested {field}="):
        TuningSession.open(s.path, **given)
    assert _digest(s.path) == before
    again = TuningSession.open(s.path, **SMALL)  # the same options are fine
    assert again.n_answered == 2
    again.close()


def _foreign_sqlite(p: Path) -> None:
    con = sqlite3.connect(p)
    con.execute("CREATE TABLE notes (id INTEGER PRIMARY KEY, text TEXT)")
    con.execute("INSERT INTO notes (text) VALUES ('hello')")
    con.commit()
    con.close()


def _edited(p: Path, answers: int, sql: str) -> None:
    """A session with ``answers`` answers, then ``sql`` run on its file behind its back."""
    s = TuningSession.open(p, **SMALL)
    answer_synthetically(s, answers)
    s.close()
    con = sqlite3.connect(p)
    con.execute(sql)
    con.commit()
    con.close()


def _other_schema(p: Path) -> None:
    _edited(p, 0, "PRAGMA user_version = 99")


def _tampered(p: Path) -> None:
    _edited(p, 2, "UPDATE answers SET x = '[1.0, 2.0, 30.0]' WHERE sample = 1")


def _garbled_json(p: Path) -> None:
    _edited(p, 1, "UPDATE meta SET value = '{not json' WHERE key = 'lower'")


def _truncated(p: Path) -> None:
    s = TuningSession.open(p, **SMALL)
    answer_synthetically(s, 3)
    s.close()
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.write_text("P,Q,N\n250,250,1450\n"), "not a SQLite database"),
        (lambda p: p.write_bytes(bytes(range(256)) * 40), "not a SQLite database"),
        (_foreign_sqlite, "not a wheelslip tuning session"),
        (_other_schema, "schema version 99"),
        (_tampered, "do not replay"),
        (_garbled_json, "damaged"),
        (_truncated, "damaged|not a SQLite"),
    ],
    ids=["csv", "binary", "foreign", "schema", "tampered", "json", "truncated"],
)
def test_corrupt_or_foreign_files_are_refused_untouched(tmp_path, make, message):
    p = tmp_path / "bad.sqlite"
    make(p)
    before = _digest(p)
    with pytest.raises(SessionError, match=message):
        TuningSession.open(p, **SMALL)
    assert _digest(p) == before


def test_directory_is_refused(tmp_path):
    with pytest.raises(SessionError, match="expected a file"):
        TuningSession.open(tmp_path)


@pytest.mark.parametrize("bad", ["maybe", "", "AB", 2, -2, 0.5, True, None, [1]])
def test_bad_preference_is_refused_and_nothing_stored(new_session, bad):
    s = new_session()
    answer_synthetically(s, 1)
    c = s.current()
    with pytest.raises(TunerError, match="preference: expected 'A better', 'B better'"):
        s.answer(bad, (True, True))
    assert len(_rows(s.path)) == 2 and s.n_answered == 1
    np.testing.assert_array_equal(s.current().b, c.b)


@pytest.mark.parametrize("bad", [(1, 1), (True,), "ok", None, (True, "yes")])
def test_bad_labels_are_refused(new_session, bad):
    s = new_session()
    with pytest.raises(TunerError, match="b_labels: expected .feasible, satisfactory."):
        s.answer("a", bad)
    assert _rows(s.path) == []


def test_preference_spellings():
    assert [parse_preference(v) for v in ("a", "A better", " B ", "b better", "s", "same",
                                          "About the same", "=", -1, 0, 1)] == [
        1, 1, -1, -1, 0, 0, 0, 0, -1, 0, 1]


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(lower=(1.0, 1.0, 10.0), upper=(1000.0, 1.0, 2000.0)), "bounds of Q: expected finite"),
        (dict(lower=(5.0, 1.0, 10.0), upper=(2.0, 10.0, 2000.0)), "bounds of P: expected finite"),
        (dict(lower=(1.0, 1.0, 10.5)), "bounds of N: an integer variable needs integral"),
        (dict(lower=(1.0, 1.0)), "expected 3 lower and upper values"),
        (dict(iterations=0), "iterations: expected an integer >= 1"),
        (dict(iterations=3, n_initial=5), "n_initial: expected at most"),
        (dict(duration=-1.0), "duration: expected a positive"),
    ],
)
def test_bad_spec_is_refused_before_a_file_exists(tmp_path, kw, message):
    with pytest.raises(TunerError, match=message):
        TuningSession.open(tmp_path / "new.sqlite", **kw)
    assert not (tmp_path / "new.sqlite").exists()


def test_answer_after_the_end_is_refused(new_session):
    s = new_session(iterations=2, n_initial=2)
    answer_synthetically(s)
    assert s.done and s.current() is None
    with pytest.raises(TunerError, match="all 2 comparisons"):
        s.answer("a", (True, True))


def test_two_writers_cannot_both_store_an_answer(new_session):
    s1 = new_session()
    s2 = TuningSession.open(s1.path)
    c = s1.current()
    s1.answer(synthetic_pref(c.a, c.b), synthetic_labels(c.b), synthetic_labels(c.a))
    with pytest.raises(SessionError, match="changed by another process"):
        s2.answer("a", (True, True), (True, True))
    s2.close()
    assert len(_rows(s1.path)) == 2


def test_export_csv_json_and_convergence(new_session, tmp_path):
    s = new_session()
    shown = answer_synthetically(s, 4)
    s.close()
    paths = export_session(s.path, tmp_path / "out")
    with paths["csv"].open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["sample"]) for r in rows] == [0, 1, 2, 3, 4]
    for r, c in zip(rows[1:], shown, strict=True):
        assert [float(r[n]) for n in "PQN"] == c.b.tolist()
        assert int(r["compared_with"]) == c.a_index
    answers = {r["answer"] for r in rows[1:]}
    assert answers <= {"A better", "B better", "about the same"}
    data = json.loads(paths["json"].read_text())
    assert data["meta"]["seed"] == 0 and data["comparisons_answered"] == 4
    assert [a["sample"] for a in data["answers"]] == [0, 1, 2, 3, 4]
    best = data["answers"][data["best_sample"]]["x"]
    assert [data["best"][n] for n in "PQN"] == best
    assert int(rows[-1]["best_after"]) == data["best_sample"]
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_export_of_missing_file_is_refused(tmp_path):
    with pytest.raises(SessionError, match="no such session file"):
        export_session(tmp_path / "nope.sqlite", tmp_path / "out")


def test_spec_round_trip():
    spec = SessionSpec(iterations=9, n_initial=4, duration=2.5, seed=3)
    assert SessionSpec.from_meta(spec.to_meta()) == spec
    assert spec.max_evals == 10
