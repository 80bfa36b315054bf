"""Browser interface of a tuning session: a JSON API and one static page (standard library only).

``http.server.ThreadingHTTPServer`` is enough for one person on one machine and keeps the
install to pip alone. The server binds 127.0.0.1 unless another host is asked for; bound to a
loopback address it refuses clients that are not loopback. Every request must carry a ``Host``
header naming ``localhost``, an IP literal or the bound host with the server's port (a DNS
rebinding attack sends the attacker's domain name). Answers are POSTed as JSON with the page's
per-server-run token in the ``X-Wheelslip-Token`` header: another site's page cannot read the
token, and the custom header cannot be sent cross-origin without a CORS pre-flight, which this
server never grants.

API
---
``GET /api/state``: the comparison (status ``computing`` until both runs are simulated, then
``ready`` with metrics and traces; ``done`` at the end), best parameters, history, convergence.
``POST /api/answer``: ``{"k": 3, "pref": "A" | "B" | "same", "b": {"unstable": false,
"acceptable": true}, "a": {...}}`` (``a`` only in comparison 1); a three-run question
(``--candidates 3``, state ``"c"`` present) takes the best of three, ``"pref": "A" | "B" |
"C" | "same"``, and C's labels ``"c": {...}``. ``GET /api/export.csv``
and ``/api/export.json``: the session so far.
"""

from __future__ import annotations

import ipaddress
import json
import secrets
import socket
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from wheelslip.errors import SessionError, TunerError
from wheelslip.tune.defaults import KEY_METRICS
from wheelslip.tune.loop import TuningLoop, default_labels
from wheelslip.tune.session_export import export_csv, history, to_dict
from wheelslip.tune.session_plots import convergence
from wheelslip.tune.store import jsonable as _jsonable

#: Largest request body accepted (bytes).
MAX_BODY = 16_384
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/static/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/static/style.css": ("style.css", "text/css; charset=utf-8"),
}
_SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; "
    "frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


def is_loopback(host: str) -> bool:
    """True for a loopback IP address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host.strip("[]"))
        return True
    except ValueError:
        return False


def split_host_header(value: str) -> tuple[str, int | None] | None:
    """``(host, port)`` of a Host header value (None when malformed)."""
    try:
        parts = urlsplit("//" + value)
        return (parts.hostname or "", parts.port)
    except ValueError:
        return None


def check_request(client_ip: str, host_header: str | None, *, bound_host: str, port: int,
                  loopback_only: bool) -> str | None:
    """Why a request must be refused, or None when it may be served.

    Parameters
    ----------
    client_ip : the peer's address.
    host_header : the request's ``Host`` header.
    bound_host : the address the server listens on.
    port : the server's port.
    loopback_only : refuse peers that are not loopback (default when bound to loopback).
    """
    if loopback_only and not is_loopback(client_ip):
        return f"client {client_ip} refused: this server only answers requests from this machine"
    if not host_header:
        return "Host header missing"
    hp = split_host_header(host_header)
    if hp is None:
        return f"Host header {host_header!r} malformed"
    host, p = hp
    if p != port:
        return f"Host header {host_header!r} does not name port {port}"
    if not (host == "localhost" or _is_ip(host) or host == bound_host.lower()):
        return (f"Host header {host_header!r} refused (use http://127.0.0.1:{port}/; other names "
                f"are refused against DNS rebinding)")
    return None


def _static(name: str) -> bytes:
    return resources.files("wheelslip.tune.web").joinpath("static", name).read_bytes()


def _run(ev) -> dict[str, Any]:
    """Metrics, divergence and rounded traces of one manoeuvre's run."""
    traces = {k: np.round(np.asarray(v, dtype=float), 6) for k, v in ev.traces.items()}
    return {"metrics": ev.metrics, "diverged": ev.diverged, "traces": traces}


def _candidate(session, comp, which: str, loop: TuningLoop, with_runs: bool) -> dict[str, Any]:
    x = {"a": comp.a, "b": comp.b, "c": comp.c}[which]
    d: dict[str, Any] = {
        "sample": {"a": comp.a_index, "b": comp.b_index, "c": comp.c_index}[which],
        "params": dict(zip(session.spec.names, [float(v) for v in x], strict=True)),
        "labels": None,
    }
    if which == "a" and comp.a_labels is not None:
        d["labels"] = {"feasible": comp.a_labels[0], "satisfactory": comp.a_labels[1],
                       "fixed": True}
    if with_runs:
        ev = loop.evaluator.result(x)
        d.update(_run(ev))
        d["others"] = [{"scenario": o.scenario, **_run(o)} for o in ev.others]
        d["lost"] = [r for r in ev.lost_runs if ev.finished or not r.startswith("nominal")]
        if d["labels"] is None:
            f, s = default_labels(ev)
            d["labels"] = {"feasible": f, "satisfactory": s, "fixed": False}
    return d


def state(loop: TuningLoop) -> dict[str, Any]:
    """The page's view of the session (JSON-ready)."""
    s = loop.session
    best = s.best
    out: dict[str, Any] = {
        "session": s.path.name,
        "iterations": s.spec.iterations,
        "answered": s.n_answered,
        "names": list(s.spec.names),
        "lower": list(s.spec.lower),
        "upper": list(s.spec.upper),
        "scenario": s.spec.scenario,
        "scenarios": [s.spec.scenario, *s.spec.extra_scenarios],
        "best": None if best is None else {
            "sample": s.optimizer.best_index,
            "params": dict(zip(s.spec.names, best.tolist(), strict=True)),
        },
        "history": history(s),
        "convergence": convergence(s),
        "key_metrics": [list(m) for m in KEY_METRICS],
    }
    comp = loop.comparison()
    if comp is None:
        out["status"] = "done"
        return _jsonable(out)
    ready = loop.ready()
    out["status"] = "ready" if ready else "computing"
    out["k"] = comp.k
    out["a"] = _candidate(s, comp, "a", loop, ready)
    out["b"] = _candidate(s, comp, "b", loop, ready)
    if comp.c is not None:
        out["c"] = _candidate(s, comp, "c", loop, ready)
    return _jsonable(out)


def _labels_from(obj: Any, where: str) -> tuple[bool, bool] | None:
    if obj is None:
        return None
    if not isinstance(obj, dict):
        raise TunerError(f"{where}: expected an object with 'unstable' and 'acceptable', "
                         f"received {obj!r}")
    unstable, acceptable = obj.get("unstable", False), obj.get("acceptable", True)
    if not isinstance(unstable, bool) or not isinstance(acceptable, bool):
        raise TunerError(f"{where}: 'unstable' and 'acceptable' must be true or false, received "
                         f"{obj!r}")
    return (not unstable, acceptable and not unstable)


class TuneServer(ThreadingHTTPServer):
    """HTTP server of one tuning session.

    Parameters
    ----------
    loop : TuningLoop
    host : str
        Address to bind (default loopback).
    port : int
        Port (0: any free port; see :attr:`port`).
    loopback_only : bool, optional
        Refuse clients that are not loopback; default True when ``host`` is a loopback address.
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, loop: TuningLoop, host: str = "127.0.0.1", port: int = 8765, *,
                 loopback_only: bool | None = None) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise TunerError(f"port: expected an integer in 0..65535, received {port!r}")
        self.loop = loop
        self.bound_host = host
        self.loopback_only = is_loopback(host) if loopback_only is None else loopback_only
        self.token = secrets.token_urlsafe(24)
        if ":" in host.strip("[]"):
            self.address_family = socket.AF_INET6
        try:
            super().__init__((host.strip("[]"), port), _Handler)
        except OSError as err:
            raise TunerError(f"--host/--port: cannot listen on {host}:{port} ({err.strerror})"
                             ) from None
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        """The port listened on."""
        return int(self.server_address[1])

    @property
    def url(self) -> str:
        """URL of the page."""
        h = self.bound_host
        if h in ("0.0.0.0", "::", ""):
            h = "127.0.0.1"
        if ":" in h and not h.startswith("["):
            h = f"[{h}]"
        return f"http://{h}:{self.port}/"

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A browser that went away (closed tab, reload mid-request) is normal: say nothing.
        Anything else is one line on stderr, not the standard library's traceback."""
        import sys

        err = sys.exc_info()[1]
        if isinstance(err, ConnectionError | TimeoutError):
            return
        print(f"warning: tuning page request from {client_address[0]} failed: "
              f"{type(err).__name__}: {err}", file=sys.stderr)

    def start(self) -> TuneServer:
        """Serve in a background thread; returns self."""
        self._thread = threading.Thread(target=self.serve_forever, args=(0.1,), name="tune-web",
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the socket."""
        self.shutdown()
        self.server_close()


class _Handler(BaseHTTPRequestHandler):
    server: TuneServer
    server_version = "wheelslip-tune"
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - stdlib signature
        pass  # quiet: the terminal shows the session, not the requests

    # --------------------------------------------------------------- helpers
    def _send(self, code: int, body: bytes, ctype: str, extra: dict[str, str] | None = None):
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        for k, v in {**_SECURITY_HEADERS, **(extra or {})}.items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, code: int, obj: Any) -> None:
        self._send(code, json.dumps(obj).encode(), "application/json")

    def _error(self, code: int, msg: str) -> None:
        self._json(code, {"error": msg})

    def _refused(self) -> bool:
        why = check_request(self.client_address[0], self.headers.get("Host"),
                            bound_host=self.server.bound_host, port=self.server.port,
                            loopback_only=self.server.loopback_only)
        if why is not None:
            self._error(HTTPStatus.FORBIDDEN, why)
            return True
        return False

    # --------------------------------------------------------------- methods
    def do_GET(self) -> None:  # noqa: N802 - stdlib name
        if self._refused():
            return
        path = urlsplit(self.path).path
        loop = self.server.loop
        try:
            if path in STATIC:
                name, ctype = STATIC[path]
                body = _static(name)
                if name == "index.html":
                    body = body.replace(b"{{TOKEN}}", self.server.token.encode())
                self._send(HTTPStatus.OK, body, ctype)
            elif path == "/api/state":
                self._json(HTTPStatus.OK, state(loop))
            elif path == "/api/export.json":
                body = json.dumps(to_dict(loop.session), indent=2).encode()
                self._send(HTTPStatus.OK, body, "application/json", {
                    "Content-Disposition": 'attachment; filename="session.json"'})
            elif path == "/api/export.csv":
                import tempfile

                with tempfile.TemporaryDirectory() as tmp:
                    p = Path(tmp) / "answers.csv"
                    export_csv(loop.session, p)
                    body = p.read_bytes()
                self._send(HTTPStatus.OK, body, "text/csv; charset=utf-8", {
                    "Content-Disposition": 'attachment; filename="answers.csv"'})
            elif path == "/favicon.ico":
                self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
            else:
                self._error(HTTPStatus.NOT_FOUND, f"no such page {path!r}")
        except (BrokenPipeError, ConnectionResetError):
            pass
        except Exception as err:  # noqa: BLE001 - e.g. a simulation worker died: say so, go on
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(err).__name__}: {err}")

    do_HEAD = do_GET

    def do_POST(self) -> None:  # noqa: N802 - stdlib name
        if self._refused():
            return
        path = urlsplit(self.path).path
        if path != "/api/answer":
            self._error(HTTPStatus.NOT_FOUND, f"no such endpoint {path!r}")
            return
        if not secrets.compare_digest(self.headers.get("X-Wheelslip-Token", ""),
                                      self.server.token):
            self._error(HTTPStatus.FORBIDDEN, "missing or stale X-Wheelslip-Token: reload the page")
            return
        origin = self.headers.get("Origin")
        if origin is not None and urlsplit(origin).netloc != self.headers.get("Host"):
            self._error(HTTPStatus.FORBIDDEN, f"Origin {origin!r} refused")
            return
        if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json":
            self._error(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "expected Content-Type application/json")
            return
        try:
            n = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            n = -1
        if not 0 < n <= MAX_BODY:
            self._error(HTTPStatus.BAD_REQUEST, f"expected a JSON body of 1..{MAX_BODY} bytes")
            return
        try:
            body = json.loads(self.rfile.read(n))
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            self._error(HTTPStatus.BAD_REQUEST, f"body: expected JSON ({err})")
            return
        if not isinstance(body, dict):
            self._error(HTTPStatus.BAD_REQUEST, "body: expected a JSON object")
            return
        loop = self.server.loop
        try:
            k = body.get("k")
            if isinstance(k, bool) or not isinstance(k, int):
                raise TunerError(f"k: expected the comparison number, received {k!r}")
            loop.answer(body.get("pref"), _labels_from(body.get("b"), "b"),
                        _labels_from(body.get("a"), "a"), source="person", k=k,
                        c_labels=_labels_from(body.get("c"), "c"))
        except SessionError as err:
            self._error(HTTPStatus.CONFLICT, str(err))
            return
        except TunerError as err:
            code = HTTPStatus.CONFLICT if "expected an answer to comparison" in str(err) or (
                "complete" in str(err)) else HTTPStatus.BAD_REQUEST
            self._error(code, str(err))
            return
        comp = loop.comparison()
        self._json(HTTPStatus.OK, {"ok": True, "next": None if comp is None else comp.k})


def serve(loop: TuningLoop, host: str = "127.0.0.1", port: int = 8765, *,
          loopback_only: bool | None = None) -> TuneServer:
    """A started :class:`TuneServer` (serving in a background thread)."""
    return TuneServer(loop, host, port, loopback_only=loopback_only).start()
