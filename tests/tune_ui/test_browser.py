"""End to end in a real headless Chromium: two comparisons by button and keyboard, the SQLite
rows, kill -9 of the server, restart, and the page resumes at the same comparison."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import sqlite3
import struct
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or (
    "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="the real-browser test needs Chromium: `apt-get install chromium` "
    "(Debian/Ubuntu; .ci/run does it) or put `chromium` on PATH"
)
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(session: Path, port: int, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-c", "from wheelslip.cli import app; app()", "tune", "--web",
           "--session", str(session), "--port", str(port), "--iterations", "4", "--n-initial",
           "3", "--duration", "3", "--workers", "1", "--no-open", "--robustness", "none",
           *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"server exited: {proc.stdout.read().decode()}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=2) as r:
                if r.status == 200:
                    return proc
        except OSError:
            time.sleep(0.2)
    _kill(proc)
    raise AssertionError("server did not start within 60 s")


def _kill(proc: subprocess.Popen) -> str:
    """kill -9 the server and its simulation workers (its process group): a hard crash.
    Returns what the server printed."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10)
    out = ""
    if proc.stdout and not proc.stdout.closed:
        out = proc.stdout.read().decode(errors="replace")
        proc.stdout.close()
    return out


def _live_group_members(pgid: int) -> list[int]:
    """PIDs in process group ``pgid`` that are running (not zombies), from /proc."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def _crash(proc: subprocess.Popen) -> None:
    """kill -9 the server process alone (a crash); its simulation workers must exit by
    themselves (they watch their parent)."""
    members = _live_group_members(proc.pid)
    assert proc.pid in members and len(members) >= 2  # the server and its worker(s)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 15
    while _live_group_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _live_group_members(proc.pid) == [], "simulation workers outlived the server"
    proc.stdout.close()


def _rows(path: Path) -> list[tuple]:
    con = sqlite3.connect(path)
    try:
        return con.execute("SELECT sample, best, pref, feasible, satisfactory FROM answers "
                           "ORDER BY sample").fetchall()
    finally:
        con.close()


def _plot(page, cid: str) -> dict:
    d = page.eval_on_selector(f"#{cid}", "c => Object.assign({}, c.dataset)")
    return {k: (json.loads(v) if k in ("yticks", "xticks", "series") else v) for k, v in d.items()}


def _round(ticks: list[float]) -> bool:
    """Equally spaced by 1, 2, 2.5 or 5 times a power of ten, each a multiple of the step."""
    step = ticks[1] - ticks[0]
    mant = step / 10 ** math.floor(math.log10(step))
    return (any(abs(mant - m) < 1e-6 for m in (1, 2, 2.5, 5))
            and all(abs(t / step - round(t / step)) < 1e-6 for t in ticks))


def _check_comparison_page(page, tmp_path: Path) -> None:
    """Comparison 1: what a person needs to see small differences between A and B."""
    page.screenshot(path=str(tmp_path / "comparison-1280.png"))
    # A is the first sample, not a "current best", while there is none
    assert page.inner_text("#role-a") == "first sample (no best yet)"
    assert page.inner_text("#best") == "none yet"
    # one scale for A and B, round ticks, time with its unit, RR drawn over (not hiding) RL
    for panel in ("slip", "torque", "mu"):
        a, b = _plot(page, f"{panel}-a"), _plot(page, f"{panel}-b")
        assert (a["ylo"], a["yhi"], a["yticks"]) == (b["ylo"], b["yhi"], b["yticks"]), panel
        assert _round(a["yticks"]) and _round(a["xticks"]), (a["yticks"], a["xticks"])
        assert a["xlabel"] == "time (s)"
    assert _plot(page, "slip-a")["series"] == ["slip RL", "slip RR", "reference"]
    assert _plot(page, "torque-a")["series"][:2] == ["motor", "command"]  # command on top
    style = page.evaluate(
        "() => PANELS.map(p => p.series.map(s => [s.width, (s.dash || []).length]))")
    for wide, thin in ((style[0][0], style[0][1]), (style[1][0], style[1][1])):
        assert wide[0] > 2 * thin[0] and thin[1] > 0  # wide solid behind, thin dashed on top
    # the metrics: the better value green, the worse red, B - A beside B
    rows = page.locator("#metrics-b tr.better, #metrics-b tr.worse").count()
    rows_a = page.locator("#metrics-a tr.better, #metrics-a tr.worse").count()
    assert rows >= 1 and rows == rows_a
    assert page.locator('#metrics-b td[data-delta="slip_rms_error"]').inner_text()[:1] in "+-"
    # overlay of A on B, and the difference B - A
    page.keyboard.press("o")
    assert _plot(page, "slip-b")["series"][:2] == ["A slip RR", "A slip RL"]
    page.keyboard.press("d")
    diff = _plot(page, "slip-b")
    assert diff["series"][0] == "slip RL: B - A" and "B - A" in diff["ylabel"]
    page.screenshot(path=str(tmp_path / "difference.png"))
    # zoom by dragging over B's slip plot: both A and B follow; hover shows values at the cursor
    box = page.locator("#slip-b").bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + 0.3 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.6 * box["width"], y, steps=4)
    page.mouse.up()
    za, zb = _plot(page, "slip-a"), _plot(page, "slip-b")
    assert float(za["x0"]) > 0.2 and float(za["x1"]) < 2.5 and (za["x0"], za["x1"]) == (
        zb["x0"], zb["x1"])
    page.mouse.move(box["x"] + 0.45 * box["width"], y)
    tip = page.inner_text("#hover")
    assert page.is_visible("#hover") and tip.startswith("t = ") and "slip RL: B - A" in tip
    page.keyboard.press("Escape")
    assert float(_plot(page, "slip-a")["x0"]) == 0.0
    page.keyboard.press("n")
    # 900 px wide: A and B side by side, both fully in view
    page.set_viewport_size({"width": 900, "height": 1000})
    ra, rb = (page.locator(s).bounding_box() for s in ("#cand-a", "#cand-b"))
    assert abs(ra["y"] - rb["y"]) < 1 and ra["x"] + ra["width"] <= rb["x"] and (
        rb["x"] + rb["width"] <= 900)
    page.screenshot(path=str(tmp_path / "comparison-900.png"))
    page.set_viewport_size({"width": 1280, "height": 1000})


def _reset_connection(port: int) -> None:
    """A browser that goes away mid-request: half a request, then a TCP reset (the server is
    reading the headers when the connection dies)."""
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
        time.sleep(0.2)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))


def _open(pw, port: int, width: int, height: int):
    """(browser, page, page errors) with the tuning page of ``port`` loaded to its first
    comparison."""
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
    page = browser.new_page(viewport={"width": width, "height": height})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"http://127.0.0.1:{port}/")
    page.wait_for_selector('body[data-ready="1"]', timeout=60_000)
    return browser, page, errors


def test_browser_end_to_end(tmp_path):
    session = tmp_path / "browser.sqlite"
    port = _free_port()
    proc = _start(session, port)
    try:
        with sync_api.sync_playwright() as pw:
            browser, page, errors = _open(pw, port, 1280, 1000)
            assert page.inner_text("#progress") == "comparison 1 of 4"
            assert page.inner_text("#params-a").startswith("P=")
            _check_comparison_page(page, tmp_path)
            # comparison 1: A marked unstable with the mouse, then the "B better" button
            page.click("#unstable-a")
            page.click("#btn-b")
            page.wait_for_selector('body[data-ready="2"]', timeout=60_000)
            assert _rows(session) == [(0, None, None, 0, 0), (1, 0, -1, 1, 1)]
            assert page.inner_text("#progress") == "comparison 2 of 4"
            assert page.is_disabled("#unstable-a")  # A is the stored best now: labels fixed
            assert page.locator("#history tbody tr").count() == 1
            # comparison 2 by keyboard: x (B not acceptable), s (about the same)
            page.keyboard.press("x")
            page.keyboard.press("s")
            page.wait_for_selector('body[data-ready="3"]', timeout=60_000)
            assert _rows(session)[2] == (2, 1, 0, 1, 0)
            shown_a, shown_b = page.inner_text("#params-a"), page.inner_text("#params-b")
            assert page.locator("#history tbody tr").count() == 2
            assert page.inner_text("#best").startswith(shown_a.split("  (")[0])

            _crash(proc)  # nothing but the committed answers survives
            proc = _start(session, port)
            page.reload()
            page.wait_for_selector('body[data-ready="3"]', timeout=60_000)
            assert page.inner_text("#progress") == "comparison 3 of 4"
            assert (page.inner_text("#params-a"), page.inner_text("#params-b")) == (
                shown_a, shown_b)
            page.keyboard.press("a")  # the reloaded page has the new server's token
            page.wait_for_selector('body[data-ready="4"]', timeout=60_000)
            assert _rows(session)[3][:3] == (3, 1, 1)
            assert page.inner_text("#role-a") == "current best"
            assert errors == []
            browser.close()
        for _ in range(5):
            _reset_connection(port)
        time.sleep(1.0)
        assert proc.poll() is None
    finally:
        output = _kill(proc)
    assert "Traceback" not in output and "ConnectionResetError" not in output, output


def test_browser_several_manoeuvres_and_any_parameters(tmp_path):
    """--scenario twice and --param: the second manoeuvre's slips under A and under B on one
    scale, the tuned fields named in the page, the answer stored with both runs' metrics."""
    session = tmp_path / "multi.sqlite"
    port = _free_port()
    proc = _start(session, port, "--scenario", "paper-tuning-manoeuvre", "--scenario",
                  "paper-braking-mu-drop", "--param", "controller.esc.normalised_gain=0.1:3:log",
                  "--param", "controller.mpc.Q=1:1000")
    try:
        with sync_api.sync_playwright() as pw:
            browser, page, errors = _open(pw, port, 1280, 1400)
            assert page.inner_text("#params-a").startswith("controller.esc.normalised_gain=")
            a, b = _plot(page, "slip-m1-a"), _plot(page, "slip-m1-b")
            assert a["ylabel"].startswith("paper-braking-mu-drop")
            assert (a["ylo"], a["yhi"]) == (b["ylo"], b["yhi"]) and float(a["ylo"]) < -1.0
            assert a["series"] == ["slip RL", "slip RR", "reference"]
            assert page.locator("#extra-a h3").inner_text() == "paper-braking-mu-drop"
            page.screenshot(path=str(tmp_path / "two-manoeuvres.png"), full_page=True)
            page.keyboard.press("d")
            assert "B - A" in _plot(page, "slip-m1-b")["series"][0]
            page.keyboard.press("b")
            page.wait_for_selector('body[data-ready="2"]', timeout=60_000)
            assert errors == []
            browser.close()
        row = sqlite3.connect(session).execute("SELECT metrics FROM answers WHERE sample = 1"
                                               ).fetchone()
        assert "paper-braking-mu-drop" in json.loads(row[0])["manoeuvres"]
    finally:
        _kill(proc)


def test_browser_three_runs_per_question(tmp_path):
    """--candidates 3: A, B and C side by side on one scale; one answer per question, the best
    of three (key or button), stored as two rows."""
    session = tmp_path / "three.sqlite"
    port = _free_port()
    proc = _start(session, port, "--candidates", "3")
    try:
        with sync_api.sync_playwright() as pw:
            browser, page, errors = _open(pw, port, 1500, 1000)
            assert page.inner_text("#progress") == "comparison 1 of 4 (three runs)"
            assert page.is_visible("#cand-c") and page.inner_text("#params-c").startswith("P=")
            assert page.is_visible("#btn-c") and page.inner_text("#btn-a").startswith("A best")
            a, b, c = (_plot(page, f"slip-{w}") for w in "abc")
            assert (a["ylo"], a["yhi"]) == (b["ylo"], b["yhi"]) == (c["ylo"], c["yhi"])
            ra, rc = page.locator("#cand-a").bounding_box(), page.locator("#cand-c").bounding_box()
            assert abs(ra["y"] - rc["y"]) < 1 and rc["x"] + rc["width"] <= 1500
            page.keyboard.press("d")
            assert "C - A" in _plot(page, "slip-c")["ylabel"]
            page.keyboard.press("n")
            page.keyboard.press("i")  # C unstable
            page.keyboard.press("c")  # C best
            page.wait_for_selector('body[data-ready="2"]', timeout=60_000)
            assert _rows(session) == [(0, None, None, 1, 1), (1, 2, 1, 1, 1),
                                      (2, 0, -1, 0, 0)]
            assert page.inner_text("#params-b").endswith("(sample 3)")
            assert page.inner_text("#params-c").endswith("(sample 4)")
            page.screenshot(path=str(tmp_path / "three-runs.png"))
            page.click("#btn-b")  # B best
            page.wait_for_selector('body[data-ready="3"]', timeout=60_000)
            assert [r[1:3] for r in _rows(session)[3:]] == [(2, -1), (3, 1)]
            assert errors == []
            browser.close()
    finally:
        _kill(proc)
