"""wheelslip in five steps: simulate, compare controllers, change the car, tune, export to C.

Run it from the repository (about half a minute; the tests run it too):

    python examples/tutorial.py [OUT]      # OUT: output directory, default tutorial-out/

Every step is also a command (shown in the comments); here the Python API does the same.
"""

from __future__ import annotations

import sys
from pathlib import Path

from wheelslip.plots import save_overview
from wheelslip.setup.config import load_config
from wheelslip.sim.metrics import compute_metrics, summary_line
from wheelslip.sim.runner import simulate

HERE = Path(__file__).resolve().parent
OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "tutorial-out")
OUT.mkdir(parents=True, exist_ok=True)

# 1. Simulate: a launch on mu = 0.6 without control (the rear wheels spin), with plots.
#    wheelslip simulate launch --controller none --out OUT/launch-none/
cfg = load_config()  # the default car (src/wheelslip/data/default_car.toml)
res = simulate("launch", controller="none", config=cfg, duration=2.0)
m = compute_metrics(res, cfg)
print("1.", summary_line(res, m))
(OUT / "launch-none").mkdir(exist_ok=True)
save_overview(res, OUT / "launch-none", lost_control_t=m.get("lost_control_t"))

# 2. Compare controllers on the paper's braking with a friction drop at 4 s.
#    wheelslip simulate paper-braking-mu-drop --controller mpc-esc --out ...
print("2. paper-braking-mu-drop, 5 s: controller, slip RMS error (pp), overshoot after drop (pp)")
for ctrl in ("mpc-esc", "pid-smc", "none"):
    r = simulate("paper-braking-mu-drop", controller=ctrl, config=cfg, duration=5.0)
    mm = compute_metrics(r, cfg)
    rms = mm.get("slip_rms_error")
    over = mm.get("overshoot_mu_change_pp")
    print(f"   {ctrl:8s} {'-' if rms is None else f'{100 * rms:.2f}':>6s} "
          f"{'-' if over is None else f'{over:.2f}':>6s}"
          + ("   LOST CONTROL" if mm.get("lost_control") else ""))

# 3. Change the car: the Formula Student example (examples/fs_car.toml) and one value more.
#    wheelslip simulate examples/manoeuvres/fs_acceleration.toml --config examples/fs_car.toml
fs = load_config(HERE / "fs_car.toml", overrides={"vehicle": {"body": {"mass": 300.0}}})
r = simulate(str(HERE / "manoeuvres" / "fs_acceleration.toml"), controller="mpc-esc", config=fs,
             duration=3.0)
print("3.", summary_line(r, compute_metrics(r, fs)))

# 4. Tune P, Q, N with C-GLISp; a virtual engineer answers (a person: wheelslip tune --web).
#    wheelslip tune --oracle engineer --iterations 4 --session OUT/tuning.sqlite
#    wheelslip tune-export OUT/tuning.sqlite --out OUT/tuning/     (best.toml for the ECU)
from wheelslip.tune.oracle import format_comparison, paper_vs_oracle  # noqa: E402
from wheelslip.tune.session_export import export_session  # noqa: E402

session = OUT / "tuning.sqlite"
result = paper_vs_oracle(session, iterations=4, n_initial=3, seed=0)
print("4.", format_comparison(result).replace("\n", "\n   "))
files = export_session(session, OUT / "tuning")
print("   wrote", ", ".join(p.name for p in files.values()))

# 5. Export the tuned controller as C99 (compiled and smoke-tested when a C compiler exists).
#    wheelslip export-c --config OUT/tuning/best.toml --out OUT/ecu/ --check
from wheelslip.codegen import export_c  # noqa: E402
from wheelslip.codegen.builder import find_compiler  # noqa: E402

d = export_c(files["toml"], OUT / "ecu", controller="mpc-esc", check=find_compiler() is not None)
print("5. C library:", ", ".join(sorted(p.name for p in d.iterdir() if p.suffix in (".c", ".h"))),
      "(smoke tests passed)" if find_compiler() else "(no C compiler: not built)")
