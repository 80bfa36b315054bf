"""The Python front door: everything below comes from ``import wheelslip as ws``.

    python examples/front_door.py [OUT]      # OUT: output directory, default front-door-out/

About 15 s (the C steps need a C compiler; without one they are skipped). The tests run it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import wheelslip as ws

OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "front-door-out")
OUT.mkdir(parents=True, exist_ok=True)

# A run, its metrics and its files (what `wheelslip simulate` writes).
cfg = ws.load_config()  # the package's car, tire and controller defaults
res = ws.simulate("paper-braking-mu-drop", controller="mpc-esc", config=cfg, duration=1.0)
m = ws.save_run(res, cfg, OUT / "run", plots=False)  # result.csv, metrics.json
print(f"run: {res.t.size} samples, slip RMS error {100 * m['slip_rms_error']:.2f} pp, "
      f"lost control: {m['lost_control']}")
assert m == ws.compute_metrics(res, cfg)

# The pieces: a scenario, a tire on a wet road, the car, a controller and its checker.
sc = ws.get_scenario("paper-braking-mu-drop")
tire = ws.load_tire(Path(ws.__file__).parent / "data" / "default_tire.tir")
peak = float(tire.on_road(0.6).peak_friction(3000.0)[0])
plant = ws.Plant(cfg.vehicle, tire, sc.road, ts=cfg.simulation.ts)
ctrl = ws.make_controller("mpc-esc", cfg)  # made for this car, the one simulate runs
ws.check_controller(ctrl)
print(f"pieces: {sc.name} ({sc.duration:g} s), peak mu_x on mu = 0.6: {peak:.2f}, "
      f"plant {type(plant).__name__}, controller {ctrl.name} passes the checker")

# C-GLISp on a one-dimensional toy: the preference says which x is nearer 0.3.
opt = ws.CGLISp([0.0], [1.0], n_initial=4, max_evals=10, seed=0)
while not opt.done:
    x, best = opt.ask()
    pref = 0 if best is None else (-1 if abs(x[0] - 0.3) < abs(best[0] - 0.3) else 1)
    opt.tell(None if best is None else pref)
print(f"CGLISp: best x = {opt.best[0]:.3f} after {opt.n_evals} samples (target 0.3)")

# The same controller as C: generate, build, load; it is a controller like the Python one.
from wheelslip.codegen.builder import find_compiler  # noqa: E402

src = ws.generate_c(ctrl.config, OUT / "c", controller="mpc-esc")
if find_compiler() is None:
    print("C: sources in", src, "(no C compiler: not built)")
else:
    c_ctrl = ws.load_c(ws.build_c(src))
    ws.check_controller(c_ctrl)
    c_res = ws.simulate("paper-braking-mu-drop", config=cfg, duration=1.0, controller=c_ctrl)
    same = bool((c_res["motor_torque_cmd"] == res["motor_torque_cmd"]).all())
    print(f"C: {c_ctrl.name} built and loaded, closed-loop torque equal to Python's: {same}")
