"""The emulated home's control API: JSON over HTTP on 127.0.0.1, for tests and the demo.

    GET  /truth                      ground truth: robot pose, collisions, clearance, person ...,
                                     the base's true wheel speed, setpoint and watchdog
    GET  /devices                    the device map (as in the TOML file)
    GET  /stats                      per-device counters
    GET  /radio/captured             the frames on the air since {"capture": true} (hex)
    POST /person   {"do": "sit_up", "duration": 2.5, "to": [[x, y], ...]}
    POST /nightstand {"do": "hand_near", "duration": 1.5}   the person at the nightstand, now
    POST /obstacle {"name": "chair", "x": 2, "y": 1, "w": 0.5, "h": 0.5}   ("remove": true too)
    POST /fault    {"device": "pioneer", "disconnect": 2.0}  unplugged for 2 s
    POST /fault    {"device": "all", "corrupt": 0.001, "drop": 0}   byte faults from now on
    POST /radio    {"loss": 0.1, "fade": 0.1, "latency_ms": 8, "cut_s": 3, "jam_s": 1,
                    "capture": true}
    POST /radio/inject {"to": "xbee_robot", "data": "HEX"}   a frame on the air (replay, forgery)
    POST /night    {"on": true}
  Installation, in a scenario with hold = true (the clock stands at 0 until /start):
    POST /robot    {"present": false}            the robot out of the room (the camera sees the
                                                 empty room; the base keeps its pose), true: back
    POST /person   {"present": false}            the person out of the room (an empty bed), true
    POST /bed      {"load_kg": 20, "at": [x, y]} a known weight on the empty bed (room metres)
    POST /bed      {"load_kg": 0}                the weight taken off
    POST /start                                  the night begins: the scenario's clock runs

Errors are JSON too: {"error": "what was wrong"} with status 400 (bad request) or 404.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from .threads import join_or_raise

Handler = Callable[[dict[str, Any]], Any]


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not JSON: send finite numbers")


def _finite_or_null(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite_or_null(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_or_null(x) for x in v]
    return v


class ControlServer:
    def __init__(self, get: dict[str, Callable[[], Any]], post: dict[str, Handler]) -> None:
        routes_get, routes_post = get, post

        class RequestHandler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                pass

            def _reply(self, status: int, body: Any) -> None:
                # Standard JSON only: a non-finite number goes out as null, never as NaN.
                data = json.dumps(_finite_or_null(body), allow_nan=False).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:  # noqa: N802
                fn = routes_get.get(self.path.split("?")[0])
                if fn is None:
                    self._reply(404, {"error": f"no GET {self.path}; try {sorted(routes_get)}"})
                    return
                try:
                    self._reply(200, fn())
                except Exception as e:  # a bug in a route: say so instead of hanging up
                    self._reply(500, {"error": f"{type(e).__name__}: {e}"})

            def do_POST(self) -> None:  # noqa: N802
                fn = routes_post.get(self.path)
                if fn is None:
                    self._reply(404, {"error": f"no POST {self.path}; try {sorted(routes_post)}"})
                    return
                try:
                    n = int(self.headers.get("Content-Length", "0"))
                    body = json.loads(self.rfile.read(n) or b"{}", parse_constant=_no_constant)
                    if not isinstance(body, dict):
                        raise ValueError("the body must be a JSON object")
                    self._reply(200, {"ok": True, "result": fn(body)})
                except (ValueError, KeyError, TypeError) as e:
                    self._reply(400, {"error": f"{type(e).__name__}: {e}"})
                except Exception as e:
                    self._reply(500, {"error": f"{type(e).__name__}: {e}"})

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), RequestHandler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}"

    def start(self) -> ControlServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._server.shutdown()
        self._server.server_close()
        join_or_raise(self._thread, 3, "control API")
