"""Web server: loopback-only, Host check (DNS rebinding), token, bad input, JSON API."""

from __future__ import annotations

import http.client
import json
import socket
import sqlite3
import time

import pytest

from wheelslip.errors import TunerError
from wheelslip.tune.loop import TuningLoop
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession
from wheelslip.tune.web.server import TuneServer, check_request

from .conftest import SMALL


@pytest.mark.parametrize(
    ("client", "host", "loopback_only", "refused"),
    [
        ("127.0.0.1", "127.0.0.1:8765", True, None),
        ("127.0.0.1", "localhost:8765", True, None),
        ("::1", "[::1]:8765", True, None),
        ("192.168.1.20", "127.0.0.1:8765", True, "client 192.168.1.20 refused"),
        ("10.0.0.3", "10.0.0.1:8765", False, None),  # bound to all interfaces on request
        ("127.0.0.1", "evil.example:8765", True, "refused .* DNS rebinding"),
        ("127.0.0.1", "127.0.0.1:9999", True, "does not name port 8765"),
        ("127.0.0.1", "127.0.0.1", True, "does not name port"),
        ("127.0.0.1", None, True, "Host header missing"),
        ("127.0.0.1", "127.0.0.1:notaport", True, "malformed"),
    ],
)
def test_check_request(client, host, loopback_only, refused):
    why = check_request(client, host, bound_host="127.0.0.1", port=8765,
                        loopback_only=loopback_only)
    if refused is None:
        assert why is None
    else:
        assert why is not None and __import__("re").search(refused, why)


@pytest.fixture
def server(tmp_path):
    s = TuningSession.open(tmp_path / "w.sqlite", **SMALL)
    e = Evaluator(s.spec.eval_spec)
    loop = TuningLoop(s, e, speculate=False)
    srv = TuneServer(loop, "127.0.0.1", 0).start()
    yield srv
    srv.stop()
    loop.close()
    e.close()
    s.close()


def _request(srv, method, path, body=None, headers=None, host=None):
    con = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
    h = {"Host": host or f"127.0.0.1:{srv.port}"}
    h.update(headers or {})
    data = body if body is None or isinstance(body, bytes) else json.dumps(body).encode()
    con.request(method, path, body=data, headers=h)
    r = con.getresponse()
    raw = r.read()
    con.close()
    try:
        payload = json.loads(raw)
    except ValueError:
        payload = raw
    return r.status, payload, dict(r.getheaders())


def _post(srv, body, token=None, **kw):
    headers = {"Content-Type": "application/json",
               "X-Wheelslip-Token": srv.token if token is None else token}
    headers.update(kw.pop("headers", {}))
    return _request(srv, "POST", "/api/answer", body, headers, **kw)


def _ready_state(srv):
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        code, st, _ = _request(srv, "GET", "/api/state")
        assert code == 200
        if st["status"] != "computing":
            return st
        time.sleep(0.05)
    raise AssertionError("never ready")


def _count(srv):
    con = sqlite3.connect(srv.loop.session.path)
    n = con.execute("SELECT count(*) FROM answers").fetchone()[0]
    con.close()
    return n


def test_page_and_state(server):
    code, html, headers = _request(server, "GET", "/")
    assert code == 200 and server.token.encode() in html
    assert "frame-ancestors 'none'" in headers["Content-Security-Policy"]
    st = _ready_state(server)
    assert st["status"] == "ready" and st["k"] == 1 and st["iterations"] == SMALL["iterations"]
    assert set(st["a"]["traces"]) >= {"t", "kappa_RL", "kappa_RR", "kappa_ref", "motor_torque",
                                      "mu_RL"}
    assert st["a"]["labels"]["fixed"] is False and st["best"] is None


def test_answer_round_trip(server):
    _ready_state(server)
    code, res, _ = _post(server, {"k": 1, "pref": "B", "b": {"unstable": False, "acceptable": True},
                                  "a": {"unstable": True, "acceptable": False}})
    assert code == 200 and res == {"ok": True, "next": 2}
    st = _ready_state(server)
    assert st["k"] == 2 and st["a"]["labels"] == {"feasible": True, "satisfactory": True,
                                                 "fixed": True}
    assert st["history"][0]["answer"] == "B better" and st["best"]["sample"] == 1
    rows = sqlite3.connect(server.loop.session.path).execute(
        "SELECT sample, pref, feasible, satisfactory FROM answers").fetchall()
    assert rows == [(0, None, 0, 0), (1, -1, 1, 1)]
    # the same answer again (double click): refused as stale, nothing stored
    code, res, _ = _post(server, {"k": 1, "pref": "B"})
    assert code == 409 and "expected an answer to comparison 2" in res["error"]
    assert _count(server) == 2
    code, csv_body, headers = _request(server, "GET", "/api/export.csv")
    assert code == 200 and csv_body.startswith(b"sample,comparison,P,Q,N")


@pytest.mark.parametrize(
    ("body", "kw", "code", "message"),
    [
        ({"k": 1, "pref": "C"}, {}, 400, "preference: expected"),
        ({"k": 1, "pref": None}, {}, 400, "preference: expected"),
        ({"k": "1", "pref": "A"}, {}, 400, "k: expected the comparison number"),
        ({"k": 1, "pref": "A", "b": {"unstable": "no"}}, {}, 400, "'unstable' and 'acceptable'"),
        ({"k": 1, "pref": "A", "b": [1, 2]}, {}, 400, "b: expected an object"),
        (b"{not json", {}, 400, "body: expected JSON"),
        (b"[1, 2]", {}, 400, "expected a JSON object"),
        ({"k": 1, "pref": "A"}, {"token": "forged"}, 403, "X-Wheelslip-Token"),
        ({"k": 1, "pref": "A"}, {"token": ""}, 403, "X-Wheelslip-Token"),
        ({"k": 1, "pref": "A"}, {"headers": {"Content-Type": "text/plain"}}, 415,
         "application/json"),
        ({"k": 1, "pref": "A"}, {"headers": {"Origin": "http://evil.example"}}, 403, "Origin"),
        ({"k": 1, "pref": "A"}, {"host": "evil.example:80"}, 403, "Host header"),
        (b"x" * 20000, {}, 400, "JSON body of 1..16384 bytes"),
    ],
)
def test_bad_answers_are_refused_and_nothing_stored(server, body, kw, code, message):
    _ready_state(server)
    got, res, _ = _post(server, body, **kw)
    assert got == code and message in res["error"]
    assert _count(server) == 0
    assert _ready_state(server)["k"] == 1


def test_get_with_a_foreign_host_is_refused(server):
    code, res, _ = _request(server, "GET", "/api/state", host=f"attacker.example:{server.port}")
    assert code == 403 and "DNS rebinding" in res["error"]
    code, res, _ = _request(server, "GET", "/nothing")
    assert code == 404


def _non_loopback_address() -> str | None:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: no packet is sent for a UDP connect
            ip = s.getsockname()[0]
    except OSError:
        return None
    return None if ip.startswith("127.") or ip == "0.0.0.0" else ip


def test_remote_clients_are_refused_when_loopback_only(tmp_path):
    ip = _non_loopback_address()
    if ip is None:
        pytest.skip("this machine has no non-loopback IPv4 address to connect from")
    with TuningSession.open(tmp_path / "r.sqlite", **SMALL) as s, Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        srv = TuneServer(loop, "0.0.0.0", 0, loopback_only=True).start()
        try:
            con = http.client.HTTPConnection(ip, srv.port, timeout=10)
            con.request("GET", "/api/state", headers={"Host": f"{ip}:{srv.port}"})
            r = con.getresponse()
            body = json.loads(r.read())
            con.close()
            assert r.status == 403 and f"client {ip} refused" in body["error"]
            # the same server answers a loopback client
            con = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=10)
            con.request("GET", "/api/state")
            assert con.getresponse().status == 200
            con.close()
        finally:
            srv.stop()
            loop.close()


def test_default_binding_is_loopback_only(tmp_path):
    with TuningSession.open(tmp_path / "d.sqlite", **SMALL) as s, Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        srv = TuneServer(loop, port=0)
        try:
            assert srv.server_address[0] == "127.0.0.1" and srv.loopback_only
            assert srv.url == f"http://127.0.0.1:{srv.port}/"
        finally:
            srv.server_close()
            loop.close()
        with pytest.raises(TunerError, match="port: expected an integer in 0..65535"):
            TuneServer(loop, port=70000)
