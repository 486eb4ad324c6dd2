"""The live view: `nightstand room run` serves a web page of the room when the config has `[web]`.

The page (host/room/web_static/) shows the camera image with the obstacle map, roadmap, path and
robot drawn over it (host/room/web_draw.py), the mission state and why, the bed's pose over the
last hours, each device's link health and the latest decisions, updated live by server-sent
events.  With `[alerts]` too, the alerts raised now head the page (host/room/alert_tap.py hands
each one raised or cleared to every tap as a decision) with their recent history.
Three threads of its own, none on the reactor's loop:
- the loop calls the tap (`WebTap`), which only keeps references under a lock;
- the publisher wakes at most `fps` times a second, draws and encodes the picture, builds the
  state document and hands both to the waiting event streams;
- the HTTP server (stdlib ThreadingHTTPServer, a thread per request) serves the page, the JPEG,
  the state and the event stream.

Access: bound to 127.0.0.1 unless `bind` says otherwise, and any other bind needs a `token`
(refused at load without one).  With a token every request needs it, by `Authorization: Bearer`
or `?token=` (compared in constant time; 401 otherwise).  Nothing moves the robot unless
`allow_commands = true` (which needs a token too), and then only by POST with the token in the
Authorization header (a cross-site form cannot send that header), through
`RoomGateway.request`, which carries it out on the loop or not at all.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import math
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from host import logs
from host.room.coordinator import MOVING
from host.room.taps import RoomTap

STATIC = Path(__file__).with_name("web_static")
COMMANDS = {"/api/call": "call", "/api/home": "home"}
LOCAL_NAMES = ("localhost",)
TOKEN_MIN = 16
DECISIONS_KEPT = 40
ALERT_HISTORY_KEPT = 20  # raised and cleared, kept apart: a busy mission pushes decisions out
ALERT_EVENTS = ("alert", "alert_cleared")  # host/room/alert_tap.py's decisions
TIMELINE_MAX = 20000  # pose changes kept (a restless night has a few hundred)
ROADMAP_EVERY_S = 2.0  # the roadmap is drawn from a map at most this old
KEEPALIVE_S = 10.0  # an idle event stream gets a comment this often (proxies drop silent ones)
CLOSE_TIMEOUT_S = 2.0
REFUSAL_LOG_EVERY_S = 10.0  # one web_refused line per client and code in this time


class WebError(ValueError):
    """The live view cannot start (its port taken, its page missing): `reason` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class WebSettings:
    bind: str
    port: int
    token: str | None = field(repr=False)  # never in a log line or a traceback
    allow_commands: bool = False
    fps: float = 2.0
    jpeg_quality: int = 70
    max_width: int = 800
    timeline_hours: float = 8.0
    max_clients: int = 8

    @property
    def local(self) -> bool:
        return is_loopback(self.bind)


def is_loopback(bind: str) -> bool:
    if bind in LOCAL_NAMES:
        return True
    try:
        return ipaddress.ip_address(bind).is_loopback
    except ValueError:
        return False


def read_settings(sec: Any) -> WebSettings:
    """[web]: every option range-checked; a bind beyond this machine, or commands, need a token."""
    bind = sec.get("bind", "127.0.0.1")
    if bind not in LOCAL_NAMES:
        try:
            ipaddress.ip_address(bind)
        except ValueError:
            raise sec.error(
                "bind",
                bind,
                'must be an IP address of this machine ("127.0.0.1", '
                '"0.0.0.0" for every interface, "::1") or "localhost"',
            ) from None
    port = sec.getint("port", 8080, minval=0, maxval=65535)
    token = sec.get("token", None)
    if token is not None and (
        len(token) < TOKEN_MIN
        or not token.isascii()
        or any(c.isspace() or not c.isprintable() for c in token)
    ):
        raise sec.error("token", "(hidden)", f"must be at least {TOKEN_MIN} printable ASCII "
                        "characters with no spaces, e.g. the output of `python3 -c 'import "
                        "secrets; print(secrets.token_urlsafe())'`")  # fmt: skip
    allow = sec.getboolean("allow_commands", False)
    s = WebSettings(bind, port, token, allow,
                    sec.getfloat("fps", 2.0, minval=0.2, maxval=5.0),
                    sec.getint("jpeg_quality", 70, minval=20, maxval=95),
                    sec.getint("max_width", 800, minval=160, maxval=4096),
                    sec.getfloat("timeline_hours", 8.0, above=0.0, maxval=48.0),
                    sec.getint("max_clients", 8, minval=1, maxval=64))  # fmt: skip
    if token is None and not s.local:
        raise sec.error(
            "bind",
            bind,
            'is reachable beyond this machine: set token = "..." in '
            '[web] too (every request must then carry it), or bind to "127.0.0.1"',
        )
    if allow and token is None:
        raise sec.error("allow_commands", True, "needs token = \"...\" in [web]: the page can "
                        "move the robot only for someone who has the token")  # fmt: skip
    return s


def make_tap(settings: WebSettings, gateway: Any) -> WebTap:
    return WebTap(settings, gateway)


# -- what the loop hands over ---------------------------------------------------------------------
class Live:
    """The latest of everything, written by the loop (references only), read by the publisher."""

    def __init__(self, timeline_hours: float) -> None:
        self.lock = threading.Lock()
        self.image: np.ndarray | None = None
        self.image_seq = 0
        self.robot: tuple | None = None  # x, y, theta, confidence
        self.robot_t = -math.inf  # its frame's time (the room's monotonic clock)
        self.person: tuple | None = None
        self.blocked: np.ndarray | None = None
        self.blocked_seq = 0
        self.path: np.ndarray | None = None
        self.sections: dict[str, dict] = {}
        self.decisions: deque[dict] = deque(maxlen=DECISIONS_KEPT)
        self.alerts: dict[str, dict] = {}  # raised now, by name
        self.alert_history: deque[dict] = deque(maxlen=ALERT_HISTORY_KEPT)
        self.timeline: deque[list] = deque(maxlen=TIMELINE_MAX)  # [wall time, label]
        self.timeline_s = timeline_hours * 3600.0
        self.timeline_version = 0  # the page fetches the timeline again when this changes
        self.now = 0.0  # the room's clock at the last call

    def bed_label(self, sections: dict[str, dict]) -> str:
        dev = sections.get("devices", {}).get("bedsense", {})
        if dev and not dev.get("connected"):
            return "no data"
        bed = sections.get("bed", {})
        if bed.get("in_bed"):
            pose = str(bed.get("pose", "unknown"))
            return "in bed" if pose == "unknown" else pose  # the pose not told yet
        return "out of bed" if bed.get("last_event") == "out_of_bed" else "unknown"

    def note_bed(self, label: str, wall: float) -> None:
        if not self.timeline or self.timeline[-1][1] != label:
            self.timeline.append([wall, label])  # entries are never changed once in
            self.timeline_version += 1
        while len(self.timeline) > 1 and self.timeline[1][0] < wall - self.timeline_s:
            self.timeline.popleft()  # the one before the window's start stays: it says what was
            self.timeline_version += 1


class Hub:
    """What the publisher made last, and the event streams waiting for the next one."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.version = 0
        self.state = b"{}"
        self.jpeg: bytes | None = None
        self.timeline = b'{"entries": []}'
        self.closed = False
        self.clients = 0

    def publish(self, state: bytes, jpeg: bytes | None) -> None:
        with self.cond:
            self.state = state
            if jpeg is not None:
                self.jpeg = jpeg
            self.version += 1
            self.cond.notify_all()

    def wait(self, seen: int, timeout: float) -> tuple[int, bytes] | None:
        with self.cond:
            self.cond.wait_for(lambda: self.version != seen or self.closed, timeout)
            if self.version == seen or self.closed:
                return None
            return self.version, self.state

    def close(self) -> None:
        with self.cond:
            self.closed = True
            self.cond.notify_all()


class Quieter:
    """At most one log line per key (a refusal's code and client) every `every_s`: a scanner on
    the network must not fill the gateway's log."""

    def __init__(self, every_s: float, keep: int = 256) -> None:
        self.every_s = every_s
        self.keep = keep
        self.last: dict[Any, float] = {}
        self.lock = threading.Lock()

    def due(self, key: Any, now: float) -> bool:
        with self.lock:
            if now - self.last.get(key, -math.inf) < self.every_s:
                return False
            if len(self.last) >= self.keep:
                self.last.clear()  # many clients at once: forget them all rather than grow
            self.last[key] = now
            return True


# -- the tap --------------------------------------------------------------------------------------
class WebTap(RoomTap):
    name = "web"
    wants_frames = True

    def __init__(self, s: WebSettings, gateway: Any) -> None:
        self.s = s
        self.gateway = gateway
        self.log = getattr(gateway, "log", logging.getLogger("nightstand.web"))
        self.live = Live(s.timeline_hours)
        self.hub = Hub()
        self.refusals = Quieter(REFUSAL_LOG_EVERY_S)
        self.page = page()
        gs = gateway.settings
        self.alerts_configured = "alerts" in getattr(gs, "extras", {})
        self.fix_max_age_s = gs.camera.fix_max_age_s
        self.clearance_cells = (
            gs.planning.robot_radius_m + gs.planning.margin_m
        ) / gs.camera.cell_m
        # cv2 and the planner only when the gateway runs: `room check` reads [web] without them
        from host.room import web_draw

        self.draw = web_draw
        self.overlay = web_draw.Overlay(gateway.perception.calib.H, gateway.perception.grid)
        from host.room.gateway import _bed_corners  # loaded already: the gateway builds us

        self.bed = _bed_corners(gateway.bed_shape)
        self.places = [(name, p.x, p.y, p.theta) for name, p in
                       (("bedside left", gs.service_left), ("bedside right", gs.service_right),
                        ("base", gs.base_point))]  # fmt: skip
        self.server = _bind(s, self)
        self.url = _url(s, self.server.server_address[1])
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.publish_max_s = 0.0
        self.roadmap_max_s = 0.0

    # -- on the loop: references only -------------------------------------------------------------
    def start(self, gateway: Any) -> None:
        for target, name in ((self.server.serve_forever, "web-http"), (self._publisher, "web-pub")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)
        logs.event(self.log, "web_listening", reason="the live view", url=self.url,
                   token=self.s.token is not None, commands=self.s.allow_commands)  # fmt: skip
        status = getattr(getattr(gateway, "svc", None), "status", None)
        if status is not None:
            status.section("web", {"url": self.url, "token": self.s.token is not None,
                                   "commands": self.s.allow_commands})  # fmt: skip

    def frame(self, t: float, image: np.ndarray) -> None:
        with self.live.lock:
            self.live.image = image  # a fresh array per frame: never written again
            self.live.image_seq += 1

    def perceived(self, t: float, robot: tuple | None, blocked: np.ndarray | None,
                  person: tuple | None, now: float) -> None:  # fmt: skip
        live = self.live
        with live.lock:
            if robot is not None:
                live.robot, live.robot_t = robot, t
            live.person = person
            if blocked is not None:
                live.blocked = blocked
                live.blocked_seq += 1
            live.now = now

    def plan(self, result: Any, now: float) -> None:
        if result.found and len(result.points) > 1:
            with self.live.lock:
                self.live.path = result.points

    def decision(self, log: Any, now: float) -> None:
        if log.level < logging.INFO:
            return
        d = {"t": time.time(), "event": log.event, "reason": log.reason,
             "level": logging.getLevelName(log.level).lower(), "fields": log.fields}  # fmt: skip
        with self.live.lock:
            self.live.decisions.append(d)
            if log.event == "stop":
                self.live.path = None
            elif log.event in ALERT_EVENTS:
                self._note_alert(log, d["t"])

    def _note_alert(self, log: Any, wall: float) -> None:
        """Under the lock: the active alerts and their history, in wall time for the page."""
        f = dict(log.fields)
        name = str(f.pop("alert", "?"))
        title = str(f.pop("title", name))
        alerts = self.live.alerts
        if log.event == "alert":
            # for_s: how long the condition had held when raised (stuck: since the last progress)
            since = wall - float(f.pop("for_s", 0.0) or 0.0)
            alerts[name] = {"alert": name, "title": title, "reason": log.reason,
                            "since": round(since, 3), "raised": round(wall, 3),
                            "fields": f}  # fmt: skip
            entry = {"t": wall, "alert": name, "title": title, "raised": True,
                     "reason": log.reason}  # fmt: skip
        else:
            was = alerts.pop(name, None)
            entry = {"t": wall, "alert": name, "title": title, "raised": False,
                     "reason": log.reason, "lasted_s": f.get("lasted_s"),
                     "why_raised": was["reason"] if was else None}  # fmt: skip
        self.live.alert_history.append(entry)

    def status(self, sections: dict[str, dict], now: float) -> None:
        live = self.live
        with live.lock:
            live.sections = sections
            live.now = now
            live.note_bed(live.bed_label(sections), time.time())

    def close(self) -> None:
        self._stop.set()
        self.hub.close()
        if self._threads:  # shutdown() waits for serve_forever: only once it has run
            self.server.shutdown()  # it notices within its 0.5 s poll
        self.server.server_close()
        for t in self._threads:
            t.join(CLOSE_TIMEOUT_S)

    # -- the publisher thread ---------------------------------------------------------------------
    def _publisher(self) -> None:
        period = 1.0 / self.s.fps
        drawn_seq = -1
        roadmap: np.ndarray | None = None
        roadmap_seq, roadmap_at = -1, -math.inf
        failed: str | None = None
        tl_sent = -1
        while not self._stop.is_set():
            t0 = time.monotonic()
            live = self.live
            with live.lock:
                image, seq = live.image, live.image_seq
                blocked, bseq = live.blocked, live.blocked_seq
                robot, robot_t, person = live.robot, live.robot_t, live.person
                path, sections, now = live.path, live.sections, live.now
                decisions = list(live.decisions)
                alerts = {"configured": self.alerts_configured,
                          "active": sorted(live.alerts.values(), key=lambda a: a["since"]),
                          "history": list(live.alert_history)}  # fmt: skip
                tl_version = live.timeline_version
                timeline = list(live.timeline) if tl_version != tl_sent else None
            state = sections.get("mission", {}).get("state")
            if state not in MOVING:
                path = None
            fresh = robot is not None and now - robot_t <= self.fix_max_age_s
            try:
                if (
                    blocked is not None
                    and bseq != roadmap_seq
                    and t0 - roadmap_at >= ROADMAP_EVERY_S
                ):
                    t1 = time.perf_counter()
                    roadmap = self.draw.roadmap_cells(blocked, self.clearance_cells)
                    self.roadmap_max_s = max(self.roadmap_max_s, time.perf_counter() - t1)
                    roadmap_seq, roadmap_at = bseq, t0
                jpeg = None
                if image is not None and seq != drawn_seq:
                    pose = robot[:3] if robot else None
                    scene = self.draw.Scene(blocked, roadmap, path, pose, fresh, person, self.bed,
                                            self.places)  # fmt: skip
                    picture = self.overlay.draw(image, scene, self.s.max_width)
                    jpeg = self.draw.encode_jpeg(picture, self.s.jpeg_quality)
                    drawn_seq = seq
                if timeline is not None:  # only when it changed: a night is thousands of entries
                    self.hub.timeline = json.dumps({"entries": timeline}).encode()
                    tl_sent = tl_version
                doc = self._document(sections, decisions, tl_sent, robot, robot_t, fresh, now,
                                     path, drawn_seq, alerts)  # fmt: skip
                self.hub.publish(json.dumps(doc, default=_jsonable).encode(), jpeg)
                failed = None
            except Exception as e:  # a drawing bug must not end the view: said once, retried
                if repr(e) != failed:
                    logs.event(self.log, "web_publish_failed", level=logging.ERROR, reason=repr(e))
                failed = repr(e)
            self.publish_max_s = max(self.publish_max_s, time.monotonic() - t0)
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def _document(self, sections: dict, decisions: list, timeline: int, robot: tuple | None,
                  robot_t: float, fresh: bool, now: float, path: np.ndarray | None,
                  frame_seq: int, alerts: dict) -> dict:  # fmt: skip
        rb = None
        if robot is not None:
            rb = {"x": round(robot[0], 3), "y": round(robot[1], 3),
                  "theta_deg": round(math.degrees(robot[2]), 1),
                  "confidence": round(robot[3], 2), "age_s": round(now - robot_t, 2),
                  "fresh": fresh}  # fmt: skip
        return {
            "now": time.time(),
            "mission": sections.get("mission", {}),
            "bed": sections.get("bed", {}),
            "camera": sections.get("camera", {}),
            "radio": sections.get("radio", {}),
            "devices": sections.get("devices", {}),
            "loop": sections.get("loop", {}),
            "robot": rb,
            "path": None if path is None else np.round(np.asarray(path), 3).tolist(),
            "decisions": decisions,
            "alerts": alerts,
            "timeline": {"hours": self.s.timeline_hours, "version": timeline},
            "frame": frame_seq,
            "commands": self.s.allow_commands,
            "web": {
                "publish_max_ms": round(self.publish_max_s * 1000, 1),
                "roadmap_max_ms": round(self.roadmap_max_s * 1000, 1),
            },
        }

    # -- requests (HTTP threads) ----------------------------------------------------------------
    def command(self, what: str, who: str) -> str:
        return self.gateway.request(what, who)


# -- HTTP -----------------------------------------------------------------------------------------
class Handler(BaseHTTPRequestHandler):
    server_version = "nightstand-live"
    tap: WebTap  # set on the server's subclass

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (the base's name)
        pass  # every refusal that matters is logged as an event below

    # access ------------------------------------------------------------------------------------
    def _token_ok(self, allow_query: bool) -> bool:
        want = self.tap.s.token
        if want is None:
            return True
        got = ""
        auth = self.headers.get("Authorization", "")
        if auth.startswith("Bearer "):
            got = auth[7:].strip()
        elif allow_query:
            got = parse_qs(urlsplit(self.path).query).get("token", [""])[0]
        return hmac.compare_digest(got.encode(), want.encode())

    def _host_ok(self) -> bool:
        """Without a token the view is for this machine only: a page elsewhere that points a
        name of its own at 127.0.0.1 (DNS rebinding) gets nothing."""
        if self.tap.s.token is not None:
            return True
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]")
        return host in LOCAL_NAMES or is_loopback(host)

    def _refuse(self, code: int, why: str) -> None:
        client = self.client_address[0]
        if self.tap.refusals.due((code, client), time.monotonic()):
            logs.event(self.tap.log, "web_refused", level=logging.WARNING, reason=why, code=code,
                       client=client, path=urlsplit(self.path).path)  # fmt: skip
        body = json.dumps({"error": why}).encode()
        self.send_response(code)
        if code == 401:
            self.send_header("WWW-Authenticate", 'Bearer realm="nightstand"')
        self._plain_headers("application/json", len(body))
        self.wfile.write(body)

    def _plain_headers(self, ctype: str, length: int | None) -> None:
        self.send_header("Content-Type", ctype)
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("X-Frame-Options", "DENY")
        self.send_header("Referrer-Policy", "no-referrer")
        if length is not None:
            self.send_header("Content-Length", str(length))
        self.end_headers()

    def _send(self, body: bytes, ctype: str, code: int = 200) -> None:
        self.send_response(code)
        self._plain_headers(ctype, len(body))
        self.wfile.write(body)

    # routes ------------------------------------------------------------------------------------
    def do_GET(self) -> None:
        route = urlsplit(self.path).path
        if not self._host_ok():
            return self._refuse(403, "this live view answers to localhost only (no token set)")
        if not self._token_ok(allow_query=True):
            return self._refuse(401, "the live view needs its token: open it with ?token=... "
                                "([web] token in the room gateway's config)")  # fmt: skip
        tap = self.tap
        if route in ("/", "/index.html"):
            return self._send(tap.page, "text/html; charset=utf-8")
        if route == "/api/state":
            return self._send(tap.hub.state, "application/json")
        if route == "/api/timeline":
            return self._send(tap.hub.timeline, "application/json")
        if route == "/frame.jpg":
            jpeg = tap.hub.jpeg
            if jpeg is None:
                return self._refuse(503, "no camera frame yet")
            return self._send(jpeg, "image/jpeg")
        if route == "/events":
            return self._events()
        if route in COMMANDS:
            return self._refuse(405, "a command is a POST")
        return self._refuse(404, f"no page {route}")

    def do_POST(self) -> None:
        route = urlsplit(self.path).path
        if not self._host_ok():
            return self._refuse(403, "this live view answers to localhost only (no token set)")
        if route not in COMMANDS:
            return self._refuse(404, f"no command {route}")
        tap = self.tap
        if not tap.s.allow_commands:
            return self._refuse(403, "commands are off: set allow_commands = true in [web] (with "
                                "a token) to call the nightstand from the page")  # fmt: skip
        if not self._token_ok(allow_query=False):
            return self._refuse(401, "a command needs the token in an Authorization: Bearer "
                                "header")  # fmt: skip
        outcome = tap.command(COMMANDS[route], f"the live view ({self.client_address[0]})")
        accepted = outcome.startswith("accepted")
        body = json.dumps({"outcome": outcome, "accepted": accepted}).encode()
        self._send(body, "application/json", 200 if accepted else 409)

    def _events(self) -> None:
        hub = self.tap.hub
        with hub.cond:
            if hub.clients >= self.tap.s.max_clients:
                busy = True
            else:
                busy, hub.clients = False, hub.clients + 1
        if busy:
            return self._refuse(503, f"{self.tap.s.max_clients} viewers already ([web] "
                                "max_clients)")  # fmt: skip
        try:
            self.send_response(200)
            self.send_header("X-Accel-Buffering", "no")  # a proxy in front must not hold it back
            self._plain_headers("text/event-stream", None)
            seen = -1  # the first wait returns the latest state at once
            while not hub.closed:
                got = hub.wait(seen, KEEPALIVE_S)
                if got is None:
                    self.wfile.write(b": keepalive\n\n")
                else:
                    seen, state = got
                    self.wfile.write(b"event: state\ndata: " + state + b"\n\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            pass  # the viewer went away
        finally:
            with hub.cond:
                hub.clients -= 1
        self.close_connection = True


def _bind(s: WebSettings, tap: WebTap) -> ThreadingHTTPServer:
    family = socket.AF_INET6 if ":" in s.bind else socket.AF_INET

    class Server(ThreadingHTTPServer):
        address_family = family
        daemon_threads = True  # an open event stream never holds the process at exit
        allow_reuse_address = True

    handler = type("BoundHandler", (Handler,), {"tap": tap, "timeout": 30})
    try:
        return Server((s.bind, s.port), handler)
    except OSError as e:
        raise WebError(
            f"[web] cannot listen on {s.bind} port {s.port}: {e.strerror or e}: "
            "choose another port (or port = 0 for any free one), or stop what uses "
            "it"
        ) from None


def _url(s: WebSettings, port: int) -> str:
    host = {"0.0.0.0": "127.0.0.1", "localhost": "127.0.0.1", "::": "::1"}.get(s.bind, s.bind)
    if ":" in host:
        host = f"[{host}]"
    return f"http://{host}:{port}/"


def page() -> bytes:
    """index.html with its style and script inlined: one request, guarded like every other (the
    page's own files would otherwise need the token in their URLs too)."""
    html, css, js = (_read_static(n) for n in ("index.html", "app.css", "app.js"))
    inlined = (('<link rel="stylesheet" href="app.css">', f"<style>\n{css}</style>"),
               ('<script src="app.js"></script>', f"<script>\n{js}</script>"))  # fmt: skip
    for tag, inline in inlined:
        if tag not in html:
            raise WebError(f"the live view's index.html lacks {tag}: reinstall nightstand")
        html = html.replace(tag, inline)
    return html.encode()


def _read_static(name: str) -> str:
    try:
        return (STATIC / name).read_text(encoding="utf-8")
    except OSError as e:
        raise WebError(f"the live view's {name} is missing ({e}): reinstall nightstand") from None


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


__all__ = ["WebError", "WebSettings", "WebTap", "make_tap", "read_settings"]
