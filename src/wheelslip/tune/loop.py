""":class:`TuningLoop` drives a :class:`~wheelslip.tune.session.TuningSession` for an interactive
interface: while the person looks at comparison ``k`` it simulates what comparison ``k + 1`` can
already be known to need, and speculatively computes the optimiser's next candidate for each of
the three possible preferences so the next pair is usually ready when the answer arrives.
"""

from __future__ import annotations

import copy
import queue
import threading
import time
from concurrent.futures import Future
from typing import Any

from wheelslip.errors import TunerError
from wheelslip.tune.evaluate import Evaluation
from wheelslip.tune.labels import PICK_TEXT, check_labels, parse_pick, parse_preference
from wheelslip.tune.pool import Evaluator


def default_labels(ev: Evaluation) -> tuple[bool, bool]:
    """Labels an interface proposes before the person changes them: (feasible, satisfactory) =
    (safe, safe): every run finished and none, nominal or in the robustness set, lost the car."""
    ok = ev.finished and ev.safe
    return ok, ok


def _speculate(opt: Any, rows: list[tuple[int | None, bool, bool, bool]]):
    """Worker: tell ``opt`` the hypothetical answers ``rows`` and compute its next question."""
    for pref, feasible, satisfactory, against_next in rows:
        opt.tell(pref, feasible=feasible, satisfactory=satisfactory, against_next=against_next)
    if not opt.done:
        opt.ask_question()
    return opt


class TuningLoop:
    """Runs a session for an interactive interface, with prefetching (thread-safe).

    While comparison ``k`` is shown, the loop simulates both its candidates, then for each of the
    three possible preferences (with the proposed labels of the candidates) computes the
    optimiser's next candidate in a worker and simulates it (a three-run question: for each of
    the four answers A, B, C best or about the same, two candidates). When the person's answer
    matches a speculation, the answer is committed and the already advanced optimiser is
    adopted (its history is checked against the committed answers), so the next pair is shown
    at once.
    Otherwise the next candidate is computed after the commit.

    Parameters
    ----------
    session : TuningSession
    evaluator : Evaluator
    speculate : bool
        Prefetch the next comparison (off: compute everything after each answer).
    """

    def __init__(self, session, evaluator: Evaluator, *, speculate: bool = True) -> None:
        self.session = session
        self.evaluator = evaluator
        self.speculate = speculate
        self._lock = threading.RLock()
        self._spec: dict[tuple, Future] = {}
        self._spec_for: int | None = None
        #: seconds from each answer to the moment the next pair was ready to show
        self.waits: list[float] = []
        self._wait_lock = threading.Lock()
        self._waited: set[int] = set()
        # Pool callbacks run on the executor's own thread, which must never block on our lock
        # (the answering thread may hold it while waiting for a pool result): they only put
        # work on this queue, which one daemon thread executes.
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._worker = threading.Thread(target=self._run_tasks, name="tuning-prefetch",
                                        daemon=True)
        self._worker.start()
        with self._lock:
            self._prepare(None)

    # ---------------------------------------------------------------- state
    def comparison(self):
        """The comparison being shown (None when the session is done)."""
        with self._lock:
            return self.session.current()

    def evaluations(self, timeout: float | None = None) -> tuple[Evaluation, ...]:
        """Evaluations of the current runs (A, B) or (A, B, C), waiting up to ``timeout``
        seconds."""
        comp = self.comparison()
        if comp is None:
            raise TunerError("session: all comparisons answered, nothing to evaluate")
        futures = [self.evaluator.submit(x) for x in comp.xs]
        return tuple(f.result(timeout) for f in futures)

    def ready(self) -> bool:
        """True when every evaluation of the current question is finished."""
        comp = self.comparison()
        return comp is not None and all(self.evaluator.cached(x) for x in comp.xs)

    # ---------------------------------------------------------------- answers
    def answer(self, pref: Any, b_labels: tuple[bool, bool] | None = None,
               a_labels: tuple[bool, bool] | None = None, source: str = "person",
               k: int | None = None, c_labels: tuple[bool, bool] | None = None) -> None:
        """Commit the answer about the current comparison and move to the next.

        ``pref`` is parsed by :func:`~wheelslip.tune.labels.parse_preference`; labels are
        ``(feasible, satisfactory)`` and default to :func:`default_labels` of the evaluation;
        ``k``, when given, must be the number of the current comparison (a stale or repeated
        answer is refused). In a three-run question ``pref`` is the best of three
        (:func:`~wheelslip.tune.labels.parse_pick`: ``"A"``, ``"B"``, ``"C"``, ``"same"``) and
        ``c_labels`` C's labels. Invalid input raises :class:`~wheelslip.errors.TunerError` and
        stores nothing.
        """
        t0 = time.perf_counter()
        with self._lock:
            comp = self.session.current()
            if comp is None:
                raise TunerError("answer: the session is complete, no comparison to answer")
            if k is not None and k != comp.k:
                raise TunerError(f"answer: expected an answer to comparison {comp.k}, received "
                                 f"one for comparison {k} (answered already?)")
            pref = parse_preference(pref) if comp.c is None else PICK_TEXT[parse_pick(pref)]
            b_labels = None if b_labels is None else check_labels(b_labels, "b_labels")
            a_labels = None if a_labels is None else check_labels(a_labels, "a_labels")
            if comp.c is None and c_labels is not None:
                raise TunerError("answer: c_labels are for three-run questions "
                                 "(--candidates 3); this session shows two runs")
            if comp.c is not None:
                c_labels = None if c_labels is None else check_labels(c_labels, "c_labels")
            runs = self.evaluations()
            ev_a, ev_b = runs[0], runs[1]
            b_labels = default_labels(ev_b) if b_labels is None else b_labels
            if comp.a_labels is None and a_labels is None:
                a_labels = default_labels(ev_a)
            if comp.c is not None and c_labels is None:
                c_labels = default_labels(runs[2])
            key = self._key(comp, pref, b_labels, a_labels, c_labels)
            fut = self._spec.pop(key, None)
            for other in self._spec.values():
                other.cancel()
            self._spec.clear()
            adopted = None
            if fut is not None and not fut.cancelled():
                try:
                    adopted = fut.result()
                except Exception:  # noqa: BLE001 - fall back to computing it here
                    adopted = None
            self.session.answer(pref, b_labels, a_labels, source=source,
                                metrics=tuple(r.stored_metrics() for r in runs),
                                advanced=adopted, c_labels=c_labels)
            self._prepare(t0)

    @staticmethod
    def _key(comp, pref, b_labels, a_labels, c_labels=None) -> tuple:
        a = tuple(map(bool, a_labels)) if comp.a_labels is None and a_labels is not None else None
        c = None if comp.c is None else tuple(map(bool, c_labels))
        return (comp.k, pref, tuple(map(bool, b_labels)), a, c)

    def _prepare(self, t_answer: float | None) -> None:
        """Submit the current runs; once all are simulated, start the speculations."""
        comp = self.session.current()
        if comp is None:
            return
        futures = [self.evaluator.submit(x) for x in comp.xs]

        def _all_done(_: Future) -> None:
            if all(f.done() for f in futures):
                self._tasks.put((self._on_pair_ready, (comp, futures, t_answer)))

        for f in futures:
            f.add_done_callback(_all_done)

    def _on_pair_ready(self, comp, futures: list[Future], t_answer: float | None) -> None:
        if t_answer is not None:
            with self._wait_lock:
                if comp.k not in self._waited:
                    self._waited.add(comp.k)
                    self.waits.append(time.perf_counter() - t_answer)
        if not self.speculate or comp.k >= self.session.spec.iterations:
            return
        if any(f.cancelled() or f.exception() for f in futures):
            return
        runs = [f.result() for f in futures]
        with self._lock:
            now = self.session.current()
            if now is None or now.k != comp.k or self._spec_for == comp.k:
                return
            self._spec_for = comp.k
            b_lab = default_labels(runs[1])
            a_lab = default_labels(runs[0]) if comp.a_labels is None else None
            c_lab = default_labels(runs[2]) if comp.c is not None else None
            answers = (-1, 1, 0) if comp.c is None else tuple(PICK_TEXT.values())
            for pref in answers:
                rows = self.session.pending_rows(pref, b_lab, a_lab, c_lab)
                opt = copy.deepcopy(self.session.optimizer)
                try:
                    f = self.evaluator.call(_speculate, opt, rows)
                except RuntimeError:  # pool shut down
                    return
                f.add_done_callback(
                    lambda f: self._tasks.put((self._simulate_speculation, (f,)))
                )
                self._spec[self._key(comp, pref, b_lab, a_lab, c_lab)] = f

    def _simulate_speculation(self, f: Future) -> None:
        if f.cancelled() or f.exception() is not None:
            return
        opt = f.result()
        if not opt.done:
            for x in opt.ask_question()[0]:
                self.evaluator.submit(x)

    def _run_tasks(self) -> None:
        while True:
            item = self._tasks.get()
            if item is None:
                return
            fn, args = item
            try:
                fn(*args)
            except RuntimeError:  # pool shut down while closing
                pass
            except Exception:  # noqa: BLE001 - prefetch is best effort; answers redo the work
                pass

    def close(self) -> None:
        """Cancel the speculations and stop the prefetch thread (the evaluator stays open)."""
        with self._lock:
            for f in self._spec.values():
                f.cancel()
            self._spec.clear()
        self._tasks.put(None)
        self._worker.join(timeout=5.0)
