"""The ``wheelslip`` command. Every command is a thin call into a public function.

Errors a user can cause (bad TOML, malformed .tir, unknown scenario, diverged run) print one line
``error: ...`` on stderr and exit with status 2; no traceback.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from typer._click import exceptions as click_exc  # typer >= 0.29 carries its own click
from typer._click.globals import get_current_context
from typer.core import TyperArgument, TyperGroup

from . import paths
from .errors import ConfigError, SimulationDiverged, WheelslipError


def _tidy_help(cmd: Any) -> None:
    """Upper-case argument placeholders (``SCENARIO``, not ``{scenario}``) in usage and help."""
    for param in getattr(cmd, "params", []):
        if isinstance(param, TyperArgument) and param.metavar is None:
            param.metavar = param.name.upper()
            usage = param.metavar if param.required else f"[{param.metavar}]"
            # click's per-parameter usage hook, replaced on the instance (not typed for it)
            param._usage_display_name = lambda usage=usage: usage  # type: ignore[method-assign,misc]
    for sub in getattr(cmd, "commands", {}).values():
        _tidy_help(sub)


_BOOL_WORDS = {"true", "false", "yes", "no", "on", "off", "1", "0"}


def _flag_hint(args: list[str], cmd: Any) -> str | None:
    """For ``--check true``: say that ``--check`` is a flag without a value."""
    flags = {o: p for p in getattr(cmd, "params", []) if getattr(p, "is_flag", False)
             for o in (*p.opts, *p.secondary_opts)}
    for flag, word in zip(args, args[1:], strict=False):
        if flag in flags and word.lower() in _BOOL_WORDS:
            p = flags[flag]
            off = f"or {p.secondary_opts[0]}" if p.secondary_opts else "or leave it out"
            return f"{flag} is a flag without a value: write {p.opts[0]} {off}, not {flag} {word}"
    return None


class OneLineErrors(TyperGroup):
    """The ``wheelslip`` group: a usage error (unknown option, bad number, missing argument) is
    one line ``error: wheelslip CMD: ...`` and exit 2, like every other error."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        _tidy_help(self)
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        # the program itself reads sys.argv; a test's runner passes the arguments
        _PROCESS["program"] = args is None
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click_exc.NoArgsIsHelpError as err:
            err.show()
            sys.exit(2)
        except click_exc.UsageError as err:
            where = err.ctx.command_path if err.ctx is not None else "wheelslip"
            argv = list(sys.argv[1:] if args is None else args)
            msg = _flag_hint(argv, err.ctx.command if err.ctx else None) or (
                err.format_message().rstrip(".")
            )
            typer.echo(f"error: {where}: {msg} (see {where} --help)", err=True)
            sys.exit(2)
        except click_exc.ClickException as err:
            typer.echo(f"error: {err.format_message()}", err=True)
            sys.exit(err.exit_code)
        except typer.Abort:
            typer.echo("interrupted", err=True)
            sys.exit(130)
        finally:
            _before_exit()
        sys.exit(rv if isinstance(rv, int) else 0)


#: ``program``: this process runs the ``wheelslip`` program (not a test calling the CLI).
_PROCESS = {"program": False}


def _before_exit() -> None:
    """The program's command has ended, and with it the process: every object it holds goes to
    the collector's permanent generation (``gc.freeze``), so that the interpreter's final
    collection does not traverse and free the whole heap, 0.3-0.5 s with numba loaded, for no
    one (files are closed by the code that wrote them). Not in a test's process, which lives
    on."""
    if _PROCESS["program"]:
        gc.freeze()


def _version(value: bool) -> None:
    if value:
        from .version import __version__

        typer.echo(f"wheelslip {__version__}")
        raise typer.Exit()


app = typer.Typer(
    name="wheelslip",
    help="Wheel-slip control for electric race cars: simulate, control, tune, export.",
    cls=OneLineErrors,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", "-V", callback=_version, is_eager=True,
                           help="print the version and exit")
    ] = False,
) -> None:
    """Wheel-slip control for electric race cars: simulate, control, tune, export."""

CONTROLLERS = ("mpc-esc", "mpc", "pid-smc", "pid", "none")
#: The paper's scheme as reproduce runs it beside ours (its figures' ``mpc-esc-paper``, ...):
#: :mod:`wheelslip.setup.stacks`' names, spelt out here so that the CLI starts without it.
PAPER_STACKS = ("mpc-esc-paper", "mpc-paper")
SIM_CONTROLLERS = CONTROLLERS + PAPER_STACKS  #: what simulate runs
EXPORTABLE = CONTROLLERS[:-1]  # export-c: every controller but the pass-through


def _one_line_warning(message, category, filename, lineno, line=None) -> str:  # noqa: ARG001
    """Warnings (e.g. defaulted tire coefficients) as one line, without source lines."""
    return f"warning: {message}\n"


def _fail(msg: str) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def _check_duration(duration: float) -> None:
    """``--duration`` within what a run can record (one line and exit 2 otherwise)."""
    from .rules import check_duration

    check_duration(duration, "--duration")


def user_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn WheelslipError (and a Ctrl-C) into one line and a non-zero exit."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        saved = warnings.formatwarning
        warnings.formatwarning = _one_line_warning
        try:
            return fn(*args, **kwargs)
        except SimulationDiverged as err:
            ctx = get_current_context(silent=True)
            config = ctx.params.get("config") if ctx is not None else None
            where = f"the configuration {config}" if config else "the configuration"
            _fail(f"simulation diverged: {err}; check {where} for implausible values (mass, "
                  "inertias, torque limits, tire scaling, controller weights)")
        except WheelslipError as err:
            _fail(str(err))
        except OSError as err:  # a path that went bad while the command ran
            ctx = get_current_context(silent=True)
            named = {}
            if ctx is not None:
                for p in ctx.command.params:
                    label = p.name.upper() if isinstance(p, TyperArgument) else p.opts[0]
                    named[label] = ctx.params.get(p.name)
            _fail(paths.os_error_line(err, named))
        except KeyboardInterrupt as err:
            signum = getattr(err, "signum", None)  # sweep.execute.Terminated: SIGTERM, SIGHUP
            if signum is None:
                typer.echo("interrupted", err=True)
                raise typer.Exit(130) from None
            import signal

            typer.echo(f"terminated by {signal.Signals(signum).name}", err=True)
            raise typer.Exit(128 + signum) from None
        finally:
            warnings.formatwarning = saved

    return wrapper


def paused_collector(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Run the command with Python's cyclic garbage collector paused (its state restored after).

    For the commands a person waits for, one run or one report: what they allocate is mostly
    what lives until they end (modules, classes, numba's type registries, the records) and
    holds few reference cycles, yet the collector traversed that growing heap again and again,
    an eighth of the command's time (0.15-0.3 s). A figure's worker inherits the pause."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        was = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            _before_exit()  # (the program: else the first collection took all that was made)
            if was:
                gc.enable()

    return wrapper


def _config_file(config: Path | None, arg: str = "--config") -> Path | None:
    """``config`` checked to be a readable file (None: the defaults)."""
    return None if config is None else paths.input_file(config, arg, "a TOML configuration file")


#: ``--backend`` of the commands that simulate (:mod:`wheelslip.sim.backends`).
BackendOption = Annotated[
    str | None,
    typer.Option("--backend", help="simulation loop: compiled or python (default: compiled "
                 "where the controller allows; the numbers are the same)"),
]


def _check_backend(backend: str | None) -> None:
    """ConfigError (one line) for a ``--backend`` that is not a backend's name."""
    if backend is not None:
        from .sim.backends import BACKEND_NAMES

        if backend not in BACKEND_NAMES:
            raise ConfigError(f"--backend: expected one of {', '.join(BACKEND_NAMES)}, got "
                              f"{backend!r}")


def _check_seed(seed: int | None, arg: str = "--seed") -> None:
    if seed is not None and seed < 0:
        _fail(f"{arg}: expected an integer >= 0, got {seed}")


def _progress(label: str):
    """A rich progress bar on stderr when it is a terminal; a no-op callback otherwise."""
    from contextlib import nullcontext

    if not sys.stderr.isatty():
        return nullcontext(None)
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    class _Bar:
        def __enter__(self):
            self.p = Progress(
                TextColumn(label), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                TimeRemainingColumn(), transient=True,
            )
            self.p.__enter__()
            self.task = self.p.add_task(label, total=1.0)
            return lambda frac: self.p.update(self.task, completed=frac)

        def __exit__(self, *exc):
            return self.p.__exit__(*exc)

    return _Bar()


@app.command()
@user_errors
def scenarios() -> None:
    """List the manoeuvres: the built-in ones and the TOML files in WHEELSLIP_SCENARIOS
    (directories or files, ':'-separated); `simulate FILE.toml` runs a file directly."""
    from .scenarios import list_scenarios

    items = list_scenarios()
    width = max(len(s.name) for s in items)
    for s in items:
        where = f"  [{s.paper}]" if s.paper.startswith("file ") else ""
        typer.echo(f"{s.name:<{width}}  {s.duration:6.1f} s  {s.description}{where}")


@app.command("check-config")
@user_errors
def check_config(
    config: Annotated[Path | None, typer.Argument(help="TOML configuration (default: the "
                                                    "package's car)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON")] = False,
) -> None:
    """Validate CONFIG and print what the controller takes from the car: the prediction model
    and limits, and every default derived from the car and its tire, with the reason (a value
    the file sets is kept, and marked so)."""
    from .setup import controller_config_for
    from .setup.config import load_config
    from .vehicle.params import top_speed

    cfg = load_config(_config_file(config, "CONFIG"))
    if cfg.vehicle.drivetrain.layout != "rear-axle-lsd":
        from .setup.derive import cornering_model, understeer_gradient
        from .setup.resolve import motor_setups, tire_for

        tire = tire_for(cfg)
        whole = {"stability.understeer_gradient": understeer_gradient(cfg, tire)[1]
                 + ", the whole car"}
        reports = {m.view.name: _controller_report(
            cfg.model_copy(update={"vehicle": m.view.vehicle}), m.controller, tire, whole,
            [] if m.view.front else cornering_model(m.view.vehicle, tire))
            for m in motor_setups(cfg, tire, None)}
    else:
        reports = {"": _controller_report(cfg, controller_config_for(cfg), None)}
    for car, _ in reports.values():
        car["top speed (m/s)"] = top_speed(cfg.vehicle)
    if as_json:
        out = {"car": reports[""][0], "derived": reports[""][1]} if "" in reports else {
            "motors": {k: {"car": c, "derived": r} for k, (c, r) in reports.items()}}
        typer.echo(json.dumps(out, indent=1))
        return
    typer.echo(f"{config or 'package defaults'}: valid ({cfg.vehicle.name})")
    for name, (car, rows) in reports.items():
        if name:
            typer.echo(f"motor {name} ({cfg.vehicle.drivetrain.layout}; its controller is made "
                       "for the one-motor car its drive is, wheelslip.setup.motors):")
        typer.echo("from the car:")
        for k, v in car.items():
            typer.echo(f"  {k:40s} {v:.6g}")
        typer.echo("derived from the car and its tire:")
        for r in rows:
            typer.echo(f"  {r['field']:40s} {_shown(r['value'])}  ({r['why']})")


def _controller_report(cfg, ccfg, tire, why: dict[str, str] | None = None,
                       extra: list | None = None) -> tuple[dict[str, float], list[dict]]:
    """check-config's figures of one controller: what it takes from the car, and each derived
    default with the reason (or "set in the configuration"; ``why``: reasons by path that
    replace the derivation's; ``extra``: what a multi-motor car's stack derives beyond a
    one-motor car's)."""
    from .control.mpc import weight_scale
    from .control.supervisor import road_prior_torque
    from .setup.derive import derived_controller_values

    user = cfg.controller.model_dump(exclude_unset=True)
    rows = []
    for d in [*derived_controller_values(cfg, tire), *(extra or [])]:
        section, key = d.path.split(".")
        own = key in (user.get(section) or {})
        used = getattr(getattr(ccfg, section), key)
        reason = "set in the configuration" if own else (why or {}).get(d.path, d.why)
        rows.append({"field": f"controller.{d.path}", "value": used, "derived": d.value,
                     "why": reason})
    m = ccfg.model
    car = {"controller.model.gear_ratio": m.gear_ratio,
           "controller.model.wheel_inertia": m.wheel_inertia,
           "controller.model.wheel_radius": m.wheel_radius, "controller.model.mass": m.mass,
           "controller.limits.torque_max": ccfg.limits.torque_max,
           "controller.limits.torque_min": ccfg.limits.torque_min,
           "controller.limits.rate_max": ccfg.limits.rate_max,
           "controller.limits.power_max": ccfg.limits.power_max,
           "mpc weight scale (P, Q times)": weight_scale(m, ccfg.mpc),
           "start torque before the road is known": road_prior_torque(
               m, ccfg.limits, ccfg.supervisor)}
    return car, rows


def _shown(value) -> str:
    """A configuration value as TOML writes it (true, "all") or a number to 6 digits."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return f'"{value}"' if isinstance(value, str) else f"{value:.6g}"


def _controller_option(controller: str, allowed: tuple[str, ...], fmu_map: Path | None,
                       map_option: str = "--map") -> str:
    """``--controller``: one of ``allowed`` or ``fmu:PATH.fmu`` (with ``fmu_map`` added), the
    FMU and its map checked to be files."""
    from .fmi.spec import is_fmu, parse, with_map

    if fmu_map is not None:
        paths.input_file(fmu_map, map_option, "an FMU channel map (MAP.toml)")
    if not is_fmu(controller):
        if controller not in allowed:
            _fail(f"--controller: expected one of {', '.join(allowed)} or fmu:PATH.fmu, got "
                  f"{controller!r}")
        if fmu_map is not None:
            _fail(f"{map_option}: expected with an fmu: controller only, got --controller "
                  f"{controller}")
        return controller
    spec = parse(with_map(controller, fmu_map))
    paths.input_file(spec.path, "--controller", "an FMU file (.fmu)")
    if spec.map is not None:
        paths.input_file(spec.map, map_option, "an FMU channel map (MAP.toml)")
    return spec.name


@app.command()
@user_errors
@paused_collector
def simulate(
    scenario: Annotated[
        str, typer.Argument(help="scenario name (see `wheelslip scenarios`) or a manoeuvre .toml")
    ],
    out: Annotated[Path, typer.Option("--out", help="output directory")] = Path("out"),
    config: Annotated[Path | None, typer.Option("--config", help="TOML configuration")] = None,
    controller: Annotated[
        str, typer.Option("--controller",
                          help=f"one of: {', '.join(SIM_CONTROLLERS)}, or fmu:PATH.fmu")
    ] = "none",
    seed: Annotated[int | None, typer.Option(help="sensor-noise seed")] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    plots: Annotated[bool, typer.Option(help="write PNG plots")] = True,
    fmu_map: Annotated[
        Path | None, typer.Option("--map", help="MAP.toml: an fmu: controller's channel map")
    ] = None,
    backend: BackendOption = None,
) -> None:
    """Simulate SCENARIO; write result.csv, metrics.json and PNG plots into OUT."""
    from .canvas import Painter

    # the figures' process, forked first: it imports matplotlib while this one simulates
    with Painter() if plots else contextlib.nullcontext() as painter:
        _simulate(scenario, out, config, controller, seed, duration, plots, fmu_map, backend,
                  painter)


def _simulate(scenario: str, out: Path, config: Path | None, controller: str, seed: int | None,
              duration: float | None, plots: bool, fmu_map: Path | None, backend: str | None,
              painter: Any) -> None:
    """:func:`simulate`, given the painter of its figures (None without plots)."""
    from .save import save_run
    from .setup.config import load_config
    from .setup.stacks import stack_for
    from .sim.metrics import summary_line
    from .sim.runner import simulate as run

    controller = _controller_option(controller, SIM_CONTROLLERS, fmu_map)
    _check_backend(backend)
    if duration is not None:
        _check_duration(duration)
    _check_seed(seed)
    if scenario.endswith(".toml"):
        paths.input_file(Path(scenario), "SCENARIO", "a manoeuvre TOML file")
    cfg = load_config(_config_file(config))
    paths.output_dir(out)
    with _progress(f"{scenario} ({controller})") as cb:
        res = run(scenario, controller=controller, config=cfg, seed=seed, duration=duration,
                  progress=cb, backend=backend)
    # metrics on the configuration the stack ran on (a paper stack's: the paper's scheme)
    metrics = save_run(res, stack_for(controller, cfg)[1], out, plots=plots, painter=painter)
    typer.echo(summary_line(res, metrics) + f" -> {out}/")


@app.command()
@user_errors
def reproduce(
    out: Annotated[Path, typer.Option("--out", help="output directory")] = Path("results"),
    config: Annotated[Path | None, typer.Option("--config", help="TOML configuration")] = None,
    tuning: Annotated[
        bool,
        typer.Option(help="also run the 50-comparison C-GLISp tunings of the MPC and of the "
                     "PID baseline (~30 s)"),
    ] = True,
    backend: BackendOption = None,
) -> None:
    """The paper's results for MPC+ESC and PID+SMC: figures, summary.json and summary.md in OUT."""
    import time

    from .reproduce import reproduce as run
    from .setup.config import load_config

    t0 = time.perf_counter()
    _check_backend(backend)
    cfg = load_config(_config_file(config))
    paths.output_dir(out)
    summary = run(
        out, cfg, progress=lambda msg: typer.echo(f"running {msg}", err=True),
        tuning=tuning, config_path=config, backend=backend,
    )
    for row in summary["rows"]:
        paper = "" if row["paper"] is None else f"paper {row['paper']}, "
        typer.echo(f"{row['metric']}: {paper}ours {row['ours']}")
    dt = time.perf_counter() - t0
    typer.echo(f"wrote {out}/summary.md, summary.json and figures in {dt:.1f} s")


@app.command()
@user_errors
def bench(
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    commands: Annotated[bool, typer.Option(
        "--commands", help="also the whole-process wall time of the commands a person waits "
        "for (import, simulate, tire report, reproduce; median of 5, 3 for reproduce; about "
        "2 minutes)")] = False,
) -> None:
    """Measure the speed figures of this machine (one core, after JIT warm-up)."""
    from .bench import command_wall_s, run_all

    figures = run_all()
    if commands:
        figures.update(command_wall_s())
    if as_json:
        typer.echo(json.dumps(figures, indent=2))
    else:
        for k, v in figures.items():  # a flag or a figure not measured (None) as it is
            typer.echo(f"{k:32s} {v:,}" if type(v) in (int, float) else f"{k:32s} {v}")


@app.command()
@user_errors
def sweep(
    sweep_file: Annotated[Path, typer.Argument(help="sweep TOML file (see docs/sweeps.md)")],
    out: Annotated[Path, typer.Option("--out", help="output directory")] = Path("sweep-out"),
    workers: Annotated[
        int | None, typer.Option(help="worker processes (default: all cores)")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, or 'local' for a LocalCluster")
    ] = None,
    retry_failed: Annotated[bool, typer.Option(help="run failed runs again")] = False,
    rerun: Annotated[
        str | None, typer.Option(help="re-simulate one run (its key) into OUT/rerun/KEY")
    ] = None,
    backend: BackendOption = None,
) -> None:
    """Run SWEEP_FILE (runs stored in OUT/runs.sqlite; a re-run resumes) and write OUT/report.md."""
    from .sweep import load_sweep, run_sweep, write_report
    from .sweep.execute import rerun as rerun_one
    from .sweep.execute import stop_on_signals
    from .sweep.progress import sweep_progress

    _check_backend(backend)
    spec = load_sweep(paths.input_file(sweep_file, "SWEEP_FILE", "a sweep TOML file"))
    paths.output_dir(out)
    if rerun is not None:
        d, line = rerun_one(spec, out, rerun)
        typer.echo(f"{line} -> {d}/")
        return
    with stop_on_signals(), sweep_progress(spec.name) as cb:
        stats = run_sweep(spec, out, workers=workers, scheduler=scheduler, progress=cb,
                          retry_failed=retry_failed, backend=backend)
    report = write_report(spec, out)
    typer.echo(f"{stats.total} runs: {stats.skipped} already stored, {stats.executed} run "
               f"({stats.failed} failed) in {stats.elapsed_s:.1f} s -> {report}")


#: The options export-c and export-fmu share (the configuration resolved by _export_config).
ConfigOption = Annotated[Path | None, typer.Option("--config", help="TOML configuration")]
ExportControllerOption = Annotated[
    str | None, typer.Option("--controller", help="one of: mpc-esc, mpc, pid-smc, pid "
                             "(default: the --session's controller, else mpc-esc)")]
SessionOption = Annotated[
    Path | None,
    typer.Option("--session", help="tuning session: its best P, Q, N on its configuration")]


def _export_config(config: Path | None, session: Path | None, controller: str | None):
    """(configuration, controller) of ``export-c`` and ``export-fmu``: ``--config`` or the best
    of a tuning ``--session`` (whose controller is the default)."""
    from .setup.config import load_config

    if controller is not None and controller not in EXPORTABLE:
        _fail(f"--controller: expected one of {', '.join(EXPORTABLE)}, got {controller!r}")
    if session is not None and config is not None:
        _fail("--session: expected either --session or --config, not both (a session brings "
              "its configuration)")
    if session is None:
        return load_config(_config_file(config)), controller or "mpc-esc"
    from .tune.session import open_session
    from .tune.session_export import best_config_data

    paths.input_file(session, "--session", "a tuning session file")
    with open_session(session) as s:
        data = best_config_data(s)
        tuned = s.meta.get("controller")
    if controller is None and tuned in EXPORTABLE:
        controller = tuned  # the controller the session tuned (e.g. a pid-smc baseline)
    if data is None:
        _fail(f"--session: expected a session with at least one answered comparison, "
              f"{session} has none")
    cfg = load_config(None, overrides=data)
    typer.echo("warning: --session takes the session's best as it is, without tune-export's "
               "verification sweep against the defaults (tune-export writes a verified "
               "best.toml for --config)", err=True)
    return cfg, controller or "mpc-esc"


@app.command("export-c")
@user_errors
def export_c(
    out: Annotated[Path, typer.Option("--out", help="output directory (created)")],
    config: ConfigOption = None,
    controller: ExportControllerOption = None,
    check: Annotated[
        bool, typer.Option("--check", help="also compile and run the smoke tests (double, float)")
    ] = False,
    session: SessionOption = None,
    gain_set: Annotated[
        list[Path] | None,
        typer.Option("--gain-set", help="TOML (e.g. another best.toml) whose MPC gains are "
                     "compiled in as run-time selectable set 1, 2, ... (repeatable)"),
    ] = None,
    dbc: Annotated[
        bool, typer.Option("--dbc", help="also write the ECU's CAN database (wheelslip_ecu.dbc) "
                           "and its C pack/unpack sources (cantools)")
    ] = False,
) -> None:
    """Write the C99 library of the configured controller (sources, Makefile, manifest) to OUT;
    the configuration is --config (e.g. tune-export's best.toml) or a tuning --session."""
    from .codegen import export_c as run
    from .setup.config import load_config

    cfg, controller = _export_config(config, session, controller)
    extra = []
    for f in gain_set or []:
        paths.input_file(f, "--gain-set", "a TOML configuration file")
        extra.append((load_config(f), str(f)))
    paths.output_dir(out)
    d = run(cfg, out, controller=controller, check=check, config_file=config or session,
            gain_sets=extra)
    checked = " (smoke tests passed)" if check else ""
    if dbc:
        from .codegen.dbc import write_c_packers, write_dbc

        manifest = json.loads((d / "manifest.json").read_text())
        motors = tuple(m["name"] for m in manifest.get("motors", ()))  # a frame pair per motor
        write_dbc(d, motors=motors)
        write_c_packers(d, motors=motors)
        checked += ", wheelslip_ecu.dbc and its C packers"
    typer.echo(f"wrote {controller} C library to {d}/{checked}")


@app.command("export-fmu")
@user_errors
def export_fmu(
    out: Annotated[Path, typer.Option("--out", help="the FMU file to write (X.fmu)")],
    config: ConfigOption = None,
    controller: ExportControllerOption = None,
    session: SessionOption = None,
    check: Annotated[
        bool, typer.Option("--validate/--no-validate",
                           help="check the FMU with FMPy's validation after writing it")
    ] = True,
) -> None:
    """Write the configured controller as an FMI 2.0 co-simulation FMU (the generated C inside,
    its sources and this platform's binary) for Simulink, CarMaker, Dymola, OpenModelica
    (docs/fmi.md)."""
    from .codegen import find_compiler
    from .fmi.export import export_fmu as run

    cfg, controller = _export_config(config, session, controller)
    if not out.name.endswith(".fmu"):
        _fail(f"--out: expected a file name ending in .fmu, got {out}")
    paths.output_file(out, "--out")
    if find_compiler() is None:
        _fail("export-fmu: expected a C compiler (cc, gcc or clang on PATH, or $CC) for the "
              "FMU's binary")
    fmu = run(cfg, out, controller=controller, config_file=config or session)
    checked = ""
    if check:
        from .fmi.validate import validate

        problems = validate(fmu)
        if problems:
            _fail(f"export-fmu: {fmu} fails FMPy's validation: {problems[0]}")
        checked = " (FMPy's validation passed)"
    typer.echo(f"wrote {controller} FMU (FMI 2.0 co-simulation) to {fmu}{checked}")


@app.command()
@user_errors
def replay(
    log: Annotated[Path, typer.Argument(help="log: .csv, .mf4, or a CAN log (.log, .asc, .blf)")],
    controller: Annotated[
        str, typer.Option("--controller", help=f"one of: {', '.join(CONTROLLERS)}, or "
                          "fmu:PATH.fmu")
    ],
    out: Annotated[Path, typer.Option("--out", help="output directory")],
    config: Annotated[Path | None, typer.Option("--config", help="TOML configuration")] = None,
    channel_map: Annotated[
        Path | None, typer.Option("--map", help="MAP.toml: a foreign log's channels and units")
    ] = None,
    dbc: Annotated[Path | None, typer.Option("--dbc", help="DBC decoding a CAN log")] = None,
    scenario: Annotated[
        str | None, typer.Option("--scenario", help="apply this scenario's controller settings")
    ] = None,
    fmu_map: Annotated[
        Path | None, typer.Option("--fmu-map", help="MAP.toml: an fmu: controller's channel map")
    ] = None,
) -> None:
    """Replay LOG through the controller: OUT/replay.csv (what it would have commanded, its
    estimates) and OUT/replay.png; see docs/replay.md."""
    import numpy as np

    from .replay import load_map, write_outputs
    from .replay import replay as run
    from .setup.config import load_config

    controller = _controller_option(controller, CONTROLLERS, fmu_map, "--fmu-map")
    paths.input_file(log, "LOG", "a log file (.csv, .mf4, .log, .asc, .blf)")
    cmap = None if channel_map is None else load_map(
        paths.input_file(channel_map, "--map", "a MAP.toml file"))
    if dbc is not None:
        paths.input_file(dbc, "--dbc", "a DBC file")
    if scenario is not None and not scenario.endswith(".toml"):
        from .scenarios import get_scenario

        get_scenario(scenario)
    cfg = load_config(_config_file(config))
    paths.output_dir(out)
    rep = run(log, controller, cfg, cmap=cmap, dbc=dbc, scenario=scenario)
    csv, png = write_outputs(rep, out, f"{log.name} replayed through {controller}")
    c = rep.columns
    active = float(np.mean(c["ctrl_active"] > 0.5)) if c["t"].size else 0.0
    typer.echo(f"replayed {c['t'].size} periods ({c['t'][-1] - c['t'][0]:.3f} s) through "
               f"{controller}, active {100 * active:.1f} % of the time -> {csv}, {png}")


@app.command()
@user_errors
def sil(
    scenario: Annotated[str, typer.Argument(help="scenario name (see `wheelslip scenarios`)")],
    out: Annotated[Path, typer.Option("--out", help="output directory")],
    controller: Annotated[
        str, typer.Option("--controller", help=f"one of: {', '.join(EXPORTABLE)}, or "
                          "fmu:PATH.fmu")
    ] = "mpc-esc",
    config: Annotated[Path | None, typer.Option("--config", help="TOML configuration")] = None,
    bus: Annotated[
        str, typer.Option("--bus", help="virtual (loopback TCP bridge) or socketcan:CHANNEL")
    ] = "virtual",
    frame_loss: Annotated[
        float, typer.Option("--frame-loss", help="probability that a data frame is lost (0..1)")
    ] = 0.0,
    bus_delay: Annotated[
        float, typer.Option("--bus-delay", help="bus latency (s), both directions")
    ] = 0.0,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    seed: Annotated[int | None, typer.Option(help="sensor-noise and frame-loss seed")] = None,
    compare: Annotated[
        bool, typer.Option(help="also run `simulate` and print the differences")
    ] = True,
    fmu_map: Annotated[
        Path | None, typer.Option("--map", help="MAP.toml: an fmu: controller's channel map")
    ] = None,
) -> None:
    """Software in the loop: the exported C controller in its own process against the simulator,
    over a CAN bus; OUT gets result.csv, metrics.json, the .dbc (docs/sil.md)."""
    from .codegen import find_compiler
    from .setup.config import load_config
    from .sil.run import run_sil, write_sil_outputs

    controller = _controller_option(controller, EXPORTABLE, fmu_map)
    if bus != "virtual" and not (bus.startswith("socketcan:") and len(bus) > 10):
        _fail(f"--bus: expected virtual or socketcan:CHANNEL, got {bus!r}")
    if not 0.0 <= frame_loss < 1.0:
        _fail(f"--frame-loss: expected a probability in [0, 1), got {frame_loss}")
    if not 0.0 <= bus_delay <= 1.0:
        _fail(f"--bus-delay: expected a latency in seconds in [0, 1], got {bus_delay}")
    if duration is not None:
        _check_duration(duration)
    _check_seed(seed)
    fmu = controller.startswith("fmu:")
    if not fmu and find_compiler() is None:
        _fail("sil: expected a C compiler (cc, gcc or clang on PATH, or $CC) to build the ECU")
    from .scenarios import get_scenario

    get_scenario(scenario)
    cfg = load_config(_config_file(config))
    paths.output_dir(out)
    res, stats, wall = run_sil(scenario, controller, cfg, out, bus=bus, frame_loss=frame_loss,
                               bus_delay=bus_delay, seed=seed, duration=duration)
    m = write_sil_outputs(res, cfg, stats, wall, out)
    kind = "FMU" if fmu else "C"
    line = (f"sil {scenario} [{controller}, {kind} over {bus}]: {res.t.size} periods in "
            f"{wall:.2f} s "
            f"({stats['frames_sent'] / wall:.0f} frames/s), {stats['frames_lost']} frames lost, "
            f"inverter fallback {stats['inverter_fallback_periods']} periods")
    if m.get("lost_control"):
        line = f"LOST CONTROL: {line}"
    if compare and "slip_rms_error" in m:
        from .sim.metrics import compute_metrics
        from .sim.runner import simulate as run

        in_loop = cfg.faults.model_copy(update={"events": list(cfg.faults.in_loop)})
        ref = compute_metrics(run(scenario, controller=controller, config=cfg, seed=seed,
                                  duration=duration, faults=in_loop), cfg)
        d_rms = 100 * (m["slip_rms_error"] - ref.get("slip_rms_error", float("nan")))
        d_os = m.get("overshoot_onset_pp", float("nan")) - ref.get("overshoot_onset_pp",
                                                                   float("nan"))
        line += f"; vs simulate: slip RMS error {d_rms:+.4f} pp, onset overshoot {d_os:+.4f} pp"
    typer.echo(f"{line} -> {out}/")


@app.command()
@user_errors
def tune(
    session: Annotated[
        Path, typer.Option("--session", help="session file (SQLite; resumed if it exists)")
    ],
    web: Annotated[bool, typer.Option("--web", help="compare in the browser")] = False,
    terminal: Annotated[
        bool, typer.Option("--terminal", help="compare at the prompt (PNG figure)")
    ] = False,
    oracle: Annotated[
        str | None, typer.Option("--oracle", help="virtual engineer: engineer or tracker")
    ] = None,
    iterations: Annotated[int | None, typer.Option(help="comparisons (default 50)")] = None,
    seed: Annotated[int | None, typer.Option(help="optimiser and noise seed (default 0)")] = None,
    scenario: Annotated[
        list[str] | None,
        typer.Option(help="manoeuvre, repeatable: each comparison shows all (default "
                     "paper-tuning-manoeuvre)"),
    ] = None,
    duration: Annotated[float | None, typer.Option(help="shorten the manoeuvre (s)")] = None,
    n_initial: Annotated[int | None, typer.Option(help="initial design size (default 13)")] = None,
    candidates: Annotated[
        int | None, typer.Option(help="runs per question: 2 (best vs candidate, default) or 3 "
                                 "(best vs two candidates, two answers)")
    ] = None,
    bounds: Annotated[
        list[str] | None, typer.Option("--bounds", help="NAME=LOWER:UPPER, repeatable (P, Q, N)")
    ] = None,
    param: Annotated[
        list[str] | None,
        typer.Option("--param", help="PATH=LOWER:UPPER[:int][:log], repeatable: the tuned "
                     "configuration fields (default controller.mpc.P, Q, N)"),
    ] = None,
    config: Annotated[Path | None, typer.Option(
        "--config", help="TOML configuration; a new session's first sample is its values")] = None,
    robustness: Annotated[
        str | None,
        typer.Option("--robustness", help="perturbed runs every candidate must survive (one "
                     "that loses the car is infeasible): standard (default for a new session), "
                     "none, or a TOML file of [run.NAME] tables"),
    ] = None,
    host: Annotated[
        str, typer.Option(help="address for --web (not loopback: reachable by others)")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="port for --web (0: any free port)")] = 8765,
    workers: Annotated[int, typer.Option(help="simulation worker processes")] = 2,
    open_viewer: Annotated[
        bool, typer.Option("--open/--no-open", help="open the browser / image viewer")
    ] = True,
    backend: BackendOption = None,
) -> None:
    """Tune configuration fields (default the MPC's P, Q, N) with C-GLISp: a person compares
    runs (--web, --terminal) or a virtual engineer does (--oracle NAME). Every answer is saved
    in SESSION at once; the same command resumes it."""
    from .tune.app import tune as run

    _check_seed(seed)
    _check_backend(backend)
    paths.output_file(session, "--session")
    _config_file(config)
    run(
        session, web=web, terminal=terminal, oracle=oracle, iterations=iterations, seed=seed,
        scenario=scenario, duration=duration, n_initial=n_initial, bounds=bounds, params=param,
        config=config, candidates=candidates, robustness=robustness, host=host, port=port,
        workers=workers, open_browser=open_viewer, say=typer.echo, backend=backend,
    )


@app.command("tune-export")
@user_errors
def tune_export(
    session: Annotated[Path, typer.Argument(help="session file")],
    out: Annotated[Path, typer.Option("--out", help="output directory")] = Path("tune-export"),
    verify: Annotated[
        bool, typer.Option("--verify/--no-verify", help="run the verification sweep of the best "
                           "configuration against the defaults first (verdict in best.toml's "
                           "header)")
    ] = True,
    force: Annotated[
        bool, typer.Option("--force", help="write best.toml even when the verification refuses "
                           "it (it loses a car or is worse than the defaults)")
    ] = False,
    verify_sweep: Annotated[
        list[Path] | None,
        typer.Option("--verify-sweep", help="sweep file to verify with instead of the built-in "
                     "sweep (its config and controllers replaced), repeatable"),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="verification worker processes (default: all cores)")
    ] = None,
) -> None:
    """Write SESSION's answers.csv, session.json, convergence.png, landscape.png and best.toml
    (the best tuned values on the session's configuration, for export-c --config) into OUT.
    The best configuration first runs a verification sweep against the defaults; one that loses
    a car or is worse than the defaults is refused (exit 2) unless --force."""
    from .tune.app import export

    paths.input_file(session, "SESSION", "a tuning session file")
    paths.output_dir(out)
    for f in verify_sweep or []:
        paths.input_file(f, "--verify-sweep", "a sweep TOML file")
    if verify_sweep and not verify:
        _fail("--verify-sweep: expected --verify (the default), received --no-verify")
    if workers is not None and workers < 1:
        _fail(f"--workers: expected a positive number of processes, received {workers}")
    export(session, out, say=typer.echo, verify=verify, force=force, sweeps=verify_sweep,
           workers=workers)


@app.command("tune-benchmark")
@user_errors
def tune_benchmark(
    problem: Annotated[
        list[str] | None,
        typer.Option("--problem", help="mishra_bird, camel_six_humps (default: both)"),
    ] = None,
    seeds: Annotated[int, typer.Option(help="number of seeds (0, 1, ...)", min=1)] = 10,
    evals: Annotated[int, typer.Option(help="evaluations per run", min=2)] = 50,
    initial: Annotated[int, typer.Option(help="initial samples", min=1)] = 13,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """C-GLISp on the benchmark problems of its paper: successes within 5 % of the optimum."""
    from .errors import TunerError
    from .tune.benchmarks import PROBLEMS, format_benchmark, run_benchmark

    names = problem or ["mishra_bird", "camel_six_humps"]
    for name in names:
        if name not in PROBLEMS:
            raise TunerError(f"--problem: expected one of {', '.join(PROBLEMS)}, got {name!r}")
    if initial >= evals:
        raise TunerError(f"--initial: expected fewer than --evals ({evals}), got {initial}")
    results = {n: run_benchmark(n, range(seeds), max_evals=evals, n_initial=initial) for n in names}
    if as_json:
        typer.echo(json.dumps(results, indent=2, default=float))
    else:
        typer.echo("\n\n".join(format_benchmark(r) for r in results.values()))


# ---------------------------------------------------------------- wheelslip tire ...
tire_app = typer.Typer(
    help="Tire files (MF 5.2, MF 6.1/6.2): report, fit to measured data.", no_args_is_help=True
)
app.add_typer(tire_app, name="tire")


def _loads_option(text: str | None) -> list[float] | None:
    """``--loads 2000,4000`` as floats (N); ConfigError (one line) if not numbers."""
    from .errors import ConfigError

    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(
            f"--loads: expected comma-separated loads in N (e.g. 2000,4000,6000), got {text!r}"
        ) from None


@tire_app.command("report")
@user_errors
@paused_collector
def tire_report(
    file: Annotated[
        Path, typer.Argument(help=".tir file (any supported version), or 'default' for the slick")
    ],
    out: Annotated[Path, typer.Option("--out", help="output directory")] = Path("tire_report"),
    loads: Annotated[
        str | None, typer.Option(help="comma-separated loads (N); default 0.5, 1, 1.5 FNOMIN")
    ] = None,
    pressure: Annotated[
        float | None, typer.Option(help="inflation pressure (Pa), MF 6.x only")
    ] = None,
    speed: Annotated[float, typer.Option(help="evaluation speed (m/s)")] = 20.0,
    plots: Annotated[bool, typer.Option(help="write PNG curves")] = True,
    as_json: Annotated[bool, typer.Option("--json", help="print the report as JSON")] = False,
) -> None:
    """Characteristic numbers and curves of a tire: report.md, report.json, PNGs in OUT."""
    from .canvas import Painter

    # the curves' process, forked first: it imports matplotlib while this one evaluates
    with Painter() if plots else contextlib.nullcontext() as painter:
        _tire_report(file, out, loads, pressure, speed, plots, as_json, painter)


def _tire_report(file: Path, out: Path, loads: str | None, pressure: float | None, speed: float,
                 plots: bool, as_json: bool, painter: Any) -> None:
    """:func:`tire_report`, given the painter of its curves (None without plots)."""
    from .errors import ConfigError
    from .tire import MagicFormula61, default_tire_path, load
    from .tire.report import tire_report as make_report
    from .tire.report import to_markdown, write_report

    if str(file) == "default" and not file.exists():
        file = Path(default_tire_path())
    paths.input_file(file, "FILE", "a .tir file (or default)")
    paths.output_dir(out)
    tire = load(file)
    if pressure is not None:
        if not isinstance(tire, MagicFormula61):  # MF 5.2
            raise ConfigError(f"--pressure: {file} is MF 5.2, which has no inflation pressure")
        tire = tire.with_pressure(pressure)
    with _progress("tire report") as cb:
        rep = make_report(tire, _loads_option(loads), speed=speed, progress=cb)
    written = write_report(tire, rep, out, plots=plots, painter=painter)
    if as_json:
        typer.echo(json.dumps(rep.to_dict(), indent=2))
    else:
        typer.echo(to_markdown(rep).split("\n\n## Checks")[0])
        typer.echo(f"{len(rep.warnings)} check(s) failed" if rep.warnings else "checks passed")
        typer.echo(f"wrote {', '.join(p.name for p in written)} -> {out}/")


@tire_app.command("fit")
@user_errors
def tire_fit(
    data: Annotated[
        list[Path],
        typer.Argument(help="CSV (or TTC .dat/.mat with --columns ttc) of measured points; "
                            "several run files are fitted together"),
    ],
    out: Annotated[Path, typer.Option("--out", help="fitted .tir file to write")] = Path(
        "fitted.tir"
    ),
    fittyp: Annotated[
        int | None,
        typer.Option(help="version to fit: 52 (MF 5.2) or 61 (MF 6.1); default: the start's"),
    ] = None,
    start: Annotated[
        Path | None, typer.Option(help="start .tir (start values); default: the packaged slick")
    ] = None,
    columns: Annotated[
        str | None,
        typer.Option(help="TOML map of channel names, units, signs; or a preset: ttc"),
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="report directory; default: OUT's stem + _report")
    ] = None,
    stages: Annotated[str, typer.Option(help="comma-separated stages")] = "fx0,fy0,fx,fy,fxall",
    rescale: Annotated[
        bool, typer.Option(help="rescale the start's peak friction and stiffness to the data")
    ] = True,
    plots: Annotated[bool, typer.Option(help="write the report's PNG figures")] = True,
    fnomin: Annotated[
        float | None, typer.Option(help="nominal load FNOMIN (N); default: the data's")
    ] = None,
    radius: Annotated[
        float | None,
        typer.Option(help="unloaded radius (m); default: a loaded-radius channel's"),
    ] = None,
    width: Annotated[float | None, typer.Option(help="section width (m)")] = None,
    rim_radius: Annotated[float | None, typer.Option(help="rim radius (m)")] = None,
    pressure: Annotated[
        float | None,
        typer.Option(help="MF 6.x: nominal pressure (Pa); MF 5.2: the data's pressure to fit"),
    ] = None,
    rig_filter: Annotated[
        bool, typer.Option("--filter/--no-filter",
                           help="drop warm-up, transition and off-level samples first")
    ] = True,
    filter_rules: Annotated[
        str | None,
        typer.Option(help="filter thresholds, e.g. warmup=5,temp=5,window=0.5,load-rate=0.2,"
                          "alpha-rate=10,kappa-rate=0.5,level-share=0.05,level-tol=0.05"),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the fit summary as JSON")] = False,
) -> None:
    """Fit Magic Formula coefficients to measured forces (staged scipy least squares, robust
    loss); write OUT, a report (RMS and optimal slip per load, data beside the fitted curves)
    and one line. The rig's warm-up and transition samples are dropped first (reported). FNOMIN,
    the ranges, the speed and (MF 6.x) the nominal pressure come from the data, the dimensions
    from the options; the file's header says where each came from."""
    from .errors import ConfigError
    from .tire import load, load_default
    from .tire import save as save_tir
    from .tire.columns import load_column_map
    from .tire.fit import STAGES, as_version, fit_tire
    from .tire.fitreport import summary_line, write_fit_report
    from .tire.measured import concat, read_measurements
    from .tire.rigfilter import filter_samples, parse_rules, unfiltered
    from .tire.tested import tested_tire

    if fittyp is not None and fittyp not in (52, 61):
        raise ConfigError(f"--fittyp: expected 52 (MF 5.2) or 61 (MF 6.1), got {fittyp}")
    names = [s.strip() for s in stages.split(",") if s.strip()]
    unknown = [s for s in names if s not in STAGES]
    if unknown:
        raise ConfigError(f"--stages: unknown stage {unknown[0]!r}, expected {', '.join(STAGES)}")
    for d in data:
        paths.input_file(d, "DATA", "a CSV file of measurements")
    if start is not None:
        paths.input_file(start, "--start", "a .tir file")
    paths.output_file(out, "--out")
    rep_dir = report if report is not None else out.with_name(out.stem + "_report")
    paths.output_dir(rep_dir, "--report")
    rules = parse_rules(filter_rules)
    if filter_rules is not None and not rig_filter:
        raise ConfigError("--filter-rules: contradicts --no-filter (give one of them)")
    cmap = load_column_map(columns) if columns is not None else None
    meas = concat([read_measurements(d, cmap) for d in data])
    if rig_filter:
        meas, filtered = filter_samples(meas, rules)
    else:
        filtered = unfiltered(meas)
    tire0 = load(start) if start is not None else load_default()
    start_version = tire0.version
    if fittyp is not None:
        tire0 = as_version(tire0, fittyp)
    tested = tested_tire(tire0, meas, fnomin=fnomin, radius=radius, width=width,
                         rim_radius=rim_radius, pressure=pressure)
    tire0, meas = tested.tire, tested.data
    with _progress("tire fit") as cb:
        order = {n: i for i, n in enumerate(names)}

        def progress(stage: str, frac: float) -> None:
            if cb is not None:
                cb((order[stage] + frac) / len(names))

        res = fit_tire(tire0, meas, stages=names, rescale=rescale, progress=progress)
    head = tested.header()
    if tire0.version != start_version:
        head += (f"\nStart: {tire0.name} (MF {start_version}) carried over to "
                 f"MF {tire0.version}")
    save_tir(res.tire, out, header=head, comments=tested.sources)
    rep, written = write_fit_report(res, meas, rep_dir, out, plots=plots, filtered=filtered)

    if as_json:
        payload = json.loads(written[1].read_text(encoding="utf-8"))
        typer.echo(json.dumps({**payload, "points": len(meas), "report": str(rep_dir),
                               "sources": tested.sources, "warnings": tested.warnings},
                              indent=2))
        return
    typer.echo(f"note: {filtered.line()}", err=True)
    for msg in tested.warnings:
        typer.echo(f"warning: {msg}", err=True)
    for why, keys in res.undetermined.items():
        typer.echo(f"note: not determined ({why}), start values kept: {', '.join(keys)}", err=True)
    for msg in res.skipped:
        typer.echo(f"note: skipped {msg}", err=True)
    if meas.mz is not None:
        typer.echo("note: column mz read but not fitted (Mz is not modelled)", err=True)
    if rep.optimum:
        typer.echo("note: optimal slip (driving, alpha 0, mu 1; 95 % band): " + ", ".join(
            f"{100 * o.kappa_opt:.2f} +- {100 * o.band:.2f} % at {o.fz:.0f} N"
            for o in rep.optimum), err=True)
    typer.echo(summary_line(res, rep, out) + f"; report {rep_dir}/")


def main() -> None:  # pragma: no cover - console entry point
    app()
