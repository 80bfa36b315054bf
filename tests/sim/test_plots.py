"""The figures show every wheel and every event: distinct wheels, nothing hidden under a legend,
off-scale slip marked, friction steps marked, the ESC estimate against the truth."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from wheelslip import figures, plots
from wheelslip.setup.config import load_config
from wheelslip.sim.result import SimResult
from wheelslip.sim.runner import simulate


@pytest.fixture(scope="module")
def braking():
    """MPC + ESC through the friction drop at 4 s."""
    return simulate("paper-braking-mu-drop", controller="mpc-esc", duration=4.6)


@pytest.fixture(scope="module")
def spin():
    """A launch without control: the rear wheels spin far beyond 100 % slip."""
    return simulate("launch", controller="none", duration=1.0)


def _wheel_line_styles(ax):
    return {ln.get_label(): (ln.get_color(), ln.get_linestyle(), ln.get_linewidth())
            for ln in ax.get_lines() if ln.get_label() in plots.WHEELS}


def _overlaps_data(fig, ax):
    """Whether the legend of ``ax`` lies over its plotting area."""
    fig.canvas.draw()
    leg = ax.get_legend().get_window_extent()
    box = ax.get_window_extent()
    return leg.x0 < box.x1 - 1 and leg.x1 > box.x0 and leg.y0 < box.y1 and leg.y1 > box.y0


def test_every_wheel_has_its_own_colour_and_the_left_shows_under_the_right(braking):
    fig = plots.plot_forces(braking)
    styles = _wheel_line_styles(fig.axes[0])
    assert len({c for c, _, _ in styles.values()}) == 4
    for left, right in (("FL", "FR"), ("RL", "RR")):  # wide left line behind a thin dashed right
        assert styles[left][2] > 2 * styles[right][2] and styles[right][1] == "--"
    plt.close(fig)


@pytest.mark.parametrize("name", list(plots.OVERVIEW))
def test_no_legend_covers_data(braking, name):
    fig = plots.OVERVIEW[name](braking)
    for ax in fig.axes:
        if ax.get_legend() is not None:
            assert not _overlaps_data(fig, ax), f"{name}: legend over the data"
    plt.close(fig)


def test_off_scale_slip_is_marked_with_its_extreme(spin):
    fig = plots.plot_slips(spin)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    assert hi <= 1.06 * plots.SLIP_CLIP and lo >= -1.06 * plots.SLIP_CLIP
    marks = [ln for ln in ax.get_lines() if "off scale" in ln.get_label()]
    assert {ln.get_label().split()[0] for ln in marks} == {"RL", "RR"}
    peak = 100 * spin["kappa_RR"].max()
    assert any(f"{peak:+.0f} %" in ln.get_label() for ln in marks)
    plt.close(fig)


def test_friction_steps_are_found_and_marked_on_every_panel(braking):
    steps = plots.friction_steps(braking)
    assert len(steps) == 1
    t, before, after = steps[0]
    assert t == pytest.approx(4.0, abs=0.05) and before == pytest.approx(0.6, abs=0.01)
    assert after == pytest.approx(0.4, abs=0.01)
    fig = plots.plot_torques(braking)
    plots.mark_friction_steps(fig, braking)
    for ax in fig.axes:
        assert any(np.allclose(ln.get_xdata(), t) for ln in ax.get_lines())
    assert "mu 0.6 -> 0.4" in [a.get_text() for a in fig.axes[0].texts]
    plt.close(fig)


def test_no_friction_step_on_constant_friction():
    t = np.arange(0, 2, 0.005)
    chans = {f"mu_{w}": np.full(t.shape, 0.8) for w in plots.WHEELS}
    assert plots.friction_steps(SimResult(t, chans)) == []


def test_slips_show_the_esc_estimate_against_the_true_optimum(braking):
    fig = plots.plot_slips(braking, tire=load_config().make_tire())
    assert len(fig.axes) == 3
    labels = [ln.get_label() for ln in fig.axes[2].get_lines()]
    assert "estimate kappa_hat" in labels and "true optimum (rear load)" in labels
    truth = fig.axes[2].get_lines()[0].get_ydata()
    assert np.nanmedian(truth) == pytest.approx(4.6, abs=0.3)  # braking optimum, mu 0.6
    plt.close(fig)


def test_torque_panels_say_what_they_show(braking):
    fig = plots.plot_torques(braking)
    assert "LSD clutch" in fig.axes[1].get_ylabel() and "brake" in fig.axes[1].get_ylabel()
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert labels.index("command") > labels.index("motor (actual)")  # the command on top
    plt.close(fig)


def test_esc_figure_draws_the_esc_over_the_sliding_mode(braking):
    smc = simulate("paper-braking-mu-drop", controller="pid-smc", duration=2.0)
    fig = figures.fig_esc_estimate({"mpc-esc": braking, "pid-smc": smc}, load_config())
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    esc, smc = lines[figures.LABEL["mpc-esc"]], lines[figures.LABEL["pid-smc"]]
    assert esc.get_zorder() > smc.get_zorder() and esc.get_linewidth() > smc.get_linewidth()
    assert "true optimum (rear load)" in lines
    assert not any(lbl.startswith("_") for lbl in lines)  # every line in the legend
    plt.close(fig)


def test_operating_points_give_each_rear_wheel_its_own_panel(braking):
    fig = figures.fig_operating_points({"mpc-esc": braking}, load_config())
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == [f"{figures.LABEL['mpc-esc']}: {w}" for w in ("RL", "RR")]
    plt.close(fig)


def test_tuning_figure_legends_are_outside_the_data(braking):
    smc = simulate("paper-braking-mu-drop", controller="pid-smc", duration=2.0)
    fig = figures.fig_tuning({"mpc-esc": braking, "pid-smc": smc})
    for ax in fig.axes:
        assert not _overlaps_data(fig, ax)
    assert fig.axes[2].get_ylabel() == "motor torque (N m)"
    plt.close(fig)


def test_a_long_line_is_drawn_from_its_envelope():
    t = np.arange(100_000) * 0.001
    y = np.sin(t) + 0.1 * np.random.default_rng(0).standard_normal(t.size)
    y[30_000:31_000] = np.nan  # a gap
    y[77_777] = 9.0  # a one-sample spike
    tt, yy = plots.thin(t, y)
    assert yy.size <= plots.MAX_POINTS + 100 and np.all(np.diff(tt) > 0)
    assert np.nanmax(yy) == 9.0 and np.nanmin(yy) == np.nanmin(y)
    assert tt[0] == t[0] and tt[-1] == t[-1]
    gap = np.isnan(yy)
    assert gap.any() and np.all((tt[gap] >= t[29_900]) & (tt[gap] <= t[31_100]))
    short = np.arange(1601.0)
    assert plots.thin(short, short)[1] is short


def _square(x):
    return x * x


def _fail():
    raise ValueError("job failed")


def test_parallel_jobs_return_in_order_and_raise_here():
    from functools import partial

    from wheelslip.canvas import _run_forked, run_parallel

    jobs = [partial(_square, i) for i in range(7)]
    assert run_parallel(jobs) == _run_forked(jobs, 2) == [i * i for i in range(7)]
    for run in (run_parallel, partial(_run_forked, workers=2)):
        with pytest.raises(ValueError, match="job failed"):
            run([partial(_square, 1), _fail, partial(_square, 2)])


def test_a_painter_forked_ahead_runs_the_jobs_it_is_handed_and_leaves_no_process():
    import os
    from functools import partial

    from wheelslip.canvas import Painter

    with Painter() as painter:
        painter.submit([partial(_square, i) for i in range(5)])
        assert painter.collect() == [i * i for i in range(5)]
    with pytest.raises(ValueError, match="job failed"), Painter() as painter:
        painter.submit([partial(_square, 1), _fail])
        painter.collect()
    with Painter(min_jobs=2) as painter:  # two jobs on the painter's workers, not in it
        painter.submit([os.getpid, os.getpid])  # (reproduce's tunings)
        own = painter._pid
        pids = painter.collect()
    if own is not None:
        assert own not in pids and os.getpid() not in pids
    with Painter() as painter:  # never handed anything: ended on leaving
        pid = painter._pid
    if pid is not None:
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)  # reaped
