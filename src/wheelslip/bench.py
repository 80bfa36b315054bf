"""Speed figures of this machine (one core): ``wheelslip bench --json``.

Each figure is the best of a few repeats after a warm-up call (numba JIT compiled, or read from its
on-disk cache), so it measures the steady state a long study sees.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def _best_time(fn: Callable[[], object], repeats: int = 3) -> float:
    """Best wall time of ``repeats`` calls after a warm-up, with the garbage collector off while
    timing, as :mod:`timeit` does: a collection scans the whole heap, so with it on a figure
    depends on what ran before in the process (the Python step read 5.2-5.5 us after the other
    benchmarks, 4.7-4.8 us alone)."""
    fn()  # warm-up: JIT compile or cache load, caches, page faults
    best = float("inf")
    was_on = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
    finally:
        if was_on:
            gc.enable()
    return best


def mf61_bench_tire():
    """The default slick's coefficients as an MF 6.1 tire, 10 % over its nominal pressure with
    the pressure and MF 6 camber terms on (magnitudes of MFeval's MF 6.1 sample). The cost of an
    evaluation does not depend on the values, only on the version."""
    from .tire import MagicFormula61, load_default
    from .tire.coefficients import names_for

    base = load_default()
    coef = {k: base[k] for k in names_for(6) if k != "FITTYP"}
    coef.update(
        FITTYP=61, NOMPRES=2.0e5, INFLPRES=2.2e5, LONGITUDINAL_STIFFNESS=4.0e5,
        LATERAL_STIFFNESS=2.3e5, PPX1=-1.0, PPX2=-0.14, PPX3=-0.06, PPX4=0.5, PPY1=0.4,
        PPY2=1.1, PPY3=0.07, PPY4=-0.1, PPY5=-1.0, PKY4=2.0, PKY6=-1.1, PKY7=0.27, PEY5=0.0,
        RBX3=0.0, RBY4=0.0,
    )
    return MagicFormula61(coef, name="default-as-mf61", _warn=False)


def tire_evals_per_s(n: int = 1_000_000, seed: int = 0, tire=None) -> float:
    """Combined-slip Fx+Fy evaluations per second of the numba kernel (one core); ``tire``
    defaults to the packaged MF 5.2 slick."""
    from .tire import load_default
    from .tire.kernel import combined_forces_array

    rng = np.random.default_rng(seed)
    p = (tire if tire is not None else load_default()).packed
    fz = rng.uniform(1000.0, 6000.0, n)
    kappa = rng.uniform(-0.3, 0.3, n)
    alpha = rng.uniform(-0.2, 0.2, n)
    gamma = np.zeros(n)
    vx = rng.uniform(5.0, 60.0, n)
    fx, fy = np.empty(n), np.empty(n)
    dt = _best_time(lambda: combined_forces_array(p, fz, kappa, alpha, gamma, vx, fx, fy))
    return n / dt


def _bench_points(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``fz`` 1-6 kN, ``|kappa| <= 0.3``, ``|alpha| <= 0.2`` rad: ``n`` random points."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(1000.0, 6000.0, n), rng.uniform(-0.3, 0.3, n),
            rng.uniform(-0.2, 0.2, n))


def numpy_mf52_forces(c, fz, kappa, alpha, gamma=0.0, vx=20.0):
    """MF 5.2 combined-slip Fx, Fy (N) and rolling-resistance moment My (N m) written in plain
    numpy from the equations of :mod:`wheelslip.tire.kernel` (book forms, numpy's elementary
    functions), for ``fz > 0`` and ``|vx| >= VXLOW`` (no low-speed reduction). ``c``: the
    tire's coefficient mapping. The yardstick of ``tire_api_vs_numpy``: how fast the same
    equations run as whole-array numpy operations; the product never calls it."""
    fz0 = c["FNOMIN"] * c["LFZO"]
    dfz = (fz - fz0) / fz0
    a = np.tan(alpha) * np.where(vx >= 0.0, 1.0, -1.0)
    g = np.sin(gamma)
    gx, gy = g * c["LGAX"], g * c["LGAY"]

    def sgn(x):
        return np.where(x >= 0.0, 1.0, -1.0)

    def curve(b, cc, e, x):  # C atan(B x - E (B x - atan(B x)))
        return cc * np.arctan(b * x - e * (b * x - np.arctan(b * x)))

    def weight(b, cc, e, x, x0):  # cos(curve at x) / cos(curve at x0)
        return np.cos(curve(b, cc, e, x)) / np.cos(curve(b, cc, e, x0))

    kx = kappa + (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]
    cx = c["PCX1"] * c["LCX"]
    dx = (c["PDX1"] + c["PDX2"] * dfz) * (1.0 - c["PDX3"] * gx * gx) * c["LMUX"] * fz
    ex = np.minimum((c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz * dfz)
                    * (1.0 - c["PEX4"] * sgn(kx)) * c["LEX"], 1.0)
    kxk = fz * (c["PKX1"] + c["PKX2"] * dfz) * np.exp(c["PKX3"] * dfz) * c["LKX"]
    svx = fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * c["LMUX"]
    fx0 = dx * np.sin(curve(kxk / (cx * dx + 1e-6 * sgn(dx)), cx, ex, kx)) + svx
    ay = a + (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * gy
    cy = c["PCY1"] * c["LCY"]
    muy = (c["PDY1"] + c["PDY2"] * dfz) * (1.0 - c["PDY3"] * gy * gy) * c["LMUY"]
    dy = muy * fz
    ey = np.minimum((c["PEY1"] + c["PEY2"] * dfz) * (1.0 - (c["PEY3"] + c["PEY4"] * gy) * sgn(ay))
                    * c["LEY"], 1.0)
    kya = (c["PKY1"] * fz0 * np.sin(2.0 * np.arctan(fz / (c["PKY2"] * fz0)))
           * (1.0 - c["PKY3"] * np.abs(gy)) * c["LKY"])
    svy = fz * ((c["PVY1"] + c["PVY2"] * dfz) * c["LVY"]
                + (c["PVY3"] + c["PVY4"] * dfz) * gy) * c["LMUY"]
    fy0 = dy * np.sin(curve(kya / (cy * dy + 1e-6 * sgn(dy)), cy, ey, ay)) + svy
    bxa = c["RBX1"] * np.cos(np.arctan(c["RBX2"] * kappa)) * c["LXAL"]
    exa = np.minimum(c["REX1"] + c["REX2"] * dfz, 1.0)
    fx = weight(bxa, c["RCX1"], exa, a + c["RHX1"], c["RHX1"]) * fx0
    byk = c["RBY1"] * np.cos(np.arctan(c["RBY2"] * (a - c["RBY3"]))) * c["LYKA"]
    eyk = np.minimum(c["REY1"] + c["REY2"] * dfz, 1.0)
    shyk = c["RHY1"] + c["RHY2"] * dfz
    dvyk = muy * fz * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gy) * np.cos(
        np.arctan(c["RVY4"] * a))
    svyk = dvyk * np.sin(c["RVY5"] * np.arctan(c["RVY6"] * kappa)) * c["LVYKA"]
    fy = weight(byk, c["RCY1"], eyk, kappa + shyk, shyk) * fy0 + svyk
    v = vx / c["LONGVL"]
    my = -sgn(vx) * c["UNLOADED_RADIUS"] * fz * (
        c["QSY1"] + c["QSY2"] * fx / c["FNOMIN"] + c["QSY3"] * np.abs(v) + c["QSY4"] * v**4
    ) * c["LMY"]
    return fx, fy, my


def tire_api_evals_per_s(n: int = 1_000_000, seed: int = 0) -> float:
    """Points per second of the public ``tire.forces(fz, kappa, alpha)`` (Fx, Fy, My; one core)
    on ``n`` random points of the packaged MF 5.2 slick, the array handling included."""
    from .tire import load_default

    tire = load_default()
    fz, kappa, alpha = _bench_points(n, seed)
    return n / _best_time(lambda: tire.forces(fz, kappa, alpha))


def tire_numpy_evals_per_s(n: int = 1_000_000, seed: int = 0) -> float:
    """Points per second of :func:`numpy_mf52_forces` on the points of
    :func:`tire_api_evals_per_s` (the yardstick of ``tire_api_vs_numpy``)."""
    from .tire import load_default

    coef = load_default().coefficients
    fz, kappa, alpha = _bench_points(n, seed)
    return n / _best_time(lambda: numpy_mf52_forces(coef, fz, kappa, alpha))


def plant_realtime_factor(sim_seconds: float = 20.0) -> float:
    """Simulated seconds per wall second of the full plant at the configured step (one core).

    The car accelerates with a steady, moderate torque and a small steering angle, so tires,
    drivetrain, LSD, load transfer and sensors all do real work; no controller, no recording.
    """
    from .setup import load_config, resolve
    from .signals import PlantInput
    from .sim.runner import build_plant

    cfg = load_config()
    plant = build_plant(resolve(cfg, "paper-esc-cycles"))
    u = PlantInput(motor_torque=0.3 * cfg.vehicle.motor.torque_max, steering=0.005)
    n = int(round(sim_seconds / cfg.simulation.ts))

    def run() -> None:
        plant.reset(vx0=20.0, seed=0)
        for _ in range(n):
            plant.step(u)

    return sim_seconds / _best_time(run)


def closed_loop_realtime_factor(controller: str = "mpc-esc", backend: str | None = None,
                                car: str | None = None) -> float:
    """Simulated seconds per wall second of a whole recorded run of paper-esc-cycles (driver,
    controller, plant, recorder): the compiled loop with the C controller if there is a C
    compiler (else the Python loop), or ``backend``; best of 5 after a warm-up run. ``car``:
    a TOML of examples/ (None: the package's car)."""
    from .codegen import find_compiler
    from .setup.config import load_config
    from .sim.runner import simulate

    if backend is None:
        backend = "compiled" if find_compiler() is not None else "python"
    cfg = load_config(_EXAMPLES / car) if car is not None else None
    duration = 20.0
    return duration / _best_time(
        lambda: simulate("paper-esc-cycles", controller=controller, duration=duration,
                         backend=backend, config=cfg),
        repeats=5,
    )


#: The example cars of the multi-motor figure (``closed_loop_realtime_factor_in_wheel``).
_EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
IN_WHEEL_CAR = "fs_4wd_car.toml"


def closed_loop_us_per_period(controller: str = "mpc-esc") -> float:
    """Microseconds of one 5 ms period of the compiled closed loop itself (driver, C
    controller, plant, sensors, recorder) on paper-esc-cycles: the difference of a 40 s and a
    10 s run over their 6000 periods, so the run's set-up (resolve, library load, allocation)
    cancels; best of 5 each."""
    from .sim.runner import simulate

    def run(duration: float) -> float:
        return _best_time(lambda: simulate("paper-esc-cycles", controller=controller,
                                           duration=duration, backend="compiled"), repeats=5)

    long, short = run(40.0), run(10.0)
    periods = round(30.0 / 0.005)
    return 1e6 * (long - short) / periods


def tire_evaluations_per_period() -> int:
    """Tire evaluations of one controller period of the default plant: four wheels x the four
    stages of each of its ``n_sub`` RK4 steps (the first stage of a period reuses the previous
    period's output evaluation, which is one of them)."""
    from .setup import load_config, resolve
    from .sim.runner import build_plant

    plant = build_plant(resolve(load_config(), "paper-esc-cycles"))
    return 4 * 4 * plant.n_sub


def _closed_loop_floor(tire_per_s: float) -> dict[str, float]:
    """``closed_loop_us_per_period``, its floor (the period's tire evaluations at
    ``tire_per_s``, measured in the same run) and their ratio."""
    per = closed_loop_us_per_period()
    floor = 1e6 * tire_evaluations_per_period() / tire_per_s
    return {"closed_loop_us_per_period": round(per, 3),
            "closed_loop_floor_us": round(floor, 3),
            "closed_loop_vs_floor": round(per / floor, 2)}


def mpc_gain_ms(N: int = 1450) -> float:
    """Milliseconds to compute the MPC gain by the Riccati recursion for horizon ``N``."""
    from .control.mpc import augmented_model, gain_riccati

    A, B, C = augmented_model(0.005, 10.0, 1.8, 0.33, 1200.0)
    return 1e3 * _best_time(lambda: gain_riccati(A, B, C, 250.0, 250.0, 1.0, N), repeats=5)


def controller_step_us(name: str = "mpc-esc", n: int = 20_000) -> float:
    """Mean microseconds of one Python controller step, active (MPC + ESC running)."""
    from .control.stack import make_controller
    from .signals import Measurement

    ctrl = make_controller(name)
    r = 0.33
    meas = Measurement(
        wheel_speed=np.array([30.0 / r, 30.0 / r, 32.0 / r, 32.2 / r]), vx_est=30.0,
        torque_request=400.0,
    )

    def run() -> None:
        ctrl.reset()
        for k in range(n):
            meas.t = k * 0.005
            ctrl.step(meas)

    # best of 9 (0.1 s each): on this shared VM best of 3 read 4.45-6.02 us in four runs of the
    # same code, best of 9 4.37-4.56 us
    return 1e6 * _best_time(run, repeats=9) / n


def c_step_ns() -> float | None:
    """Mean nanoseconds of one step of the compiled C controller (mpc-esc, double, active);
    None without a C compiler."""
    from .codegen import c_step_ns_figure

    return c_step_ns_figure()


def fmu_step_ns() -> float | None:
    """Mean nanoseconds of one communication step of the exported ``mpc-esc`` FMU (set the
    inputs, ``fmi2DoStep``, read the command; a C loop, as a master calls it: see
    :mod:`wheelslip.fmi.timing`), at the operating point of :func:`c_step_ns`; None without a C
    compiler or FMPy."""
    from .fmi.timing import fmu_step_ns_figure

    return fmu_step_ns_figure()


def sweep_runs_per_s() -> float:
    """Paper-tuning-manoeuvre runs (MPC+ESC) per second of a sweep on all local cores."""
    from .sweep import sweep_runs_per_s as measure

    return measure()


def run_all() -> dict[str, float | None]:
    """Every figure, rounded for the report (``c_step_ns`` is None without a C compiler), and
    ``kernels_ahead_of_time``: whether the runs took the kernels built at installation
    (:mod:`wheelslip.aot`; False: numba compiled them, e.g. after an edit of their source)."""
    from . import aot

    tire_per_s = tire_evals_per_s()
    return {
        "kernels_ahead_of_time": all(aot.extension(p) is not None for p in aot.EXTENSIONS),
        "tire_evals_per_s": round(tire_per_s),
        "tire_evals_per_s_mf61": round(tire_evals_per_s(tire=mf61_bench_tire())),
        **_tire_api_figures(),
        "plant_realtime_factor": round(plant_realtime_factor(), 1),
        **_closed_loop_figures(),
        **_closed_loop_floor(tire_per_s),
        "mpc_gain_ms_N1450": round(mpc_gain_ms(1450), 3),
        "controller_step_us": round(controller_step_us("mpc-esc"), 2),
        "controller_step_us_pid_smc": round(controller_step_us("pid-smc"), 2),
        "c_step_ns": c_step_ns(),
        "fmu_step_ns": fmu_step_ns(),
        "sweep_runs_per_s": round(sweep_runs_per_s(), 2),
    }


def _closed_loop_figures() -> dict[str, float | None]:
    """``closed_loop_realtime_factor`` with mpc-esc and with pid-smc, the same on the
    four-in-wheel-motor example car (a C library per motor under the compiled coordinator;
    None where examples/ is not beside the package, as in an installed wheel) and its ratio
    to the one-motor figure, measured in turn in this run."""
    one = closed_loop_realtime_factor()
    out: dict[str, float | None] = {
        "closed_loop_realtime_factor": round(one, 1),
        "closed_loop_realtime_factor_pid_smc": round(closed_loop_realtime_factor("pid-smc"), 1),
        "closed_loop_realtime_factor_in_wheel": None, "closed_loop_in_wheel_vs_one_motor": None}
    if (_EXAMPLES / IN_WHEEL_CAR).is_file():
        four = closed_loop_realtime_factor(car=IN_WHEEL_CAR)
        out["closed_loop_realtime_factor_in_wheel"] = round(four, 1)
        out["closed_loop_in_wheel_vs_one_motor"] = round(four / one, 2)
    return out


def _tire_api_figures() -> dict[str, float]:
    """``tire_api_evals_per_s``, ``tire_numpy_evals_per_s`` and their ratio, measured in turn in
    this run (the ratio holds on a loaded machine, where the two figures alone drift)."""
    api, ref = tire_api_evals_per_s(), tire_numpy_evals_per_s()
    return {"tire_api_evals_per_s": round(api), "tire_numpy_evals_per_s": round(ref),
            "tire_api_vs_numpy": round(api / ref, 2)}


#: The commands a person waits for (docs/speed.md, "Waiting for a command"): figure -> the
#: command's arguments after ``python``; ``{out}`` is a scratch directory.
COMMANDS: dict[str, tuple[str, ...]] = {
    "wait_import_s": ("-c", "import wheelslip"),
    "wait_simulate_s": ("-m", "wheelslip", "simulate", "paper-braking-mu-drop", "--controller",
                        "mpc-esc", "--out", "{out}"),
    "wait_simulate_no_plots_s": ("-m", "wheelslip", "simulate", "paper-braking-mu-drop",
                                 "--controller", "mpc-esc", "--out", "{out}", "--no-plots"),
    "wait_tire_report_s": ("-m", "wheelslip", "tire", "report", "default", "--out", "{out}"),
    "wait_reproduce_s": ("-m", "wheelslip", "reproduce", "--out", "{out}"),
}
#: Runs per command, after one warm-up run (``reproduce``, ~10 s a run, fewer).
COMMAND_RUNS = {"wait_reproduce_s": 3}


def command_wall_s(runs: int = 5, commands: dict[str, tuple[str, ...]] | None = None
                   ) -> dict[str, float]:
    """Median whole-process wall time (s) of each of :data:`COMMANDS`, from its start to its
    exit, over ``runs`` runs (:data:`COMMAND_RUNS` for some) after one warm-up run with warm
    caches: numba's, the C libraries' and Python's bytecode (PYTHONDONTWRITEBYTECODE is dropped
    for the children, so that the warm-up writes it). A command that fails: BenchError."""
    import os
    import statistics
    import subprocess
    import sys
    import tempfile

    from .errors import BenchError

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="wheelslip-bench-") as tmp:
        for name, args in (commands or COMMANDS).items():
            cmd = [sys.executable, *(a.replace("{out}", os.path.join(tmp, name)) for a in args)]
            times = []
            for i in range(1 + COMMAND_RUNS.get(name, runs)):
                t0 = time.perf_counter()
                r = subprocess.run(cmd, env=env, capture_output=True, text=True)
                if r.returncode:
                    last = (r.stderr.strip().splitlines() or ["no output"])[-1]
                    raise BenchError(f"bench: {' '.join(args)} exited with {r.returncode}: "
                                       f"{last}")
                if i:  # the first run warms the caches
                    times.append(time.perf_counter() - t0)
            out[name] = round(statistics.median(times), 3)
    return out
