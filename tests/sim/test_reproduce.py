"""The main job: every run, figure and summary written; the table holds the paper's numbers."""

import json

from typer.testing import CliRunner

from wheelslip.cli import app


def test_reproduce_writes_summary_and_figures(tmp_path):
    out = tmp_path / "results"
    res = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--no-tuning"])
    assert res.exit_code == 0, res.output
    for name in ("fig_braking", "fig_braking_estimators", "fig_operating_points",
                 "fig_esc_estimate", "fig_tuning"):
        assert (out / f"{name}.png").stat().st_size > 20_000
    summary = json.loads((out / "summary.json").read_text())
    assert {"paper-esc-cycles/mpc-esc", "paper-braking-mu-drop/pid"} <= set(summary["metrics"])
    esc = summary["metrics"]["paper-esc-cycles/mpc-esc"]
    for key in ("kappa_opt_true", "kappa_hat_final", "esc_time_within_0p25"):
        assert key in esc
    assert abs(esc["kappa_opt_true"] - 0.044) < 0.002  # the default tire's 4.4 % at mu 0.6
    md = (out / "summary.md").read_text()
    assert "| metric | paper | ours |" in md and "## Where ours differ, and why" in md
    pid_onset = "braking: overshoot at onset, pid"
    row = next(r for r in summary["rows"] if r["metric"].startswith(pid_onset))
    assert row["paper"] == 2.2 and row["ours"] is not None


def test_tuning_rows_label_both_runs_as_ours_and_slip_in_pp():
    from wheelslip.reproduce import tuning_rows

    result = {
        "oracle": "engineer", "iterations": 50, "found": {"P": 536.0, "Q": 169.0, "N": 122.0},
        "rows": [{"metric": "slip_rms_error", "found": 0.007458, "paper": 0.0081}],
        "score": {"found": -0.1, "paper": -0.2}, "preference": "found",
    }
    rows = tuning_rows(result)
    slip = next(r for r in rows if "slip RMS error (pp)" in r["metric"])
    assert slip["ours"] == 0.7458 and slip["paper"] == 0.81
    assert "our simulation with the paper's P, Q, N" in slip["metric"]
    assert rows[-1]["ours"] == "found" and "oracle prefers" in rows[-1]["metric"]


def test_summary_speaks_pp_for_slip_bands(tmp_path):
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--no-tuning"])
    assert res.exit_code == 0, res.output
    md = (out / "summary.md").read_text()
    assert "within 0.25 %" not in md and "within 0.25 pp" in md
    assert "0000000" not in md  # rounded numbers


def test_baseline_rows_put_the_tuned_mpc_beside_both_baselines():
    from wheelslip.reproduce import baseline_rows

    mpc = {"score": {"found": 0.15}, "metrics": {"found": {"slip_rms_error": 0.0027}}}
    base = {"oracle": "engineer", "iterations": 50,
            "found": {"controller.pid.kp": 4164.0, "controller.pid.ki": 30050.0},
            "paper": {"controller.pid.kp": 3000.0, "controller.pid.ki": 60000.0},
            "score": {"found": 0.32, "paper": 0.77},
            "metrics": {"found": {"slip_rms_error": 0.0044}, "paper": {"slip_rms_error": 0.005}}}
    rows = baseline_rows(mpc, base)
    assert "kp, ki tuned by C-GLISp" in rows[0]["metric"] and rows[0]["ours"] == "4164, 3.005e+04"
    assert rows[0]["paper"] == "hand-set 3000, 6e+04"
    assert rows[1]["ours"] == "0.15 / 0.77 / 0.32" and "tuned MPC / hand-set" in rows[1]["metric"]
    assert rows[2]["ours"] == "0.27 / 0.5 / 0.44"
