"""``wheelslip tune`` and ``wheelslip tune-export``: the logic behind the two CLI commands."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from wheelslip.errors import TunerError
from wheelslip.tune.defaults import (
    DEFAULT_INTEGER,
    DEFAULT_LOWER,
    DEFAULT_SCENARIO,
    DEFAULT_UPPER,
    PARAMETERS,
)


def parse_bounds(items: Sequence[str] | None) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """``["P=1:1000", "N=10:2000"]`` -> (lower, upper) over all parameters (defaults for the
    ones not named); None when ``items`` is empty."""
    if not items:
        return None
    lo, hi = list(DEFAULT_LOWER), list(DEFAULT_UPPER)
    for item in items:
        name, sep, rng = item.partition("=")
        a, sep2, b = rng.partition(":")
        name = name.strip()
        if not sep or not sep2 or name not in PARAMETERS:
            raise TunerError(f"--bounds: expected NAME=LOWER:UPPER with NAME one of "
                             f"{', '.join(PARAMETERS)}, received {item!r}")
        try:
            va, vb = float(a), float(b)
        except ValueError:
            raise TunerError(f"--bounds {name}: expected two numbers, received {rng!r}") from None
        if not va < vb:
            raise TunerError(f"--bounds {name}: expected lower < upper, received {va:g} >= {vb:g}")
        i = PARAMETERS.index(name)
        lo[i], hi[i] = va, vb
    return tuple(lo), tuple(hi)


def _has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )


def tune(
    session: Path,
    *,
    web: bool = False,
    terminal: bool = False,
    oracle: str | None = None,
    iterations: int | None = None,
    seed: int | None = None,
    scenario: str | Sequence[str] | None = None,
    duration: float | None = None,
    n_initial: int | None = None,
    candidates: int | None = None,
    bounds: Sequence[str] | None = None,
    params: Sequence[str] | None = None,
    config: Path | None = None,
    robustness: str | Path | None = None,
    host: str = "127.0.0.1",
    port: int = 8765,
    workers: int = 2,
    png: Path | None = None,
    open_browser: bool = True,
    say: Callable[[str], None] = print,
    backend: str | None = None,
) -> dict[str, Any]:
    """Run or resume the tuning session in ``session`` with one interface.

    ``backend`` is the simulation backend of the runs (None: the compiled loop where it can
    run, :func:`wheelslip.sim.runner.simulate`); it is not stored in the session.
    ``scenario`` may name several manoeuvres (each comparison shows and judges all of them).
    ``params`` are ``--param PATH=LOWER:UPPER[:int][:log]`` items (default: the MPC's P, Q, N).
    ``candidates`` is 2 (best against one candidate) or 3 (best against two, two answers).
    ``robustness`` is ``standard`` (the default for a new session), ``none`` or a TOML file of
    perturbed runs (:mod:`wheelslip.tune.robustness`).
    Options left at None take the stored values when resuming (and the defaults for a new
    session); given ones must match the stored ones. Without ``web``/``terminal``/``oracle`` the
    interface the session was last used with is taken (``web`` for a new session).
    Returns a summary dict (for the oracle, with the comparison to the paper's values).
    """
    from wheelslip.tune.session import TuningSession

    modes = [m for m, on in (("web", web), ("terminal", terminal), ("oracle", oracle)) if on]
    if len(modes) > 1:
        raise TunerError(f"tune: expected one of --web, --terminal, --oracle NAME, received "
                         f"{' and '.join('--' + m for m in modes)}")
    if oracle is not None:
        from wheelslip.tune.oracle import get_oracle

        get_oracle(oracle)  # refuse an unknown name before touching the file
    given: dict[str, Any] = {}
    if params and bounds:
        raise TunerError("--bounds: expected either --param or --bounds (--bounds sets P, Q, N; "
                         "give their ranges with --param instead)")
    b = parse_bounds(bounds)
    if b is not None:
        given["lower"], given["upper"] = b
    scenarios = [scenario] if isinstance(scenario, str) else list(scenario or [])
    if len(set(scenarios)) != len(scenarios):
        raise TunerError(f"--scenario: expected distinct manoeuvres, received {scenarios}")
    if scenarios:
        from wheelslip.scenarios import get_scenario

        for name in scenarios:
            get_scenario(name)  # unknown name -> ScenarioError, before a file is created
        given["scenario"], given["extra_scenarios"] = scenarios[0], tuple(scenarios[1:])
    if params:
        from wheelslip.tune.params import check_with_config, parse_params

        ps = parse_params(params)
        check_with_config(ps, None if config is None else str(Path(config).resolve()),
                          scenarios=scenarios)
        given.update(names=ps.names, lower=ps.lower, upper=ps.upper, integer=ps.integer,
                     log=ps.log)
    for key, value in (("iterations", iterations), ("seed", seed), ("duration", duration),
                       ("n_initial", n_initial), ("candidates", candidates)):
        if value is not None:
            given[key] = value
    if config is not None:
        given["config_path"] = str(Path(config).resolve())
    from wheelslip.tune.robustness import STANDARD, check_runs, parse_robustness

    runs = parse_robustness(robustness)
    if runs is not None:
        given["robustness"] = runs
    with _stop_on_sigterm():  # (restored on leaving: tune may run inside a program)
        new = not (Path(session).exists() and Path(session).stat().st_size > 0)
        if new:
            given.setdefault("robustness", STANDARD)
            check_runs(given["robustness"], given.get("config_path"),
                       scenarios or [DEFAULT_SCENARIO], given.get("names", PARAMETERS),
                       given.get("lower", DEFAULT_LOWER), given.get("upper", DEFAULT_UPPER),
                       given.get("integer", DEFAULT_INTEGER))
            from wheelslip.tune.params import start_point

            given["start"], why = start_point(
                given.get("config_path"), given.get("names", PARAMETERS),
                given.get("lower", DEFAULT_LOWER), given.get("upper", DEFAULT_UPPER),
                given.get("integer", DEFAULT_INTEGER))
        samples = 1 + (given.get("candidates", 2) - 1) * given.get("iterations", 50)
        if new and "n_initial" not in given and samples < 13:
            given["n_initial"] = max(given.get("candidates", 2), min(13, samples // 2))
        mode = modes[0] if modes else None
        interface = None if mode is None else (f"oracle:{oracle}" if mode == "oracle" else mode)
        s = TuningSession.open(session, interface=interface, **given)
        try:
            if new:
                say(f"sample 0: {why}" if s.spec.start is not None
                    else f"sample 0: the initial design's first point ({why})")
            if interface is None:
                interface = s.meta.get("interface") or "web"
            if s.done and not interface.startswith("oracle:"):
                say(f"session {s.path} is complete ({s.spec.iterations} comparisons); best "
                    + _params(s.spec.names, s.best))
                return {"interface": interface, "complete": True, "best": _best(s)}
            if s.n_answered:
                say(f"resuming {s.path} at comparison {s.n_answered + 1} of {s.spec.iterations}")
            spec = replace(s.spec.eval_spec, backend=backend)
            if interface.startswith("oracle:"):
                return _run_oracle(s, spec, interface.split(":", 1)[1], say)
            if interface == "terminal":
                return _run_terminal(s, spec, workers, png or s.path.with_suffix(".png"),
                                     open_browser, say)
            return _run_web(s, spec, host, port, workers, open_browser, say)
        finally:
            s.close()


@contextmanager
def _stop_on_sigterm() -> Iterator[None]:
    """Within the block, SIGTERM is like Ctrl-C (workers are stopped, the file closed) in the
    main thread; the handler before it is restored on leaving."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _handler(signum, frame):  # noqa: ARG001 - signal handler signature
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _params(names, x) -> str:
    return "  ".join(f"{n}={v:.6g}" for n, v in zip(names, x, strict=True))


def _best(s) -> dict[str, float] | None:
    return None if s.best is None else dict(zip(s.spec.names, s.best.tolist(), strict=True))


def _run_oracle(s, spec, name: str, say) -> dict[str, Any]:
    from wheelslip.tune.oracle import compare_with_paper, format_comparison, get_oracle, run_oracle
    from wheelslip.tune.pool import Evaluator

    o = get_oracle(name)
    t0 = time.perf_counter()

    def progress(k: int, n: int) -> None:
        if k == n or k % 10 == 0:
            say(f"  oracle {name}: comparison {k} of {n} ({time.perf_counter() - t0:.0f} s)")

    with Evaluator(spec) as ev:
        run = run_oracle(s, o, ev, progress)
        result = compare_with_paper(s, o, ev)
    result["seconds"] = run["seconds"]
    say(format_comparison(result))
    return {"interface": f"oracle:{name}", "complete": s.done, **result}


def _run_terminal(s, spec, workers: int, png: Path, viewer: bool, say) -> dict[str, Any]:
    from wheelslip.tune.loop import TuningLoop
    from wheelslip.tune.pool import Evaluator
    from wheelslip.tune.terminal import run_terminal

    with Evaluator(spec, workers=workers) as ev:
        loop = TuningLoop(s, ev)
        try:
            complete = run_terminal(loop, png, say=say, viewer=viewer)
        finally:
            loop.close()
    return {"interface": "terminal", "complete": complete, "best": _best(s)}


def _run_web(s, spec, host: str, port: int, workers: int, open_browser: bool, say
             ) -> dict[str, Any]:
    from wheelslip.tune.loop import TuningLoop
    from wheelslip.tune.pool import Evaluator
    from wheelslip.tune.web.server import TuneServer

    with Evaluator(spec, workers=workers) as ev:
        loop = TuningLoop(s, ev)
        server = TuneServer(loop, host, port)
        say(f"tuning session {s.path}: open {server.url} (Ctrl-C stops; answers are saved)")
        if not server.loopback_only:
            say(f"warning: listening on {host}, reachable from other machines")
        if open_browser and _has_display():
            import webbrowser

            webbrowser.open(server.url)
        server.start()
        announced = False
        try:
            while True:
                time.sleep(0.5)
                if s.done and not announced:
                    announced = True
                    say(f"session complete: best {_params(s.spec.names, s.best)} (the page stays "
                        f"up until Ctrl-C)")
        except KeyboardInterrupt:
            say(f"\nstopped; {s.n_answered} answers saved in {s.path}")
        finally:
            server.stop()
            loop.close()
    return {"interface": "web", "complete": s.done, "best": _best(s)}


def export(session: Path, out: Path, say: Callable[[str], None] = print, *,
           verify: bool = True, force: bool = False, sweeps: Sequence[Path] | None = None,
           workers: int | None = None) -> dict[str, Path]:
    """Write answers.csv, session.json, the plots and best.toml of ``session`` into ``out``.

    With ``verify`` (the default) the best configuration first runs the verification sweep
    against the defaults (``sweeps``: sweep files instead of the built-in one), with a progress
    bar on a terminal; a refused configuration raises ExportRefused (best.toml not written)
    unless ``force``.
    """
    from wheelslip.errors import ExportRefused
    from wheelslip.sweep.progress import sweep_progress
    from wheelslip.tune.session_export import export_session
    from wheelslip.tune.verify import sweep_file_data

    data = [sweep_file_data(p) for p in sweeps] if sweeps else None
    try:
        paths = export_session(session, out, verify=verify, force=force, sweeps=data,
                               workers=workers, progress=sweep_progress)
    except ExportRefused as err:
        say(f"wrote {', '.join(str(p) for p in err.paths.values())}")
        raise
    if "toml" in paths:
        for line in _verdict_lines(paths["toml"]):
            say(line)
    say(f"wrote {', '.join(str(p) for p in paths.values())}")
    return paths


def _verdict_lines(toml: Path) -> list[str]:
    """The verdict comment lines of a written best.toml (between its title and its use)."""
    lines = toml.read_text().splitlines()
    return [ln[2:] for ln in lines[2:] if ln.startswith("# ") and not ln.startswith("# Use:")]
