"""Persistent tuning sessions: one SQLite file per session, resumable after any crash.

The file holds a ``meta`` table (bounds, integer flags, scenario, seed, budget, package version)
and one ``answers`` row per sample shown, written in a committed transaction before the next
candidate is computed. The optimiser's state is a pure function of its options and the
answers (:meth:`~wheelslip.tune.cglisp.CGLISp.replay`), so reopening the file gives the same
comparison with the same candidates, even after ``kill -9``.

The file is recognised by ``PRAGMA application_id`` (:data:`APPLICATION_ID`) and its layout by
``PRAGMA user_version`` (:data:`SCHEMA_VERSION`); another program's SQLite file, a newer schema,
a damaged file or a session created with other bounds, variable types, scenario or seed is
refused with a :class:`~wheelslip.errors.SessionError` and left untouched.

Comparisons are numbered from 1. Comparison 1 shows samples 0 and 1 (both are labelled);
comparison ``k > 1`` shows the current best (A) against the new sample ``k`` (B). A session of
``iterations`` comparisons shows ``iterations + 1`` samples.
"""

from __future__ import annotations

import copy
import csv
import datetime as _dt
import json
import math
import sqlite3
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wheelslip import __version__
from wheelslip.errors import SessionError, TunerError
from wheelslip.tune.cglisp import Answer, CGLISp
from wheelslip.tune.evaluate import (
    DEFAULT_CONTROLLER,
    DEFAULT_INTEGER,
    DEFAULT_LOWER,
    DEFAULT_SCENARIO,
    DEFAULT_UPPER,
    PARAMETERS,
    EvalSpec,
)

#: ``PRAGMA application_id`` of a wheelslip tuning session ("WSTU").
APPLICATION_ID = 0x57535455
#: ``PRAGMA user_version``: layout of the tables below.
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE answers (
    sample       INTEGER PRIMARY KEY,   -- 0, 1, ... in the order shown
    x            TEXT NOT NULL,         -- JSON list, user units
    best         INTEGER,               -- sample it was compared with (NULL for sample 0)
    pref         INTEGER CHECK (pref IN (-1, 0, 1)),  -- -1 sample preferred, +1 best preferred
    feasible     INTEGER NOT NULL CHECK (feasible IN (0, 1)),
    satisfactory INTEGER NOT NULL CHECK (satisfactory IN (0, 1)),
    source       TEXT NOT NULL,         -- 'person', 'oracle:<name>'
    created_utc  TEXT NOT NULL,
    metrics      TEXT                   -- JSON metrics of the sample's run, if known
);
"""

#: Spellings accepted for a preference, mapped to the optimiser's code (-1: B, the new candidate,
#: preferred; 0: about the same; +1: A, the current best, preferred).
PREFERENCE_WORDS = {
    "a": 1, "a better": 1, "b": -1, "b better": -1,
    "s": 0, "same": 0, "about the same": 0, "=": 0,
}  # fmt: skip
PREFERENCE_TEXT = {1: "A better", -1: "B better", 0: "about the same"}


def parse_preference(value: Any) -> int:
    """The optimiser's code for a preference given as text (``'a'``, ``'B better'``, ``'same'``,
    ...) or as the code itself (-1, 0, +1); anything else raises TunerError."""
    if isinstance(value, str):
        code = PREFERENCE_WORDS.get(value.strip().lower())
        if code is not None:
            return code
    elif isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_):
        if int(value) in (-1, 0, 1):
            return int(value)
    raise TunerError(
        f"preference: expected 'A better', 'B better' or 'about the same' (a / b / s, or "
        f"+1 / -1 / 0), received {value!r}"
    )


@dataclass(frozen=True)
class SessionSpec:
    """What a session is about; stored in the file and checked on every resume.

    Attributes
    ----------
    lower, upper : tuple of float
        Bounds of ``names`` in user units (``lower < upper``).
    integer : tuple of int
        Indices of integer variables.
    scenario, seed, duration, controller, config_path
        The runs (see :class:`~wheelslip.tune.evaluate.EvalSpec`).
    iterations : int
        Number of comparisons (``iterations + 1`` samples).
    n_initial : int
        Size of the optimiser's initial design.
    names : tuple of str
        Names of the variables (configuration paths; ``P``, ``Q``, ``N`` for the MPC's).
    log : tuple of int
        Indices of the log-scaled variables.
    extra_scenarios : tuple of str
        Further manoeuvres shown (and judged) with ``scenario`` in every comparison.
    """

    lower: tuple[float, ...] = DEFAULT_LOWER
    upper: tuple[float, ...] = DEFAULT_UPPER
    integer: tuple[int, ...] = DEFAULT_INTEGER
    scenario: str = DEFAULT_SCENARIO
    seed: int = 0
    iterations: int = 50
    n_initial: int = 13
    duration: float | None = None
    controller: str = DEFAULT_CONTROLLER
    config_path: str | None = None
    names: tuple[str, ...] = PARAMETERS
    log: tuple[int, ...] = ()
    extra_scenarios: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in self.lower)
        hi = tuple(float(v) for v in self.upper)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "integer", tuple(sorted(int(i) for i in self.integer)))
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "log", tuple(sorted(int(i) for i in self.log)))
        object.__setattr__(self, "extra_scenarios", tuple(self.extra_scenarios))
        if not (len(lo) == len(hi) == len(self.names)):
            raise TunerError(f"bounds: expected {len(self.names)} lower and upper values "
                             f"({', '.join(self.names)}), received {len(lo)} and {len(hi)}")
        for name, a, b in zip(self.names, lo, hi, strict=True):
            if not (math.isfinite(a) and math.isfinite(b)) or a >= b:
                raise TunerError(f"bounds of {name}: expected finite lower < upper, received "
                                 f"lower={a:g}, upper={b:g}")  # fmt: skip
        for i in self.integer:
            if not 0 <= i < len(lo):
                raise TunerError(f"integer: expected indices in 0..{len(lo) - 1}, received {i}")
            if lo[i] != round(lo[i]) or hi[i] != round(hi[i]):
                raise TunerError(f"bounds of {self.names[i]}: an integer variable needs integral "
                                 f"bounds, received {lo[i]:g}..{hi[i]:g}")  # fmt: skip
        for name, v, least in (("iterations", self.iterations, 1), ("n_initial", self.n_initial, 2),
                               ("seed", self.seed, 0)):  # fmt: skip
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < least:
                raise TunerError(f"{name}: expected an integer >= {least}, received {v!r}")
        if self.n_initial > self.iterations + 1:
            raise TunerError(f"n_initial: expected at most iterations + 1 = {self.iterations + 1}"
                             f" samples, received {self.n_initial}")  # fmt: skip
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise TunerError(f"duration: expected a positive number of seconds, received "
                             f"{self.duration!r}")  # fmt: skip

    @property
    def max_evals(self) -> int:
        """Samples shown: one more than the comparisons."""
        return self.iterations + 1

    @property
    def eval_spec(self) -> EvalSpec:
        """The runs' specification."""
        return EvalSpec(self.scenario, self.seed, self.duration, self.controller, self.config_path,
                        self.names, self.integer, self.extra_scenarios)  # fmt: skip

    def optimizer(self) -> CGLISp:
        """A fresh optimiser for this session."""
        return CGLISp(self.lower, self.upper, integer=self.integer, log=self.log,
                      n_initial=self.n_initial,
                      max_evals=self.max_evals, seed=self.seed)  # fmt: skip

    def to_meta(self) -> dict[str, Any]:
        """JSON-ready dict (lists for tuples)."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> SessionSpec:
        """The spec stored in a session's meta table."""
        kw = {k: meta[k] for k in cls.__dataclass_fields__ if k in meta}
        for k in ("lower", "upper", "integer", "names", "log", "extra_scenarios"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)


#: Fields of SessionSpec a resume must match (when given), with the option that sets them.
CHECKED_FIELDS = {
    "names": "--param", "lower": "--param/--bounds", "upper": "--param/--bounds",
    "integer": "--param :int", "log": "--param :log",
    "scenario": "--scenario", "extra_scenarios": "--scenario (repeated)", "seed": "--seed",
    "iterations": "--iterations",
    "n_initial": "--n-initial", "duration": "--duration", "controller": "controller",
    "config_path": "--config",
}  # fmt: skip


@dataclass(frozen=True)
class Comparison:
    """One comparison to show.

    Attributes
    ----------
    k : int
        Number of the comparison, 1..iterations.
    a, b : ndarray
        A: the current best (sample ``a_index``); B: the new candidate (sample ``b_index``).
    a_labels : tuple of bool or None
        Stored (feasible, satisfactory) of A; None for comparison 1, where A is labelled too.
    """

    k: int
    a: np.ndarray
    b: np.ndarray
    a_index: int
    b_index: int
    a_labels: tuple[bool, bool] | None


#: CSV column names that say their unit where the metric's key does not (fractions in files).
CSV_COLUMNS = {"slip_rms_error": "slip_rms_error_frac",
               "oscillation_index": "oscillation_index_frac"}


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def _open_sqlite(path: Path) -> sqlite3.Connection:
    try:
        con = sqlite3.connect(path, timeout=10.0, isolation_level=None, check_same_thread=False)
        con.execute("PRAGMA synchronous = FULL")
        con.execute("PRAGMA foreign_keys = ON")
        return con
    except sqlite3.OperationalError as err:
        raise SessionError(f"session {path}: cannot open ({err})") from None
    except sqlite3.Error as err:
        raise SessionError(f"session {path}: not a SQLite database or damaged ({err})") from None


class TuningSession:
    """A C-GLISp tuning session stored in a SQLite file.

    Open with :meth:`open`; :meth:`current` gives the comparison to show, :meth:`answer` stores
    the answer and advances. Thread-safe for one process (the web server's threads share it).
    """

    def __init__(self, path: Path, con: sqlite3.Connection, spec: SessionSpec,
                 meta: dict[str, Any], rows: list[dict[str, Any]]) -> None:  # fmt: skip
        import threading

        self.path = path
        self.spec = spec
        self.meta = meta
        self._con = con
        self._rows = rows
        self._lock = threading.RLock()
        self.optimizer = spec.optimizer()
        try:
            self.optimizer.replay(self._answers())
        except TunerError as err:
            con.close()
            raise SessionError(f"session {path}: stored answers do not replay ({err})") from None
        self._current: Comparison | None = None

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, path: str | Path, spec: SessionSpec | None = None,
             **given: Any) -> TuningSession:
        """Open (or create) the session in ``path``.

        For a new file the spec is ``spec`` (default :class:`SessionSpec`) updated with
        ``given``. For an existing file the stored spec is used; every field in ``given`` (and
        every field of ``spec`` when given) must equal the stored value, otherwise
        :class:`~wheelslip.errors.SessionError` is raised and the file is not touched.
        ``interface`` (e.g. ``"web"`` or ``"oracle:engineer"``) is recorded, not checked.
        """
        path = Path(path)
        interface = given.pop("interface", None)
        unknown = set(given) - set(SessionSpec.__dataclass_fields__)
        if unknown:
            raise TunerError(f"session: unknown option {sorted(unknown)[0]!r}")
        exists = path.exists() and path.stat().st_size > 0
        if path.exists() and path.is_dir():
            raise SessionError(f"session {path}: expected a file, received a directory")
        if not exists:
            new_spec = SessionSpec(**{**(asdict(spec) if spec else {}), **given})
            return cls._create(path, new_spec, interface)
        con = _open_sqlite(path)
        try:
            stored, meta, rows = cls._read(path, con)
        except BaseException:
            con.close()
            raise
        want = dict(given)
        if spec is not None:
            want = {**asdict(spec), **given}
        if "names" in want and tuple(want["names"]) != stored.names:
            con.close()
            raise SessionError(
                f"session {path}: created with parameters {', '.join(stored.names)}, requested "
                f"{', '.join(want['names'])} (--param); resume without --param or start a new "
                f"session file"
            )
        for key, value in want.items():
            if value is None and key in ("duration", "config_path") and key not in given:
                continue
            if key in ("lower", "upper", "integer", "names", "log"):
                try:
                    value = getattr(SessionSpec(**{**asdict(stored), key: value}), key)
                except TunerError:
                    con.close()
                    raise
            if getattr(stored, key) != value:
                con.close()
                raise SessionError(
                    f"session {path}: created with {key}={_show(getattr(stored, key))}, "
                    f"requested {key}={_show(value)} ({CHECKED_FIELDS.get(key, key)}); resume "
                    f"without that option or start a new session file"
                )
        if interface is not None and interface != meta.get("interface"):
            with con:
                con.execute("INSERT OR REPLACE INTO meta VALUES ('interface', ?)",
                            (json.dumps(interface),))  # fmt: skip
            meta["interface"] = interface
        return cls(path, con, stored, meta, rows)

    @classmethod
    def _create(cls, path: Path, spec: SessionSpec, interface: str | None) -> TuningSession:
        spec.optimizer()  # the optimiser's own checks, before anything is written
        if path.parent and not path.parent.exists():
            raise SessionError(f"session {path}: directory {path.parent} does not exist")
        con = _open_sqlite(path)
        meta = {
            **spec.to_meta(),
            "app": "wheelslip-tune",
            "package_version": __version__,
            "created_utc": _now(),
            "interface": interface,
        }
        try:
            if con.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]:
                raise SessionError(f"session {path}: SQLite file of another application (has "
                                   f"tables but no wheelslip application id)")  # fmt: skip
            con.execute("BEGIN IMMEDIATE")
            for stmt in _SCHEMA.split(";"):
                if stmt.strip():
                    con.execute(stmt)
            con.executemany("INSERT INTO meta VALUES (?, ?)",
                            [(k, json.dumps(v)) for k, v in meta.items()])  # fmt: skip
            con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            con.execute("COMMIT")
        except sqlite3.Error as err:
            con.close()
            raise SessionError(f"session {path}: cannot create ({err})") from None
        except BaseException:
            con.close()
            raise
        return cls(path, con, spec, meta, [])

    @staticmethod
    def _read(path: Path, con: sqlite3.Connection):
        try:
            app_id = con.execute("PRAGMA application_id").fetchone()[0]
            version = con.execute("PRAGMA user_version").fetchone()[0]
        except sqlite3.DatabaseError as err:
            raise SessionError(f"session {path}: not a SQLite database or damaged "
                               f"({err})") from None
        if app_id != APPLICATION_ID:
            raise SessionError(f"session {path}: not a wheelslip tuning session (SQLite "
                               f"application_id {app_id:#x}, expected {APPLICATION_ID:#x})")
        if version != SCHEMA_VERSION:
            raise SessionError(f"session {path}: schema version {version}, this wheelslip "
                               f"{__version__} reads version {SCHEMA_VERSION}")  # fmt: skip
        try:
            if con.execute("PRAGMA quick_check").fetchone()[0] != "ok":
                raise SessionError(f"session {path}: damaged (SQLite quick_check failed)")
            meta = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
            cur = con.execute(
                "SELECT sample, x, best, pref, feasible, satisfactory, source, created_utc, "
                "metrics FROM answers ORDER BY sample"
            )
            cols = [c[0] for c in cur.description]
            rows = [dict(zip(cols, r, strict=True)) for r in cur]
            for i, r in enumerate(rows):
                if r["sample"] != i:
                    raise SessionError(f"session {path}: answers table damaged (sample {i} "
                                       f"missing, found {r['sample']})")  # fmt: skip
                r["x"] = json.loads(r["x"])
                r["metrics"] = json.loads(r["metrics"]) if r["metrics"] else None
        except sqlite3.DatabaseError as err:
            raise SessionError(f"session {path}: damaged ({err})") from None
        except (json.JSONDecodeError, TypeError) as err:
            raise SessionError(f"session {path}: damaged (unreadable value: {err})") from None
        try:
            spec = SessionSpec.from_meta(meta)
        except (TunerError, TypeError, KeyError) as err:
            raise SessionError(f"session {path}: meta table damaged ({err})") from None
        if len(rows) > spec.max_evals:
            raise SessionError(f"session {path}: {len(rows)} answers, more than the budget of "
                               f"{spec.max_evals} samples")  # fmt: skip
        return spec, meta, rows

    # ------------------------------------------------------------------ state
    def _answers(self) -> list[Answer]:
        return [
            Answer(tuple(float(v) for v in r["x"]), r["best"], r["pref"], bool(r["feasible"]),
                   bool(r["satisfactory"]))  # fmt: skip
            for r in self._rows
        ]

    @property
    def n_samples(self) -> int:
        """Samples answered (stored rows)."""
        return len(self._rows)

    @property
    def n_answered(self) -> int:
        """Comparisons answered."""
        return max(0, len(self._rows) - 1)

    @property
    def done(self) -> bool:
        """True when every comparison is answered."""
        return len(self._rows) >= self.spec.max_evals

    @property
    def best(self) -> np.ndarray | None:
        """Current best sample (None before comparison 1 is answered)."""
        return self.optimizer.best

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Stored answers as dicts (a copy)."""
        return copy.deepcopy(self._rows)

    def current(self) -> Comparison | None:
        """The comparison to show (None when done). Computing it may run the acquisition."""
        with self._lock:
            if self.done:
                return None
            if self._current is None:
                n = len(self._rows)
                if n == 0:
                    a, _ = self.optimizer.ask()
                    nxt = copy.deepcopy(self.optimizer)
                    nxt.tell(None)  # sample 1 is an initial-design point: labels do not matter
                    b, _ = nxt.ask()
                    self._current = Comparison(1, a, b, 0, 1, None)
                else:
                    b, a = self.optimizer.ask()
                    ib = self.optimizer.best_index
                    r = self._rows[ib]
                    self._current = Comparison(n, a, b, ib, n,
                                               (bool(r["feasible"]), bool(r["satisfactory"])))
            return self._current

    def pending_rows(self, pref: int, b_labels: tuple[bool, bool],
                     a_labels: tuple[bool, bool] | None = None) -> list[tuple]:
        """The (pref, feasible, satisfactory) triples the optimiser is told for this answer."""
        comp = self.current()
        if comp is None:
            return []
        rows = [] if comp.a_labels is not None else [(None, *(a_labels or (True, True)))]
        return rows + [(pref, *b_labels)]

    def answer(self, pref: Any, b_labels: tuple[bool, bool] = (True, True),
               a_labels: tuple[bool, bool] | None = None, *, source: str = "person",
               metrics: tuple[dict | None, dict | None] = (None, None),
               advanced: CGLISp | None = None) -> None:
        """Store the answer to the current comparison (committed), then advance the optimiser.

        Parameters
        ----------
        pref : see :func:`parse_preference`
            About A (the best) and B (the candidate).
        b_labels, a_labels : (feasible, satisfactory)
            Labels of B, and of A for comparison 1 (default: feasible and satisfactory).
        source : str
            Who answered (``person``, ``oracle:<name>``).
        metrics : (dict or None, dict or None)
            Metrics of A's and B's runs, stored with the samples for export and plots.
        advanced : CGLISp, optional
            An optimiser already told this answer and asked (a prefetch speculation); adopted
            when its history equals the stored answers, otherwise ignored.
        """
        with self._lock:
            comp = self.current()
            if comp is None:
                raise TunerError(f"answer: all {self.spec.iterations} comparisons of session "
                                 f"{self.path} are answered")  # fmt: skip
            pref = parse_preference(pref)
            b_labels = _labels(b_labels, "b_labels")
            a_labels = _labels(a_labels if a_labels is not None else (True, True), "a_labels")
            t = _now()
            new: list[dict[str, Any]] = []
            if comp.a_labels is None:
                new.append(dict(sample=0, x=[float(v) for v in comp.a], best=None, pref=None,
                                feasible=a_labels[0], satisfactory=a_labels[1], source=source,
                                created_utc=t, metrics=metrics[0]))  # fmt: skip
            new.append(dict(sample=comp.b_index, x=[float(v) for v in comp.b], best=comp.a_index,
                            pref=pref, feasible=b_labels[0], satisfactory=b_labels[1],
                            source=source, created_utc=t, metrics=metrics[1]))  # fmt: skip
            try:
                self._con.execute("BEGIN IMMEDIATE")
                self._con.executemany(
                    "INSERT INTO answers VALUES (:sample, :x, :best, :pref, :feasible, "
                    ":satisfactory, :source, :created_utc, :metrics)",
                    [_sql_row(r) for r in new],
                )  # fmt: skip
                self._con.execute("COMMIT")
            except sqlite3.IntegrityError as err:
                self._con.execute("ROLLBACK")
                raise SessionError(f"session {self.path}: answer not stored, the file was changed "
                                   f"by another process ({err}); reopen it") from None
            except sqlite3.Error as err:
                if self._con.in_transaction:
                    self._con.execute("ROLLBACK")
                raise SessionError(f"session {self.path}: answer not stored ({err})") from None
            self._rows.extend(new)
            self._current = None
            expected = self._answers()
            if advanced is not None and advanced.history == expected:
                self.optimizer = advanced
            else:
                for r in new:
                    self.optimizer.tell(r["pref"], feasible=r["feasible"],
                                        satisfactory=r["satisfactory"])  # fmt: skip

    def close(self) -> None:
        """Close the file (answers are already committed)."""
        self._con.close()

    def __enter__(self) -> TuningSession:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ reports
    def history(self) -> list[dict[str, Any]]:
        """One dict per comparison answered: k, A and B parameters, preference, labels, best."""
        out = []
        best_after = 0
        for r in self._rows[1:]:
            k = r["sample"]
            a = self._rows[r["best"]]
            if r["pref"] == -1:
                best_after = k
            out.append({
                "k": k, "a_sample": r["best"], "b_sample": k,
                "a": dict(zip(self.spec.names, a["x"], strict=True)),
                "b": dict(zip(self.spec.names, r["x"], strict=True)),
                "answer": PREFERENCE_TEXT[r["pref"]],
                "b_feasible": bool(r["feasible"]), "b_satisfactory": bool(r["satisfactory"]),
                "best_sample_after": best_after, "source": r["source"],
                "created_utc": r["created_utc"],
            })  # fmt: skip
        return out

    def table(self) -> list[dict[str, Any]]:
        """One flat dict per sample (for CSV): parameters, answer, labels, best, key metrics (SI
        units and fractions; the column name says which, e.g. ``slip_rms_error_frac``)."""
        from wheelslip.tune.evaluate import KEY_METRICS

        out = []
        best = None
        for r in self._rows:
            k = r["sample"]
            if k == 0 or r["pref"] == -1:
                best = k
            m = r["metrics"] or {}
            row = {"sample": k, "comparison": k if k else None}
            row.update(dict(zip(self.spec.names, r["x"], strict=True)))
            row.update({
                "compared_with": r["best"],
                "answer": None if r["pref"] is None else PREFERENCE_TEXT[r["pref"]],
                "feasible": bool(r["feasible"]), "satisfactory": bool(r["satisfactory"]),
                "best_after": best, "source": r["source"], "created_utc": r["created_utc"],
            })  # fmt: skip
            for key, *_ in KEY_METRICS:
                row[CSV_COLUMNS.get(key, key)] = m.get(key)
            row["score"] = m.get("score")
            out.append(row)
        return out

    def export_csv(self, path: str | Path) -> Path:
        """Write :meth:`table` as CSV; returns the path."""
        path = Path(path)
        rows = self.table()
        fields = list(rows[0]) if rows else ["sample", *self.spec.names]
        with path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            for r in rows:
                w.writerow({k: "" if v is None else v for k, v in r.items()})
        return path

    def to_dict(self) -> dict[str, Any]:
        """Meta, answers (with metrics) and the current best, JSON-ready."""
        best = self.best
        return _jsonable({
            "meta": self.meta,
            "answers": self._rows,
            "best": None if best is None else dict(zip(self.spec.names, best.tolist(),
                                                       strict=True)),
            "best_sample": self.optimizer.best_index,
            "comparisons_answered": self.n_answered,
            "iterations": self.spec.iterations,
        })  # fmt: skip

    def export_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON; returns the path."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    def convergence(self) -> dict[str, list]:
        """Per comparison answered: best parameters after it, and the metrics of that best."""
        out: dict[str, list] = {"k": [], **{n: [] for n in self.spec.names},
                                "slip_rms_error": [], "score": []}  # fmt: skip
        best = 0
        for r in self._rows[1:]:
            if r["pref"] == -1:
                best = r["sample"]
            b = self._rows[best]
            out["k"].append(r["sample"])
            for name, v in zip(self.spec.names, b["x"], strict=True):
                out[name].append(v)
            m = b["metrics"] or {}
            out["slip_rms_error"].append(m.get("slip_rms_error"))
            out["score"].append(m.get("score"))
        return out

    def plot_convergence(self, path: str | Path | None = None):
        """Figure of the best parameters (and its metrics, when stored) against the comparison;
        saved as PNG when ``path`` is given. Returns the matplotlib Figure."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        c = self.convergence()
        has_score = any(v is not None for v in c["score"])
        fig = Figure(figsize=(8, 7.5 if has_score else 5.5), layout="constrained")
        axes = fig.subplots(3 if has_score else 2, 1, sharex=True)
        ax1, ax2 = axes[0], axes[1]
        for name, lo, hi in zip(self.spec.names, self.spec.lower, self.spec.upper, strict=True):
            v = np.asarray(c[name], dtype=float)
            ax1.plot(c["k"], (v - lo) / (hi - lo), marker=".", label=f"{name} ({lo:g}..{hi:g})")
        ax1.set_ylabel("best, scaled to bounds (-)")
        ax1.set_ylim(-0.05, 1.05)
        ax1.set_title(f"{self.path.name}: {self.n_answered} of {self.spec.iterations} comparisons")
        err = np.array([np.nan if v is None else 100 * v for v in c["slip_rms_error"]])
        ax2.plot(c["k"], err, marker=".", color="C3", label="slip RMS error of the best")
        ax2.set_ylabel("slip RMS error (pp)")
        if has_score:
            sc = np.array([np.nan if v is None else v for v in c["score"]])
            axes[2].plot(c["k"], sc, marker=".", color="C4", label="oracle score of the best")
            axes[2].set_ylabel("oracle score (-, lower\nis better)")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        axes[-1].set_xlabel("comparison")
        if path is not None:
            fig.savefig(path, dpi=100)
        return fig

    def plot_landscape(self, path: str | Path | None = None):
        """Sensitivity figure: the oracle score (the slip RMS error when no score is stored, e.g.
        a person's session) of every evaluated sample against each tuned parameter, infeasible
        samples marked, the best ringed; saved as PNG when ``path`` is given. Returns the
        matplotlib Figure."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        ms = [r["metrics"] or {} for r in self._rows]
        has_score = any(m.get("score") is not None for m in ms)
        key, label = ("score", "oracle score (-, lower is better)") if has_score else (
            "slip_rms_error", "slip RMS error (pp)")  # fmt: skip
        scale = 1.0 if has_score else 100.0
        y = np.array([np.nan if m.get(key) is None else scale * m[key] for m in ms])
        X = np.array([r["x"] for r in self._rows], dtype=float).reshape(len(self._rows), -1)
        feas = np.array([bool(r["feasible"]) for r in self._rows])
        n = len(self.spec.names)
        cols = min(n, 3)
        rows = -(-n // cols)
        fig = Figure(figsize=(4.2 * cols, 3.4 * rows + 0.6), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, sharey=True, squeeze=False)).ravel()
        ib = self.optimizer.best_index
        for j, (name, ax) in enumerate(zip(self.spec.names, axes, strict=False)):
            if X.size:
                order = np.arange(len(y))
                sc = ax.scatter(X[feas, j], y[feas], c=order[feas], cmap="viridis", s=18,
                                vmin=0, vmax=max(len(y) - 1, 1), label="feasible")  # fmt: skip
                ax.scatter(X[~feas, j], np.where(np.isfinite(y[~feas]), y[~feas], np.nanmax(
                    y, initial=0.0)), marker="x", color="C3", s=22, label="infeasible")
                if ib is not None:
                    ax.scatter([X[ib, j]], [y[ib]], s=90, facecolors="none", edgecolors="k",
                               label="best")  # fmt: skip
            if j in self.spec.log:
                ax.set_xscale("log")
            lo, hi = self.spec.lower[j], self.spec.upper[j]
            if j in self.spec.log:
                ax.set_xlim(lo / 1.1, hi * 1.1)  # samples on a bound stay visible
            else:
                ax.set_xlim(lo - 0.03 * (hi - lo), hi + 0.03 * (hi - lo))
            ax.set_xlabel(name)
            ax.grid(True, alpha=0.3)
            if j % cols == 0:
                ax.set_ylabel(label)
        for ax in axes[n:]:
            ax.axis("off")
        if X.size:
            axes[0].legend(fontsize=7, loc="best")
            fig.colorbar(sc, ax=list(axes[:n]), label="sample (order shown)", shrink=0.8)
        fig.suptitle(f"{self.path.name}: {label} of the {len(y)} samples against each tuned "
                     f"parameter", fontsize=10)  # fmt: skip
        if path is not None:
            fig.savefig(path, dpi=100)
        return fig

    def best_config_data(self) -> dict[str, Any] | None:
        """The configuration the best sample ran with, as TOML data: the session's ``--config``
        (a relative tire file made absolute) with the best tuned values; None before
        comparison 1."""
        from wheelslip.config import deep_merge, read_toml
        from wheelslip.tune.evaluate import candidate_overrides

        best = self.best
        if best is None:
            return None
        data: dict[str, Any] = {}
        if self.spec.config_path:
            data = read_toml(self.spec.config_path)
            tire = data.get("tire")
            if isinstance(tire, dict) and tire.get("file") and not Path(tire["file"]).is_absolute():
                tire["file"] = str(Path(self.spec.config_path).resolve().parent / tire["file"])
        return deep_merge(data, candidate_overrides(tuple(best), self.spec.names,
                                                    self.spec.integer))  # fmt: skip

    def export_best_toml(self, path: str | Path) -> Path | None:
        """Write :meth:`best_config_data` as a configuration file (for ``simulate --config``,
        ``export-c --config``); returns the path, or None before comparison 1."""
        import tomli_w

        data = self.best_config_data()
        if data is None:
            return None
        path = Path(path)
        head = (f"# wheelslip: the best {', '.join(self.spec.names)} of tuning session "
                f"{self.path.name} after "
                f"{self.n_answered} of {self.spec.iterations} comparisons\n"
                f"# (scenario {self.spec.scenario}, configuration "
                f"{self.spec.config_path or 'the package defaults'}).\n"
                "# Use: wheelslip simulate / sweep / export-c --config best.toml\n\n")  # fmt: skip
        path.write_text(head + tomli_w.dumps(data))
        return path

    def export(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``answers.csv``, ``session.json``, ``convergence.png``, ``landscape.png`` and
        (once a comparison is answered) ``best.toml`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "csv": self.export_csv(out / "answers.csv"),
            "json": self.export_json(out / "session.json"),
            "png": out / "convergence.png",
            "landscape": out / "landscape.png",
        }
        self.plot_convergence(paths["png"])
        self.plot_landscape(paths["landscape"])
        toml = self.export_best_toml(out / "best.toml")
        if toml is not None:
            paths["toml"] = toml
        return paths


def _sql_row(r: dict[str, Any]) -> dict[str, Any]:
    m = r["metrics"]
    return {**r, "x": json.dumps(r["x"]), "feasible": int(r["feasible"]),
            "satisfactory": int(r["satisfactory"]),
            "metrics": None if m is None else json.dumps(_jsonable(m))}  # fmt: skip


def _labels(v: Any, where: str) -> tuple[bool, bool]:
    if (
        not isinstance(v, tuple | list)
        or len(v) != 2
        or not all(isinstance(b, bool | np.bool_) for b in v)
    ):
        raise TunerError(f"{where}: expected (feasible, satisfactory) as two booleans, "
                         f"received {v!r}")  # fmt: skip
    return bool(v[0]), bool(v[1])


def _show(v: Any) -> str:
    if isinstance(v, tuple | list):
        return "(" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + ")"
    return repr(v)


def _jsonable(v: Any) -> Any:
    """Plain JSON values (numpy scalars to Python, non-finite floats to None)."""
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    return v


def open_session(path: str | Path, **given: Any) -> TuningSession:
    """Shorthand for :meth:`TuningSession.open`."""
    return TuningSession.open(path, **given)


def export_session(path: str | Path, out_dir: str | Path) -> dict[str, Path]:
    """Export an existing session file (CSV, JSON, convergence PNG) without changing it."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        raise SessionError(f"session {path}: no such session file")
    with TuningSession.open(path) as s:
        return s.export(out_dir)


__all__ = [
    "APPLICATION_ID", "SCHEMA_VERSION", "Comparison", "SessionSpec", "TuningSession",
    "export_session", "open_session", "parse_preference",
]  # fmt: skip
