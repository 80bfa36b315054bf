"""Persistent tuning sessions: one SQLite file per session, resumable after any crash.

The file holds a ``meta`` table (bounds, integer flags, scenario, seed, budget, package version)
and one ``answers`` row per sample shown, written in a committed transaction before the next
candidate is computed. The optimiser's state is a pure function of its options and the
answers (:meth:`~wheelslip.tune.cglisp.CGLISp.replay`), so reopening the file gives the same
comparison with the same candidates, even after ``kill -9``.

The file (:mod:`wheelslip.tune.store`) is recognised by ``PRAGMA application_id`` and its layout
by ``PRAGMA user_version``; another program's SQLite file, a newer schema, a damaged file or a
session created with other bounds, variable types, scenario or seed is refused with a
:class:`~wheelslip.errors.SessionError` and left untouched.

Comparisons (questions) are numbered from 1. Comparison 1 shows samples 0 and 1 (both are
labelled); comparison ``k > 1`` shows the current best (A) against the new sample ``k`` (B). A
session of ``iterations`` comparisons shows ``iterations + 1`` samples. With ``candidates=3`` a
question shows the best (A) and two new samples (B, C; question 1 shows samples 0, 1, 2); the
person picks the best of the three (or "about the same"), stored as two ordinary rows
(:func:`~wheelslip.tune.labels.pick_rows`: B against A, or against C when C is picked, and C
against the best after B; ``2 * iterations + 1`` samples).
"""

from __future__ import annotations

import copy
import json
import sqlite3
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from wheelslip.errors import SessionError, TunerError
from wheelslip.tune import store
from wheelslip.tune.cglisp import Answer, CGLISp
from wheelslip.tune.labels import check_labels, parse_pick, parse_preference, pick_rows
from wheelslip.tune.robustness import Perturbation, describe
from wheelslip.tune.session_spec import CHECKED_FIELDS, Comparison, SessionSpec
from wheelslip.version import __version__

__all__ = ["Comparison", "SessionSpec", "TuningSession", "open_session"]


class TuningSession:
    """A C-GLISp tuning session stored in a SQLite file.

    Open with :meth:`open`; :meth:`current` gives the comparison to show, :meth:`answer` stores
    the answer and advances. Thread-safe for one process (the web server's threads share it).
    """

    def __init__(self, path: Path, con: sqlite3.Connection, spec: SessionSpec,
                 meta: dict[str, Any], rows: list[dict[str, Any]]) -> None:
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
        con = store.open_sqlite(path)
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
            if key in ("lower", "upper", "integer", "names", "log", "robustness"):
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
                            (json.dumps(interface),))
            meta["interface"] = interface
        return cls(path, con, stored, meta, rows)

    @classmethod
    def _create(cls, path: Path, spec: SessionSpec, interface: str | None) -> TuningSession:
        spec.optimizer()  # the optimiser's own checks, before anything is written
        if path.parent and not path.parent.exists():
            raise SessionError(f"session {path}: directory {path.parent} does not exist")
        con = store.open_sqlite(path)
        meta = {
            **spec.to_meta(),
            "app": "wheelslip-tune",
            "package_version": __version__,
            "created_utc": store.now(),
            "interface": interface,
        }
        try:
            store.create(path, con, meta)
        except BaseException:
            con.close()
            raise
        return cls(path, con, spec, meta, [])

    @staticmethod
    def _read(path: Path, con: sqlite3.Connection):
        meta, rows = store.read(path, con)
        try:
            spec = SessionSpec.from_meta(meta)
        except (TunerError, TypeError, KeyError) as err:
            raise SessionError(f"session {path}: meta table damaged ({err})") from None
        if len(rows) > spec.max_evals:
            raise SessionError(f"session {path}: {len(rows)} answers, more than the budget of "
                               f"{spec.max_evals} samples")
        return spec, meta, rows

    # ------------------------------------------------------------------ state
    def _answers(self) -> list[Answer]:
        return [
            Answer(tuple(float(v) for v in r["x"]), r["best"], r["pref"], bool(r["feasible"]),
                   bool(r["satisfactory"]))
            for r in self._rows
        ]

    @property
    def n_samples(self) -> int:
        """Samples answered (stored rows)."""
        return len(self._rows)

    @property
    def n_answered(self) -> int:
        """Comparisons (questions) answered."""
        return max(0, len(self._rows) - 1) // (self.spec.candidates - 1)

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
                three = self.spec.candidates == 3
                if n == 0:
                    a, _ = self.optimizer.ask()
                    nxt = copy.deepcopy(self.optimizer)
                    nxt.tell(None)  # samples 1, 2 are initial-design points: labels do not matter
                    new, _ = nxt.ask_question()
                    self._current = Comparison(1, a, new[0], 0, 1, None,
                                               new[1] if three else None, 2 if three else None)
                else:
                    new, best = self.optimizer.ask_question()
                    ib = self.optimizer.best_index
                    if best is None or ib is None:
                        raise SessionError(f"{self.path}: {n} answers stored but no best sample")
                    r = self._rows[ib]
                    k = self.optimizer.question_of(n)
                    self._current = Comparison(k, best, new[0], ib, n,
                                               (bool(r["feasible"]), bool(r["satisfactory"])),
                                               new[1] if three else None,
                                               n + 1 if three else None)
            return self._current

    def pending_rows(self, pref: Any, b_labels: tuple[bool, bool],
                     a_labels: tuple[bool, bool] | None = None,
                     c_labels: tuple[bool, bool] | None = None) -> list[tuple]:
        """The (pref, feasible, satisfactory, against_next) rows the optimiser is told for this
        answer (``pref`` as :meth:`answer` takes it)."""
        comp = self.current()
        if comp is None:
            return []
        rows = [] if comp.a_labels is not None else [(None, *(a_labels or (True, True)), False)]
        if comp.c is None:
            return rows + [(parse_preference(pref), *b_labels, False)]
        (pb, nb), (pc, _) = pick_rows(parse_pick(pref))
        return rows + [(pb, *b_labels, nb), (pc, *(c_labels or (True, True)), False)]

    def answer(self, pref: Any, b_labels: tuple[bool, bool] = (True, True),
               a_labels: tuple[bool, bool] | None = None, *, source: str = "person",
               metrics: tuple[dict | None, ...] = (None, None),
               advanced: CGLISp | None = None,
               c_labels: tuple[bool, bool] | None = None) -> None:
        """Store the answer to the current comparison (committed), then advance the optimiser.

        Parameters
        ----------
        pref : see :func:`parse_preference`; a three-run question: :func:`parse_pick`
            About A (the best) and B (the candidate); with three runs, which of A, B, C is
            best (``"A"``, ``"B"``, ``"C"`` or ``"same"``).
        b_labels, a_labels : (feasible, satisfactory)
            Labels of B, and of A for comparison 1 (default: feasible and satisfactory).
        source : str
            Who answered (``person``, ``oracle:<name>``).
        metrics : (dict or None, ...)
            Metrics of A's, B's (and C's) runs, stored with the samples for export and plots.
        advanced : CGLISp, optional
            An optimiser already told this answer and asked (a prefetch speculation); adopted
            when its history equals the stored answers, otherwise ignored.
        c_labels : (feasible, satisfactory)
            Labels of C (three-run questions only; default feasible and satisfactory).
        """
        with self._lock:
            comp = self.current()
            if comp is None:
                raise TunerError(f"answer: all {self.spec.iterations} comparisons of session "
                                 f"{self.path} are answered")
            c_pref, c_lab = None, (True, True)
            if comp.c is None:
                code, b_against = parse_preference(pref), comp.a_index
                if c_labels is not None:
                    raise TunerError("answer: c_labels are for three-run questions "
                                     "(--candidates 3); this session shows two runs")
            else:
                (code, next_b), (c_pref, _) = pick_rows(parse_pick(pref))
                b_against = comp.c_index if next_b and comp.c_index is not None else comp.a_index
                c_lab = check_labels(c_labels if c_labels is not None else (True, True),
                                     "c_labels")
            b_labels = check_labels(b_labels, "b_labels")
            a_labels = check_labels(a_labels if a_labels is not None else (True, True), "a_labels")
            metrics = tuple(metrics) + (None,) * (3 - len(metrics))
            t = store.now()
            new: list[dict[str, Any]] = []
            if comp.a_labels is None:
                new.append(dict(sample=0, x=[float(v) for v in comp.a], best=None, pref=None,
                                feasible=a_labels[0], satisfactory=a_labels[1], source=source,
                                created_utc=t, metrics=metrics[0]))
            new.append(dict(sample=comp.b_index, x=[float(v) for v in comp.b], best=b_against,
                            pref=code, feasible=b_labels[0], satisfactory=b_labels[1],
                            source=source, created_utc=t, metrics=metrics[1]))
            if comp.c is not None:
                new.append(dict(sample=comp.c_index, x=[float(v) for v in comp.c],
                                best=comp.b_index if code == -1 and b_against == comp.a_index
                                else comp.a_index, pref=c_pref,
                                feasible=c_lab[0], satisfactory=c_lab[1], source=source,
                                created_utc=t, metrics=metrics[2]))
            store.insert_answers(self._con, self.path, new)
            self._rows.extend(new)
            self._current = None
            expected = self._answers()
            if advanced is not None and advanced.history == expected:
                self.optimizer = advanced
            else:
                for r in new:
                    self.optimizer.tell(r["pref"], feasible=r["feasible"],
                                        satisfactory=r["satisfactory"],
                                        against_next=r["best"] == r["sample"] + 1)

    def close(self) -> None:
        """Close the file (answers are already committed)."""
        self._con.close()

    def __enter__(self) -> TuningSession:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _show(v: Any) -> str:
    if isinstance(v, tuple | list) and v and all(isinstance(x, Perturbation) for x in v):
        return "[" + describe(v) + "]"
    if isinstance(v, tuple | list):
        return "(" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + ")"
    return repr(v)


def open_session(path: str | Path, **given: Any) -> TuningSession:
    """Shorthand for :meth:`TuningSession.open`."""
    return TuningSession.open(path, **given)
