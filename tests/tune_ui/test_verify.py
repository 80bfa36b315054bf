"""tune-export's verification: the best configuration against the defaults on the same perturbed
runs, the verdict in best.toml's header, refusals (exit 2) unless --force, and never a point the
answers rank below another."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import ExportRefused
from wheelslip.tune.session_export import export_session, preferred_over, refusals
from wheelslip.tune.verify import (
    PAIRED_P,
    TOLERANCE,
    Side,
    builtin_sweeps,
    judge,
    optimal_slip_error,
    paired,
    paired_runs,
)

from .conftest import answer_synthetically, synthetic_labels

TARGET, SCALE = np.array([300.0, 700.0, 500.0]), np.array([1000.0, 1000.0, 2000.0])

runner = CliRunner()
#: Two full tuning manoeuvres a side (grip 0.6 and 0.9): seconds, not the built-in 96 runs.
SMALL_SWEEP = """[sweep]
scenario = "paper-tuning-manoeuvre"
controllers = ["pid"]
seed = 3

[parameters]
"road.mu" = { values = [0.6, 0.9] }
"""


def _run(*args):
    return runner.invoke(app, [str(a) for a in args])


def _rows(slip_rms, ends=None):
    return [{"status": "ok", "metrics": {"slip_rms_error": v,
                                         "esc_event_end_error_max": None if ends is None
                                         else ends[i]}}
            for i, v in enumerate(slip_rms)]


def test_judge_refuses_a_lost_car_a_failed_run_or_a_worse_median_ratio():
    base = Side(runs=10)
    rms = 0.004 + 0.004 * np.arange(10) / 9
    assert judge(Side(runs=10), base, paired(_rows(rms), _rows(rms))) == []
    # 4 of 10 runs 1.8 times worse, 6 better: the median ratio below 1 + TOLERANCE passes
    mixed = np.where(np.arange(10) < 4, 1.8, 0.97) * rms
    assert judge(Side(runs=10), base, paired(_rows(mixed), _rows(rms))) == []
    worse = paired(_rows(rms * (1.0 + 3 * TOLERANCE)), _rows(rms))
    floored = (rms * (1.0 + 3 * TOLERANCE) + 0.002) / (rms + 0.002)  # the 0.2 pp floor
    assert worse["slip RMS error"].median_ratio == pytest.approx(float(np.median(floored)))
    why = judge(Side(runs=10), base, worse)
    assert why[0].startswith("slip RMS error 1.1") and "times the defaults' (the median over 10" \
        in why[0] and "worse run for run in 10 of 10" in why[1]
    lost = Side(runs=10, lost=1)
    assert judge(lost, Side(runs=10, lost=3)) == ["loses 1 of 10 cars (defaults 3)"]
    failed = Side(runs=10, failed=1, errors=["x: boom"])
    assert judge(failed, base)[0] == "1 runs failed (x: boom)"
    assert judge(Side(runs=10), Side(runs=10)) == []  # no estimator, no figures: nothing worse


def test_the_ratio_is_run_for_run_where_the_pooled_medians_mislead():
    """Two kinds of run, the tuned one better in every run of each: its pooled median is worse
    (the pool's median sits where the groups meet), the median ratio is not, and it passes."""
    short = np.full(6, 0.0070)  # a manoeuvre whose runs track worse
    long = np.full(6, 0.0040)
    base = np.r_[short[:3] * 0.5, long[:3] * 1.4, short[3:], long[3:]]  # ... per car
    tuned = base * 0.97
    tuned[3:6] = base[3:6] * 1.25  # three runs worse, nine better
    t_rows, d_rows = _rows(tuned), _rows(base)
    pr = paired(t_rows, d_rows)
    assert pr["slip RMS error"].worse == 3 and pr["slip RMS error"].median_ratio < 1.0
    pooled_t, pooled_d = float(np.median(tuned)), float(np.median(base))
    assert pooled_t > pooled_d * (1 + TOLERANCE)  # side against side it looks worse
    assert judge(Side(runs=12), Side(runs=12), pr) == []


def test_worse_run_for_run_is_refused_within_the_median_tolerance():
    """The same 30 runs: the tuned slip RMS 1 % higher in every run (within the median
    tolerance) is worse run for run, and refused; a symmetric scatter is not; the estimator's
    error counts only where a run has one."""
    rng = np.random.default_rng(0)
    base = 0.005 + 0.002 * rng.random(30)
    worse = paired(_rows(base * 1.01), _rows(base))
    assert worse["slip RMS error"].worse == 30 and worse["slip RMS error"].p < PAIRED_P
    assert worse["optimal-slip error"].runs == 0 and worse["optimal-slip error"].p is None
    assert worse["slip RMS error"].median_ratio < 1.0 + TOLERANCE
    why = judge(Side(runs=30), Side(runs=30), worse)
    assert len(why) == 1 and why[0].startswith("slip RMS error worse run for run in 30 of 30")
    scatter = base * (1.0 + 0.01 * rng.standard_normal(30))
    assert judge(Side(runs=30), Side(runs=30), paired(_rows(scatter), _rows(base))) == []
    ends = list(0.001 + 0.001 * rng.random(30))
    with_esc = paired(_rows(base, [e * 1.5 for e in ends]), _rows(base, ends))
    assert with_esc["optimal-slip error"].worse == 30 and with_esc["slip RMS error"].p is None
    unfinished = _rows(base) + [{"status": "failed", "metrics": None}]
    assert paired(unfinished, _rows(list(base) + [0.0]))["slip RMS error"].runs == 30


def test_a_run_s_optimal_slip_error():
    assert optimal_slip_error({"esc_event_end_error_max": 0.002, "esc_error_final": -0.01}) == 0.002
    assert optimal_slip_error({"esc_event_end_error_max": None, "esc_error_final": -0.01}) == 0.01
    assert optimal_slip_error({"slip_rms_error": 0.01}) is None


def test_both_sides_run_the_same_cars_roads_and_noise(request, tmp_path):
    from wheelslip.tune.verify import _specs

    gt = str(request.config.rootpath / "examples/gt_car.toml")
    tuned = tmp_path / "tuned.toml"  # the GT car with another ESC gain
    tuned.write_text(open(gt).read() + "\n[controller.esc]\nnormalised_gain = 1.5\n")
    sweeps = builtin_sweeps(gt)
    assert sweeps[0]["parameters"]["vehicle.body.mass"] == {"uniform": [1518.0, 1782.0]}
    assert sweeps[1]["parameters"]["tire.LKX"] == {"uniform": [0.48, 1.28]}  # around GT's 0.8
    base, tun = paired_runs(_specs(sweeps[0], gt, "mpc-esc"), _specs(sweeps[0], str(tuned),
                                                                      "mpc-esc"))
    assert len(base) == len(tun) == 24
    for b, t in zip(base, tun, strict=True):
        assert b.params == t.params and b.seed == t.seed and b.key != t.key
        assert (b.config.vehicle, b.config.tire, b.config.road) == (
            t.config.vehicle, t.config.tire, t.config.road)  # the same swept car and road
        assert t.config.controller.esc.normalised_gain == 1.5
        assert b.config.controller.esc.normalised_gain != 1.5


def test_export_refuses_a_configuration_worse_than_the_defaults_unless_forced(tmp_path):
    """A PID whose gain is a tenth of the hand-set one tracks worse on every run of the
    verification sweep: exit 2 with one line, no best.toml, the verdict in verification.json;
    --force writes best.toml with the refusal in its header."""
    sweep = tmp_path / "v.toml"
    sweep.write_text(SMALL_SWEEP)
    f = tmp_path / "weak.sqlite"
    from wheelslip.tune.oracle import paper_vs_oracle  # the CLI tunes mpc-esc; this the PID

    paper_vs_oracle(f, iterations=1, n_initial=2, seed=0, params=["controller.pid.kp=300:330:log"],
                    controller="pid")
    out = tmp_path / "out"
    r = _run("tune-export", f, "--out", out, "--verify-sweep", sweep, "--workers", 1)
    assert r.exit_code == 2, r.output
    err = [ln for ln in r.output.splitlines() if ln.startswith("error: ")]
    assert len(err) == 1 and "best.toml not written" in err[0] and "--force" in err[0]
    assert "slip RMS error" in err[0] and "times the defaults'" in err[0]
    assert not (out / "best.toml").exists() and (out / "answers.csv").exists()
    verdict = json.loads((out / "verification.json").read_text())
    assert not verdict["passed"] and verdict["tuned"]["runs"] == 2
    assert verdict["tuned"]["slip_rms_error"] > verdict["defaults"]["slip_rms_error"]
    r = _run("tune-export", f, "--out", out, "--verify-sweep", sweep, "--workers", 1, "--force")
    assert r.exit_code == 0, r.output
    head = (out / "best.toml").read_text().split("\n\n")[0]
    assert "verdict: REFUSED: slip RMS error" in head and "--force" in head
    assert tomllib.loads((out / "best.toml").read_text())["controller"]["pid"]["kp"] < 331


def test_export_writes_the_verdict_of_a_configuration_that_passes(tmp_path):
    sweep = tmp_path / "v.toml"
    sweep.write_text(SMALL_SWEEP)
    f = tmp_path / "same.sqlite"
    from wheelslip.tune.oracle import paper_vs_oracle

    # a gain within 1e-6 of the hand-set 3000: the same controller as the defaults
    paper_vs_oracle(f, iterations=1, n_initial=2, seed=0,
                    params=["controller.pid.kp=3000:3000.003"], controller="pid")
    out = tmp_path / "out"
    r = _run("tune-export", f, "--out", out, "--verify-sweep", sweep, "--workers", 1)
    assert r.exit_code == 0, r.output
    assert "verdict: passed" in r.output and "cars lost: tuned 0 of 2, defaults 0 of 2" in r.output
    verdict = json.loads((out / "verification.json").read_text())
    head = (out / "best.toml").read_text().split("\n\n")[0]
    t, d = verdict["tuned"], verdict["defaults"]
    assert f"median slip RMS error: tuned {100 * t['slip_rms_error']:.3f} pp, defaults " \
           f"{100 * d['slip_rms_error']:.3f} pp" in head
    assert "# verification: 2 runs a side" in head and "#   verdict: passed" in head
    # a second export reuses the stored runs
    stored = (out / "verification" / "tuned.sqlite").stat().st_mtime_ns
    assert _run("tune-export", f, "--out", out, "--verify-sweep", sweep).exit_code == 0
    assert (out / "verification" / "tuned.sqlite").stat().st_mtime_ns == stored


def test_bad_verification_options_are_one_line(tmp_path):
    f = tmp_path / "s.sqlite"
    from wheelslip.tune.oracle import paper_vs_oracle

    paper_vs_oracle(f, iterations=1, n_initial=2, seed=0, params=["controller.pid.kp=3000:3001"],
                    controller="pid")
    for args, message in ((["--verify-sweep", tmp_path / "none.toml"], "--verify-sweep"),
                          (["--verify-sweep", f, "--no-verify"], "expected --verify"),
                          (["--workers", 0], "--workers: expected a positive")):
        r = _run("tune-export", f, "--out", tmp_path / "o", *args)
        assert r.exit_code == 2 and r.output.count("\n") == 1 and message in r.output, r.output
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nscenario = 'nowhere'\ncontrollers = ['pid']\n")
    r = _run("tune-export", f, "--out", tmp_path / "o", "--verify-sweep", bad)
    assert r.exit_code == 2 and r.output.splitlines()[-1].startswith("error: ")


@pytest.mark.parametrize("candidates", [2, 3])
def test_the_export_is_never_a_point_the_answers_rank_below_another(new_session, candidates):
    s = new_session(iterations=6, n_initial=3, candidates=candidates)
    if candidates == 2:
        answer_synthetically(s)
    while (c := s.current()) is not None:  # three runs: the synthetic person picks the nearest
        far = [float(np.sum(((np.asarray(x) - TARGET) / SCALE) ** 2)) for x in c.xs]
        s.answer("ABC"[int(np.argmin(far))], synthetic_labels(c.b),
                 synthetic_labels(c.a) if c.a_labels is None else None,
                 c_labels=synthetic_labels(c.c))
    best = s.optimizer.best_index
    assert preferred_over(s, best) == []
    # every sample an answer ranked below the best-at-the-time is below the exported one too,
    # so no fallback to it is possible without exporting a point worse than one preferred to it
    ranked_below = [r["sample"] for r in s.rows[1:] if r["pref"] == 1]
    assert ranked_below
    for k in ranked_below:
        assert best in preferred_over(s, k) and "ranked below" in " ".join(refusals(s, k))
    assert refusals(s, best) == [] or refusals(s, best)[0].endswith("is labelled infeasible")


def test_a_best_labelled_infeasible_is_refused_unless_forced(new_session, tmp_path):
    s = new_session(iterations=2, n_initial=2)
    c = s.current()
    s.answer("b", (False, False), (True, True))  # B preferred although labelled unstable
    assert s.optimizer.best_index == c.b_index
    path = s.path
    s.close()
    with pytest.raises(ExportRefused, match=r"sample 1 \(the session's best\) is labelled "
                                            r"infeasible"):
        export_session(path, tmp_path / "x")
    assert not (tmp_path / "x" / "best.toml").exists()
    paths = export_session(path, tmp_path / "x", force=True)
    head = paths["toml"].read_text().split("\n\n")[0]
    assert "REFUSED: sample 1 (the session's best) is labelled infeasible" in head
