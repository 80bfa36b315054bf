"""Terminal interface of a tuning session: a side-by-side PNG and questions at the prompt.

Each comparison is drawn (matplotlib) into one PNG, overwritten for every comparison; it is
opened once with ``xdg-open`` (or ``open`` on macOS) when such a viewer exists, and most viewers
reload it when it changes. The answers are asked at the prompt: ``a`` / ``b`` / ``s`` for the
preference, then for each new candidate ``o`` (ok), ``n`` (stable but not acceptable) or ``u``
(unstable); an empty answer keeps the proposal shown in brackets. A three-run question
(``--candidates 3``) asks for the best of A, B and C (``a`` / ``b`` / ``c`` / ``s``). Invalid
answers are asked again. Ctrl-C or end of input stops with every answer given so far saved.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from wheelslip.tune.defaults import KEY_METRICS
from wheelslip.tune.evaluate import Evaluation
from wheelslip.tune.loop import TuningLoop, default_labels

LABEL_WORDS = {
    "o": (True, True), "ok": (True, True),
    "n": (True, False), "not acceptable": (True, False),
    "u": (False, False), "unstable": (False, False),
}
PREF_PROMPT = "Which is better?  [a] A   [b] B   [s] about the same   [q] quit: "
#: The question of a three-run question (``--candidates 3``).
PICK_PROMPT = ("Which is best?  [a] A   [b] B   [c] C   [s] about the same (none stands out)   "
               "[q] quit: ")


def _shade_active(ax, t: np.ndarray, tr: dict) -> None:
    act = tr.get("ctrl_active", np.zeros_like(t)) > 0.5
    ax.fill_between(t, 0, 1, where=act, color="gold", alpha=0.15, lw=0,
                    transform=ax.get_xaxis_transform())


def _plot_slips(ax, ev: Evaluation, legend: bool = True) -> dict | None:
    """Rear slips and reference (%) of one run on ``ax``; the traces, or None if it diverged."""
    if ev.diverged is not None:
        ax.text(0.5, 0.5, f"diverged:\n{ev.diverged}", ha="center", va="center",
                transform=ax.transAxes, color="C3", wrap=True)
        return None
    tr = {k: np.asarray(v, dtype=float) for k, v in ev.traces.items()}
    t = tr["t"]
    _shade_active(ax, t, tr)
    ax.plot(t, 100 * tr["kappa_RL"], lw=0.8, label="slip RL")
    ax.plot(t, 100 * tr["kappa_RR"], lw=0.8, label="slip RR")
    ax.plot(t, 100 * tr["kappa_ref"], "k--", lw=1.0, label="reference")
    slips = 100 * np.concatenate([tr["kappa_RL"], tr["kappa_RR"], tr["kappa_ref"]])
    slips = slips[np.isfinite(slips)]
    if slips.size:
        lo, hi = max(slips.min(), -40.0), min(slips.max(), 40.0)
        pad = 0.05 * max(hi - lo, 1.0)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel("slip (%)")
    if legend:
        ax.legend(loc="upper right", fontsize=8)
    return tr


def plot_pair(ev_a: Evaluation, ev_b: Evaluation, title: str = "", names=("P", "Q", "N"),
              ev_c: Evaluation | None = None):
    """Side-by-side figure of two (or, with ``ev_c``, three) evaluations: rear slips vs
    reference, motor torque, friction and the key metrics, then the slips on every further
    manoeuvre. Returns the matplotlib Figure (not attached to a GUI)."""
    from matplotlib.figure import Figure

    runs = [("A (best)", ev_a), ("B (candidate)", ev_b)]
    if ev_c is not None:
        runs.append(("C (candidate)", ev_c))
    n_more = max(len(ev.others) for _, ev in runs)
    fig = Figure(figsize=(7 * len(runs), 10 + 2.2 * n_more), layout="constrained")
    axes = fig.subplots(4 + n_more, len(runs), height_ratios=(3, 2, 1, 1.1) + (2,) * n_more)
    for j, (tag, ev) in enumerate(runs):
        params = "  ".join(f"{n}={v:.6g}" for n, v in zip(names, ev.x, strict=True))
        ax_s, ax_t, ax_m, ax_x = axes[:4, j]
        ax_x.axis("off")
        ax_s.set_title(f"{tag}: {params}" + (f"\n{ev.scenario}" if n_more else ""),
                       fontsize=10)
        for ax, other in zip(axes[4:, j], ev.others, strict=False):
            ax.set_title(other.scenario, fontsize=9)
            _plot_slips(ax, other, legend=False)
            ax.set_xlabel("time (s)")
        tr = _plot_slips(ax_s, ev)
        if tr is None:
            continue
        t = tr["t"]
        _shade_active(ax_t, t, tr)
        ax_t.plot(t, tr["motor_torque"], lw=0.8, label="motor")
        ax_t.plot(t, tr["motor_torque_cmd"], lw=0.8, label="command")
        ax_t.plot(t, tr["torque_request"], ":", color="grey", lw=1.0, label="driver")
        ax_t.set_ylabel("motor torque (N m)")
        ax_t.legend(loc="upper right", fontsize=8)
        ax_m.plot(t, tr["mu_RL"], label="mu RL")
        ax_m.plot(t, tr["mu_RR"], "--", label="mu RR")
        ax_m.set_ylabel("friction")
        ax_m.set_xlabel("time (s)")
        text = "\n".join(_metric_line(ev, key, label, scale, unit)
                         for key, label, scale, unit in KEY_METRICS)
        ax_x.text(0.0, 1.0, text, transform=ax_x.transAxes, fontsize=8, family="monospace",
                  va="top")
    if title:
        fig.suptitle(title)
    return fig


def _metric_line(ev: Evaluation, key: str, label: str, scale: float, unit: str) -> str:
    v = ev.metrics.get(key)
    return f"{label:26s} {'-' if v is None else f'{v * scale:9.3f}'} {unit}"


def open_viewer(path: Path) -> bool:
    """Open ``path`` with the desktop's viewer in the background; False when there is none."""
    opener = shutil.which("xdg-open")
    if opener is None and sys.platform == "darwin":
        opener = shutil.which("open")
    if opener is None:
        return False
    try:
        subprocess.Popen([opener, str(path)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        return False
    return True


def _ask(prompt: str, choices: dict, ask: Callable[[str], str], say: Callable[[str], None],
         default=None):
    while True:
        raw = ask(prompt).strip().lower()
        if not raw and default is not None:
            return default
        if raw in choices:
            return choices[raw]
        say(f"  not an answer: {raw!r}; expected one of {', '.join(sorted(choices))}")


def _flags(ev: Evaluation) -> str:
    """What a person must know beside the figure: a diverged run, a run that lost the car
    (nominal or in the robustness set)."""
    out = "" if ev.finished else "  [diverged]"
    lost = [r for r in ev.lost_runs if ev.finished or not r.startswith("nominal")]
    return out + (f"  [loses the car: {', '.join(lost)}]" if lost else "")


def _labels_text(lab: tuple[bool, bool]) -> str:
    return "ok" if lab == (True, True) else ("n" if lab[0] else "u")


def run_terminal(loop: TuningLoop, png: str | Path, *, ask: Callable[[str], str] = input,
                 say: Callable[[str], None] = print, viewer: bool = True) -> bool:
    """Ask every remaining comparison at the prompt; True when the session is complete.

    Parameters
    ----------
    loop : TuningLoop
    png : path of the side-by-side figure (overwritten for each comparison).
    ask, say : prompt and print functions (replaceable for tests).
    viewer : open the PNG with the desktop's viewer once.

    Quitting (``q``), end of input and Ctrl-C return False with every committed answer kept.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    png = Path(png)
    s = loop.session
    opened = not viewer
    prefs = {"a": "A", "b": "B", "s": "same", "=": "same", "q": None}
    try:
        while (comp := loop.comparison()) is not None:
            runs = loop.evaluations()
            ev_a, ev_b = runs[0], runs[1]
            ev_c = runs[2] if comp.c is not None else None
            fig = plot_pair(ev_a, ev_b, f"{s.path.name}: comparison {comp.k} of "
                            f"{s.spec.iterations}", s.spec.names, ev_c)
            fig.savefig(png, dpi=90)
            if not opened:
                opened = open_viewer(png)
                if not opened:
                    say(f"(no image viewer found; open {png} yourself)")
            best = "  ".join(f"{n}={v:.6g}" for n, v in zip(s.spec.names, comp.a, strict=True))
            cand = "  ".join(f"{n}={v:.6g}" for n, v in zip(s.spec.names, comp.b, strict=True))
            say(f"\ncomparison {comp.k} of {s.spec.iterations}  (figure: {png})")
            say(f"  A {best}" + _flags(ev_a))
            say(f"  B {cand}" + _flags(ev_b))
            if ev_c is not None and comp.c is not None:
                third = "  ".join(f"{n}={v:.6g}" for n, v in zip(s.spec.names, comp.c,
                                                                 strict=True))
                say(f"  C {third}" + _flags(ev_c))
            pref = _ask(PREF_PROMPT if ev_c is None else PICK_PROMPT,
                        prefs if ev_c is None else {**prefs, "c": "C"}, ask, say)
            if pref is None:
                say(f"stopped; {s.n_answered} answers saved in {s.path}")
                return False

            a_lab = None
            if comp.a_labels is None:
                d = default_labels(ev_a)
                a_lab = _ask(f"A: [o]k, [n]ot acceptable, [u]nstable? [{_labels_text(d)}] ",
                             LABEL_WORDS, ask, say, default=d)
            d = default_labels(ev_b)
            b_lab = _ask(f"B: [o]k, [n]ot acceptable, [u]nstable? [{_labels_text(d)}] ",
                         LABEL_WORDS, ask, say, default=d)
            c_lab = None
            if ev_c is not None:
                d = default_labels(ev_c)
                c_lab = _ask(f"C: [o]k, [n]ot acceptable, [u]nstable? [{_labels_text(d)}] ",
                             LABEL_WORDS, ask, say, default=d)
            loop.answer(pref, b_lab, a_lab, source="person", k=comp.k, c_labels=c_lab)
    except (KeyboardInterrupt, EOFError):
        say(f"\nstopped; {s.n_answered} answers saved in {s.path}; run the same command to "
            f"resume")
        return False
    best = s.best
    say("session complete: best " + "  ".join(
        f"{n}={v:.6g}" for n, v in zip(s.spec.names, best, strict=True)))
    return True
