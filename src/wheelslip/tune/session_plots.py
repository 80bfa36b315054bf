"""Figures of a tuning session: convergence of the best, and the landscape of every sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wheelslip.tune.session import TuningSession


def convergence(s: TuningSession) -> dict[str, list]:
    """Per comparison (question) answered: best parameters after it, and the metrics of that
    best."""
    rows = s.rows
    out: dict[str, list] = {"k": [], **{n: [] for n in s.spec.names},
                            "slip_rms_error": [], "score": []}
    best = 0
    step = s.spec.candidates - 1
    for r in rows[1:]:
        if r["pref"] == -1:
            best = r["sample"]
        if (r["sample"] - 1) % step != step - 1:
            continue  # inside a three-run question: its best is known after its last answer
        b = rows[best]
        out["k"].append((r["sample"] - 1) // step + 1)
        for name, v in zip(s.spec.names, b["x"], strict=True):
            out[name].append(v)
        m = b["metrics"] or {}
        out["slip_rms_error"].append(m.get("slip_rms_error"))
        out["score"].append(m.get("score"))
    return out


def plot_convergence(s: TuningSession, path: str | Path | None = None):
    """Figure of the best parameters (and its metrics, when stored) against the comparison;
    saved as PNG when ``path`` is given. Returns the matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    c = convergence(s)
    has_score = any(v is not None for v in c["score"])
    fig = Figure(figsize=(8, 7.5 if has_score else 5.5), layout="constrained")
    axes = fig.subplots(3 if has_score else 2, 1, sharex=True)
    ax1, ax2 = axes[0], axes[1]
    for name, lo, hi in zip(s.spec.names, s.spec.lower, s.spec.upper, strict=True):
        v = np.asarray(c[name], dtype=float)
        ax1.plot(c["k"], (v - lo) / (hi - lo), marker=".", label=f"{name} ({lo:g}..{hi:g})")
    ax1.set_ylabel("best, scaled to bounds (-)")
    ax1.set_ylim(-0.05, 1.05)
    ax1.set_title(f"{s.path.name}: {s.n_answered} of {s.spec.iterations} comparisons")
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


def plot_landscape(s: TuningSession, path: str | Path | None = None):
    """Sensitivity figure: the oracle score (the slip RMS error when no score is stored, e.g.
    a person's session) of every evaluated sample against each tuned parameter, infeasible
    samples marked, the best ringed; saved as PNG when ``path`` is given. Returns the
    matplotlib Figure."""
    rows = s.rows
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    ms = [r["metrics"] or {} for r in rows]
    has_score = any(m.get("score") is not None for m in ms)
    key, label = ("score", "oracle score (-, lower is better)") if has_score else (
        "slip_rms_error", "slip RMS error (pp)")
    scale = 1.0 if has_score else 100.0
    y = np.array([np.nan if m.get(key) is None else scale * m[key] for m in ms])
    X = np.array([r["x"] for r in rows], dtype=float).reshape(len(rows), -1)
    feas = np.array([bool(r["feasible"]) for r in rows])
    n = len(s.spec.names)
    cols = min(n, 3)
    nrows = -(-n // cols)
    fig = Figure(figsize=(4.2 * cols, 3.4 * nrows + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, cols, sharey=True, squeeze=False)).ravel()
    ib = s.optimizer.best_index
    for j, (name, ax) in enumerate(zip(s.spec.names, axes, strict=False)):
        if X.size:
            order = np.arange(len(y))
            sc = ax.scatter(X[feas, j], y[feas], c=order[feas], cmap="viridis", s=18,
                            vmin=0, vmax=max(len(y) - 1, 1), label="feasible")
            ax.scatter(X[~feas, j], np.where(np.isfinite(y[~feas]), y[~feas], np.nanmax(
                y, initial=0.0)), marker="x", color="C3", s=22, label="infeasible")
            if ib is not None:
                ax.scatter([X[ib, j]], [y[ib]], s=90, facecolors="none", edgecolors="k",
                           label="best")
        if j in s.spec.log:
            ax.set_xscale("log")
        lo, hi = s.spec.lower[j], s.spec.upper[j]
        if j in s.spec.log:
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
    fig.suptitle(f"{s.path.name}: {label} of the {len(y)} samples against each tuned "
                 f"parameter", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
