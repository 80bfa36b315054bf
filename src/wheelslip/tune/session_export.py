"""A tuning session's records and files: history, table (CSV), JSON, the best as TOML, export."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from wheelslip.config import deep_merge, read_toml
from wheelslip.errors import SessionError
from wheelslip.tune.defaults import KEY_METRICS
from wheelslip.tune.evaluate import candidate_overrides
from wheelslip.tune.labels import PREFERENCE_TEXT
from wheelslip.tune.session import TuningSession
from wheelslip.tune.session_plots import plot_convergence, plot_landscape
from wheelslip.tune.store import jsonable

#: CSV column names that say their unit where the metric's key does not (fractions in files).
CSV_COLUMNS = {"slip_rms_error": "slip_rms_error_frac",
               "oscillation_index": "oscillation_index_frac",
               "esc_event_end_error_rms": "esc_event_end_error_rms_frac"}


def history(s: TuningSession) -> list[dict[str, Any]]:
    """One dict per row answered (a comparison; two per three-run question): k (the sample),
    question, A (the sample it was compared with) and B parameters, preference, labels, best."""
    rows = s.rows
    out = []
    best_after = 0
    for r in rows[1:]:
        k = r["sample"]
        a = rows[r["best"]]
        if r["pref"] == -1:
            best_after = k
        out.append({
            "k": k, "question": s.optimizer.question_of(k), "a_sample": r["best"], "b_sample": k,
            "a": dict(zip(s.spec.names, a["x"], strict=True)),
            "b": dict(zip(s.spec.names, r["x"], strict=True)),
            "answer": PREFERENCE_TEXT[r["pref"]],
            "b_feasible": bool(r["feasible"]), "b_satisfactory": bool(r["satisfactory"]),
            "best_sample_after": best_after, "source": r["source"],
            "created_utc": r["created_utc"],
        })
    return out


def table(s: TuningSession) -> list[dict[str, Any]]:
    """One flat dict per sample (for CSV): parameters, answer, labels, best, key metrics (SI
    units and fractions; the column name says which, e.g. ``slip_rms_error_frac``)."""
    rows = s.rows
    out = []
    best = None
    for r in rows:
        k = r["sample"]
        if k == 0 or r["pref"] == -1:
            best = k
        m = r["metrics"] or {}
        row = {"sample": k, "comparison": s.optimizer.question_of(k) if k else None}
        row.update(dict(zip(s.spec.names, r["x"], strict=True)))
        row.update({
            "compared_with": r["best"],
            "answer": None if r["pref"] is None else PREFERENCE_TEXT[r["pref"]],
            "feasible": bool(r["feasible"]), "satisfactory": bool(r["satisfactory"]),
            "best_after": best, "source": r["source"], "created_utc": r["created_utc"],
        })
        for key, *_ in KEY_METRICS:
            row[CSV_COLUMNS.get(key, key)] = m.get(key)
        row["score"] = m.get("score")
        out.append(row)
    return out


def export_csv(s: TuningSession, path: str | Path) -> Path:
    """Write :func:`table` as CSV; returns the path."""
    path = Path(path)
    rows = table(s)
    fields = list(rows[0]) if rows else ["sample", *s.spec.names]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if v is None else v for k, v in r.items()})
    return path


def to_dict(s: TuningSession) -> dict[str, Any]:
    """Meta, answers (with metrics) and the current best, JSON-ready."""
    rows = s.rows
    best = s.best
    return jsonable({
        "meta": s.meta,
        "answers": rows,
        "best": None if best is None else dict(zip(s.spec.names, best.tolist(),
                                                   strict=True)),
        "best_sample": s.optimizer.best_index,
        "comparisons_answered": s.n_answered,
        "iterations": s.spec.iterations,
    })


def export_json(s: TuningSession, path: str | Path) -> Path:
    """Write :func:`to_dict` as JSON; returns the path."""
    path = Path(path)
    path.write_text(json.dumps(to_dict(s), indent=2) + "\n")
    return path


def best_config_data(s: TuningSession) -> dict[str, Any] | None:
    """The configuration the best sample ran with, as TOML data: the session's ``--config``
    (a relative tire file made absolute) with the best tuned values; None before
    comparison 1."""
    best = s.best
    if best is None:
        return None
    data: dict[str, Any] = {}
    if s.spec.config_path:
        data = read_toml(s.spec.config_path)
        tire = data.get("tire")
        if isinstance(tire, dict) and tire.get("file") and not Path(tire["file"]).is_absolute():
            tire["file"] = str(Path(s.spec.config_path).resolve().parent / tire["file"])
    return deep_merge(data, candidate_overrides(tuple(best), s.spec.names,
                                                s.spec.integer))


def preferred_over(s: TuningSession, sample: int) -> list[int]:
    """The samples the stored answers rank above ``sample``: preferred to it, directly or
    through a chain of strict preferences (a person's or the oracle's)."""
    above: dict[int, set[int]] = {}
    for r in s.rows[1:]:
        k, other, pref = r["sample"], r["best"], r["pref"]
        if pref == -1:  # the sample preferred to the one it was compared with
            above.setdefault(other, set()).add(k)
        elif pref == 1:
            above.setdefault(k, set()).add(other)
    out: set[int] = set()
    todo = [sample]
    while todo:
        for j in above.get(todo.pop(), ()):
            if j not in out:
                out.add(j)
                todo.append(j)
    out.discard(sample)
    return sorted(out)


def export_best_toml(s: TuningSession, path: str | Path,
                     notes: list[str] | None = None) -> Path | None:
    """Write :func:`best_config_data` as a configuration file (for ``simulate --config``,
    ``export-c --config``), with ``notes`` as comment lines in its header (the verification's
    verdict); returns the path, or None before comparison 1."""
    import tomli_w

    data = best_config_data(s)
    if data is None:
        return None
    path = Path(path)
    head = (f"# wheelslip: the best {', '.join(s.spec.names)} of tuning session "
            f"{s.path.name} after "
            f"{s.n_answered} of {s.spec.iterations} comparisons\n"
            f"# ({_manoeuvres(s.spec)}, configuration "
            f"{s.spec.config_path or 'the package defaults'}).\n"
            + "".join(f"# {line}\n" for line in notes or ())
            + "# Use: wheelslip simulate / sweep / export-c --config best.toml\n\n")
    path.write_text(head + tomli_w.dumps(data))
    return path


def _manoeuvres(spec) -> str:
    """``scenario X`` or ``scenarios X, Y``: every manoeuvre the session judged."""
    names = (spec.scenario, *spec.extra_scenarios)
    return f"scenario{'s' if len(names) > 1 else ''} {', '.join(names)}"


def best_refusals(s: TuningSession) -> list[str]:
    """Why the session's best cannot be exported as it is (:func:`refusals`)."""
    i = s.optimizer.best_index
    return [] if i is None else refusals(s, i)


def refusals(s: TuningSession, i: int) -> list[str]:
    """Why sample ``i`` cannot be exported: labelled infeasible (unstable, or it lost the car
    in a run of the robustness set), or ranked below another sample by an answer (a point
    worse than one the person or oracle preferred to it)."""
    out = []
    what = f"sample {i}" + (" (the session's best)" if i == s.optimizer.best_index else "")
    row = s.rows[i]
    if not row["feasible"]:
        lost = [f"{r['run']} on {r['scenario']}" for r in
                (row["metrics"] or {}).get("robustness", [])
                if r.get("lost_control") or r.get("diverged")]
        out.append(f"{what} is labelled infeasible"
                   + (f" (it loses the car: {', '.join(lost)})" if lost else ""))
    above = preferred_over(s, i)
    if above:
        out.append(f"{what} is ranked below sample(s) "
                   f"{', '.join(map(str, above))} by the answers")
    return out


def export_files(s: TuningSession, out_dir: str | Path, *, verify: bool = False,
                 force: bool = False, sweeps: list[dict[str, Any]] | None = None,
                 workers: int | None = None, progress: Any = None) -> dict[str, Path]:
    """Write ``answers.csv``, ``session.json``, ``convergence.png``, ``landscape.png`` and
    (once a comparison is answered) ``best.toml`` into ``out_dir``.

    With ``verify`` the best configuration first runs the verification sweep against the
    defaults (:func:`wheelslip.tune.verify.verify`; ``sweeps``, ``workers``, ``progress`` go to
    it); its verdict goes into ``verification.json`` and best.toml's header. A best that is
    refused (:func:`best_refusals`, or the verdict) raises
    :class:`~wheelslip.errors.ExportRefused` and best.toml is not written, unless ``force``.
    The exported point is always the session's best: never one that an answer ranks below
    another sample.
    """
    from wheelslip.errors import ExportRefused

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": export_csv(s, out / "answers.csv"),
        "json": export_json(s, out / "session.json"),
        "png": out / "convergence.png",
        "landscape": out / "landscape.png",
    }
    plot_convergence(s, paths["png"])
    plot_landscape(s, paths["landscape"])
    data = best_config_data(s)
    if data is None:
        return paths
    refused = best_refusals(s)
    notes: list[str] = []
    if verify:
        import tomli_w

        from wheelslip.tune.verify import VERIFY_DIR
        from wheelslip.tune.verify import verify as run_verification

        vdir = out / VERIFY_DIR
        vdir.mkdir(parents=True, exist_ok=True)
        tuned = vdir / "tuned.toml"
        tuned.write_text(tomli_w.dumps(data))
        verdict = run_verification(tuned, s.spec.config_path, out, controller=s.spec.controller,
                                   sweeps=sweeps, workers=workers, progress=progress)
        refused += verdict.refused
        verdict.refused = refused
        paths["verification"] = out / "verification.json"
        paths["verification"].write_text(json.dumps(jsonable(verdict.to_dict()), indent=2)
                                         + "\n")
        notes = verdict.lines()
    elif refused:
        notes = ["not verified (tune-export --no-verify); REFUSED: " + "; ".join(refused)]
    else:
        notes = ["not verified (tune-export --no-verify)"]
    if refused and not force:
        raise ExportRefused(
            f"tune-export: best.toml not written: {'; '.join(refused)}"
            + (f" (verification.json in {out})" if verify else "")
            + "; --force writes it anyway", paths)
    if refused:
        notes.append("exported with --force despite the refusal above")
    toml = export_best_toml(s, out / "best.toml", notes)
    if toml is not None:
        paths["toml"] = toml
    return paths


def export_session(path: str | Path, out_dir: str | Path, **options: Any) -> dict[str, Path]:
    """Export an existing session file (CSV, JSON, convergence PNG, best.toml) without changing
    it; ``options`` as for :func:`export_files` (``verify``, ``force``, ...)."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        raise SessionError(f"session {path}: no such session file")
    with TuningSession.open(path) as s:
        return export_files(s, out_dir, **options)
