"""The live view (`[web]`): `nightstand room run` on the emulated home, seen over HTTP and in a real
headless Chromium driven through the DevTools protocol (over its pipe: no extra library).

One home, one browser, two runs of the gateway:
- on 127.0.0.1 with no token and commands off: the page and its state are served, a POST command
  is refused (403) and the mission is unmoved, a foreign Host name gets nothing;
- on 0.0.0.0 with a token and commands on: everything without the token is 401, a command needs
  it in the Authorization header.  In the browser: the links are up, the layout fits a phone, the
  page's own button calls the nightstand and the page shows TO_BEDSIDE with the path drawn; the
  screenshot shows the robot's marker where the emulator's truth (`GET /truth`, through the
  emulator's own camera) has it; sent home, the page shows TO_BASE.
Alerts: run 1 has no `[alerts]` (its state says so, and the page shows that document as "not
configured"); run 2 has `[alerts]` with a short `stuck_s`, and the robot that never moves (no
robot gateway drives it) is stuck on its way to the bedside: the page's banner shows the alert
with since when and why, at the top on a phone, and sent home, the banner empties and the history
says it cleared.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import socket
import subprocess
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from bench.room_rig import Gateway, RobotRadio, make_config
from host.config import ConfigError, loads
from host.gateway.settings import read_room
from host.gateway.templates import ROOM_TOML

QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'
TOKEN = "test-token-" + "x7Qp2vLm9sKd"
APT = "apt-get install -y chromium"
STUCK_S = 5.0  # [alerts] stuck_s of run 2: its least (the robot is stuck from the call on)
DESKTOP = (1280, 1100)  # px: the whole page in one screenshot (docs/live-view.png)


# -- the config -----------------------------------------------------------------------------------
def web(text: str):
    return read_room(loads(ROOM_TOML + "\n[web]\n" + text, "room.toml", tempfile.gettempdir()))


def test_web_options_are_checked_at_load() -> None:
    s = web(f'port = 0\ntoken = "{TOKEN}"\nallow_commands = true\nbind = "0.0.0.0"\n')
    w = s.extras["web"]
    assert (w.bind, w.port, w.allow_commands, w.fps) == ("0.0.0.0", 0, True, 2.0)
    assert web("").extras["web"].bind == "127.0.0.1"  # off the network unless configured
    bad = {
        'bind = "0.0.0.0"': r"web\.bind.*reachable beyond this machine: set token",
        'bind = "::"': r"web\.bind.*set token",
        "allow_commands = true": r"web\.allow_commands.*needs token",
        'token = "short"': r"web\.token.*at least 16",
        "port = 70000": r"web\.port.*at most 65535",
        "fps = 30.0": r"web\.fps.*at most 5",
        'bind = "my-laptop"': r"web\.bind.*must be an IP address",
        "tokn = 1": r"web\.tokn.*unknown option",
    }
    for text, want in bad.items():
        with pytest.raises(ConfigError, match=want):
            cfg = loads(ROOM_TOML + "\n[web]\n" + text, "room.toml", tempfile.gettempdir())
            read_room(cfg)
            cfg.check_unused()
    # the template's commented [web] section, uncommented, is what the reader knows
    tpl = ROOM_TOML[ROOM_TOML.index("# [web]") :].split("\n\n")[0]  # the [web] block alone
    text = "\n".join(line[2:] for line in tpl.splitlines() if line[2:3].isalpha() or
                     line.startswith("# ["))  # fmt: skip
    cfg = loads(
        ROOM_TOML + "\n" + text.replace('"..."', f'"{TOKEN}"'), "room.toml", tempfile.gettempdir()
    )
    w = read_room(cfg).extras["web"]
    cfg.check_unused()
    assert (w.bind, w.port, w.token, w.allow_commands) == ("127.0.0.1", 8080, TOKEN, False)
    # a wrong token is not echoed back into a log or a terminal
    with pytest.raises(ConfigError) as e:
        web('token = "not-long-enough"')
    assert "not-long-enough" not in str(e.value)


def test_a_taken_port_is_one_line_saying_what_to_do() -> None:
    from host.room.web import WebError, _bind

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        s = web(f"port = {port}").extras["web"]
        with pytest.raises(WebError, match=rf"\[web\] cannot listen on 127.0.0.1 port {port}: .*"
                           "choose another port"):  # fmt: skip
            _bind(s, None)


def test_without_chromium_the_browser_test_fails_with_the_install_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(pytest.fail.Exception, match=r"apt-get install -y chromium"):
        Browser(tmp_path / "profile")


# -- HTTP -----------------------------------------------------------------------------------------
def http(url: str, method: str = "GET", headers: dict | None = None) -> tuple[int, bytes, Any]:
    req = urllib.request.Request(url, b"" if method == "POST" else None, headers or {},
                                 method=method)  # fmt: skip
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read(), r.headers
    except urllib.error.HTTPError as e:
        return e.code, e.read(), e.headers


def bearer(token: str) -> dict:
    return {"Authorization": f"Bearer {token}"}


def sse_until(url: str, cond, timeout: float = 10.0) -> dict:
    """The first state document of the event stream for which cond(doc) holds."""
    end = time.monotonic() + timeout
    with urllib.request.urlopen(url, timeout=timeout) as r:
        assert r.headers["Content-Type"] == "text/event-stream"
        event = ""
        while time.monotonic() < end:
            line = r.readline().decode().rstrip("\n")
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "state":
                doc = json.loads(line[6:])
                if cond(doc):
                    return doc
    raise AssertionError(f"no such state document from {url} in {timeout} s")


# -- a real browser over the DevTools protocol ----------------------------------------------------
class Browser:
    """Headless Chromium with --remote-debugging-pipe: JSON messages, NUL-terminated, on fds 3
    (to the browser) and 4 (from it); one page, attached in flat mode."""

    def __init__(self, profile: Path) -> None:
        exe = shutil.which("chromium") or shutil.which("chromium-browser")
        if exe is None:
            pytest.fail(f"the browser test needs Debian's chromium: {APT}")
        a, self._w = os.pipe()
        self._r, b = os.pipe()
        # high numbers first, so placing them at 3 and 4 cannot close one of them
        r3 = fcntl.fcntl(a, fcntl.F_DUPFD_CLOEXEC, 20)
        w4 = fcntl.fcntl(b, fcntl.F_DUPFD_CLOEXEC, 20)
        os.close(a)
        os.close(b)
        args = ["--headless", "--remote-debugging-pipe", "--no-first-run", "--disable-gpu",
                "--disable-extensions", "--mute-audio", "--hide-scrollbars",
                f"--user-data-dir={profile}", "about:blank"]  # fmt: skip
        if os.geteuid() == 0:
            args.insert(0, "--no-sandbox")  # Chromium's sandbox refuses to run as root
        self.err = open(profile.parent / "chromium.stderr", "w")
        self.proc = subprocess.Popen(
            ["/bin/bash", "-c", f'exec "$0" "$@" 3<&{r3} 4>&{w4} {r3}<&- {w4}>&-', exe, *args],
            pass_fds=(r3, w4), stdin=subprocess.DEVNULL, stdout=self.err, stderr=self.err,
        )  # fmt: skip
        os.close(r3)
        os.close(w4)
        self._buf = b""
        self._id = 0
        self.session: str | None = None

    def attach(self, timeout: float = 40.0) -> None:
        target = self.call("Target.createTarget", {"url": "about:blank"}, timeout=timeout)
        got = self.call("Target.attachToTarget", {"targetId": target["targetId"], "flatten": True})
        self.session = got["sessionId"]
        self.call("Page.enable")
        self.viewport(*DESKTOP, mobile=False)

    def call(self, method: str, params: dict | None = None, timeout: float = 15.0) -> dict:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if self.session is not None and not method.startswith(("Target.", "Browser.")):
            msg["sessionId"] = self.session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        end = time.monotonic() + timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise AssertionError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
            left = end - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise AssertionError(f"chromium gave no answer to {method} in {timeout} s "
                                     f"(exit {self.proc.poll()})")  # fmt: skip
            ready, _, _ = select.select([self._r], [], [], left)
            if ready:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise AssertionError(f"chromium closed its pipe during {method}")
                self._buf += chunk

    def viewport(self, width: int, height: int, mobile: bool) -> None:
        self.call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height,
                  "deviceScaleFactor": 1, "mobile": mobile})  # fmt: skip

    def open(self, url: str) -> None:
        self.call("Page.navigate", {"url": url})

    def js(self, expression: str) -> Any:
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        if "exceptionDetails" in r:
            raise AssertionError(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def screenshot(self) -> np.ndarray:
        png = base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])
        return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                self.call("Browser.close", timeout=5)
        except (AssertionError, OSError):
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        os.close(self._r)
        os.close(self._w)
        self.err.close()


class PlayedRobot:
    """The robot's radio (bench/room_rig.py RobotRadio) played on a thread of its own, so that it
    reports its pose on time however long the browser takes to answer."""

    def __init__(self, radio: RobotRadio) -> None:
        self.radio = radio
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="robot-radio", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.005):
            with self.lock:
                self.radio.step()

    def paths_since(self, t: float) -> list:
        with self.lock:
            return self.radio.paths_since(t)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.radio.close()


def until(cond, timeout: float, what: str) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def wait_page(browser: Browser, expression: str, timeout: float, what: str) -> Any:
    """Poll the page until `expression` is truthy."""
    end = time.monotonic() + timeout
    value = None
    while time.monotonic() < end:
        value = browser.js(
            f"(() => {{ try {{ return ({expression}); }} catch (e) {{ return null; }} }})()"
        )
        if value:
            return value
        time.sleep(0.05)
    page = browser.js("document.querySelector('main') && document.querySelector('main').innerText")
    raise AssertionError(f"the page did not show {what} in {timeout} s; it shows: {page!r}")


def listening(gw: Gateway) -> str:
    until(lambda: gw.events("web_listening") or gw.proc.poll() is not None, 60,
          "the live view to listen")  # fmt: skip
    assert gw.proc.poll() is None, Path(gw.log_path).read_text()[-2000:]
    return gw.events("web_listening")[0]["url"]


def robot_marker(shot: np.ndarray, rect: dict) -> tuple[float, float, int]:
    """The centre (x, y) of the magenta disc inside the picture's rectangle, and its area."""
    x0, y0 = int(rect["left"]), int(rect["top"])
    x1, y1 = int(rect["left"] + rect["width"]), int(rect["top"] + rect["height"])
    crop = shot[y0:y1, x0:x1].astype(int)
    b, g, r = crop[..., 0], crop[..., 1], crop[..., 2]
    mask = ((r > 190) & (b > 190) & (g < 90)).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((7, 7), np.uint8))  # the heading line out
    n, _, stats, cents = cv2.connectedComponentsWithStats(mask)
    assert n > 1, "no magenta robot marker in the picture"
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return x0 + cents[k][0], y0 + cents[k][1], int(stats[k, cv2.CC_STAT_AREA])


# -- the whole thing ------------------------------------------------------------------------------
def picture_rect(browser: Browser) -> dict:
    return browser.js("(() => { const e = document.getElementById('view'); "
                      "const r = e.getBoundingClientRect(); return {left: r.left, "
                      "top: r.top, width: r.width, height: r.height, "
                      "natural: e.naturalWidth}; })()")  # fmt: skip


def shot_steady(browser: Browser) -> tuple[np.ndarray, dict]:
    """A screenshot and the picture's rectangle in it: taken again if the layout moved meanwhile
    (an alert banner appearing at the top pushes the picture down)."""
    for _ in range(5):
        rect = picture_rect(browser)
        shot = browser.screenshot()
        if picture_rect(browser) == rect:
            return shot, rect
    raise AssertionError("the page's layout kept moving during five screenshots")


def banner(browser: Browser) -> dict:
    return browser.js("(() => { const b = document.getElementById('alerts'); return {state: "
                      "b.dataset.state, active: b.dataset.active, text: b.innerText, items: "
                      "b.querySelectorAll('#alerts-active li').length, title: "
                      "document.title}; })()")  # fmt: skip


def path_pixels(shot: np.ndarray, rect: dict) -> int:
    """How many pixels of the picture are the path's green."""
    x0, y0 = int(rect["left"]), int(rect["top"])
    crop = shot[y0 : y0 + int(rect["height"]), x0 : x0 + int(rect["width"])].astype(int)
    b, g, r = crop[..., 0], crop[..., 1], crop[..., 2]
    return int(((g > 160) & (r < 100) & (b < 100)).sum())


@pytest.mark.timeout(240)
def test_live_view_in_a_browser(tmp_path: Path, held) -> None:
    from sim_devices.camera.render import Renderer
    from sim_devices.home import Home

    t_start = time.monotonic()
    scen = tmp_path / "quiet.toml"
    scen.write_text(QUIET)
    browser: Browser | None = None
    with Home(str(scen)) as home:
        cfg = make_config(home, tmp_path / "room", "\n[web]\nport = 0\n")
        base_text = cfg.read_text()
        robot = PlayedRobot(RobotRadio(home, tmp_path / "room" / "radio.key"))
        t_config = time.monotonic()
        gw = Gateway(cfg)
        try:
            # -- run 1: this machine only, no token, commands off ---------------------------------
            url = listening(gw)
            t_listen = time.monotonic()
            browser = Browser(tmp_path / "profile")  # it starts while run 1 is checked and ends
            assert url.startswith("http://127.0.0.1:")
            code, body, _ = http(url)
            assert code == 200 and b'id="mission-state"' in body
            code, body, _ = http(url + "api/state")
            assert code == 200 and "mission" in json.loads(body)
            code, body, _ = http(url + "api/call", "POST")
            assert code == 403 and b"allow_commands" in body, body
            assert (
                http(url + "api/home", "POST", bearer(TOKEN))[0] == 403
            )  # a token changes nothing
            assert http(url + "api/call")[0] == 405
            # a page elsewhere that names 127.0.0.1 as its own host (DNS rebinding) gets nothing
            assert http(url + "api/state", headers={"Host": "evil.example"})[0] == 403
            state = sse_until(url + "events", lambda d: d["mission"])  # the first status
            assert state["commands"] is False and state["mission"]["state"] == "AT_BASE"
            # no [alerts]: the document says so (the page in run 2 is shown this very document)
            assert state["alerts"] == {"configured": False, "active": [], "history": []}
            no_alerts_doc = state
            assert not gw.events("request") and not gw.events("request_refused")
            assert gw.stop() == 0
            assert not [e for e in gw.events("mission") if e.get("new") == "TO_BEDSIDE"]
            t_run1 = time.monotonic()

            # -- run 2: every interface, a token, commands on -------------------------------------
            cfg.write_text(base_text.replace("[web]\nport = 0\n", "[web]\nport = 0\nbind = "
                           f'"0.0.0.0"\ntoken = "{TOKEN}"\nallow_commands = true\n') +
                           f"\n[alerts]\nstuck_s = {STUCK_S}\n")  # fmt: skip
            gw = Gateway(cfg)
            browser.attach()
            url = listening(gw)
            t_run2 = time.monotonic()
            for route in ("", "api/state", "api/timeline", "frame.jpg", "events", "index.html"):
                code, _, headers = http(url + route)
                assert code == 401 and headers["WWW-Authenticate"].startswith("Bearer"), route
                assert http(url + route, headers=bearer(TOKEN[:-1] + "?"))[0] == 401, route
            assert http(url + "?token=" + TOKEN)[0] == 200
            assert http(url + "api/state", headers=bearer(TOKEN))[0] == 200
            assert http(url + "api/call", "POST")[0] == 401
            assert http(url + "api/call?token=" + TOKEN, "POST")[0] == 401  # the header only
            assert not gw.events("request")
            # fourteen refusals, one log line: a scanner on the network cannot fill the log
            refused = [e for e in gw.events("web_refused") if e["code"] == 401]
            assert len(refused) == 1 and refused[0]["client"] == "127.0.0.1", refused

            browser.open(url + "?token=" + TOKEN)
            wait_page(browser, "document.getElementById('mission-state').textContent == "
                      "'AT_BASE' && !document.getElementById('commands').hidden && "
                      "document.getElementById('view').naturalWidth > 0 && "
                      "document.querySelectorAll('#links tr[data-up=\"1\"]').length >= 3 && "
                      "document.getElementById('robot').textContent.includes(' s ago')",
                      30, "the mission at the base, three links up, the robot seen")  # fmt: skip
            links = browser.js("[...document.querySelectorAll('#links tr')]"
                               ".map(r => r.dataset.device).join(',')")  # fmt: skip
            assert links == "bedsense,camera,xbee_room", links
            # [alerts] on, none raised: the page says so
            b = wait_page(browser, "document.getElementById('alerts').dataset.state == 'clear'",
                          10, "no alerts")  # fmt: skip
            b = banner(browser)
            assert b["items"] == 0 and "No alerts" in b["text"], b
            # run 1's document (no [alerts]) through the page's own render: "not configured"
            b = browser.js(f"(() => {{ render({json.dumps(no_alerts_doc)}); const b = "
                           "document.getElementById('alerts'); return [b.dataset.state, "
                           "b.innerText]; })()")  # fmt: skip
            assert b[0] == "off" and "Alerts are not configured" in b[1], b
            # a phone: one column, nothing wider than the screen, the picture as wide as it
            browser.viewport(390, 844, mobile=True)
            fits = browser.js(
                "[document.documentElement.scrollWidth, innerWidth, "
                "document.getElementById('view').getBoundingClientRect().width]"
            )
            assert fits[0] <= fits[1] and 300 <= fits[2] <= fits[1], fits
            browser.viewport(*DESKTOP, mobile=False)

            # the page's own button calls the nightstand
            browser.js("document.getElementById('btn-call').click()")
            wait_page(browser, "document.getElementById('mission-state').textContent == "
                      "'TO_BEDSIDE' && document.getElementById('command-outcome').textContent"
                      ".startsWith('accepted')", 10, "TO_BEDSIDE after the call")  # fmt: skip
            req = gw.events("request")
            assert len(req) == 1 and req[0]["what"] == "call", req
            assert req[0]["who"].startswith("the live view (127.0.0.1)")
            assert any(e.get("new") == "TO_BEDSIDE" for e in gw.events("mission"))
            # the plan is made, sent to the robot, and drawn
            until(lambda: robot.paths_since(t_run1), 15, "the path at the robot")
            wait_page(browser, "document.getElementById('mission-more').textContent"
                      ".includes('path ')", 10, "the path's id")  # fmt: skip
            frame = browser.js("document.getElementById('view').dataset.frame")
            wait_page(browser, f"document.getElementById('view').dataset.frame > {frame}",
                      5, "a picture drawn after the path")  # fmt: skip

            # the screenshot: the robot's marker where the emulator's truth has it
            shot, rect = shot_steady(browser)
            cv2.imwrite(str(tmp_path / "live-view.png"), shot)
            truth = json.loads(http(home.control.url + "/truth")[1])["robot"]
            camera = Renderer(home.scenario.room, seed=home.scenario.seed)  # the emulator's own
            (u, v), = camera.to_px(np.array([[truth["x"], truth["y"]]]))  # fmt: skip
            k = rect["width"] / rect["natural"]
            want = (rect["left"] + u * k, rect["top"] + v * k)
            cx, cy, area = robot_marker(shot, rect)
            miss = float(np.hypot(cx - want[0], cy - want[1]))
            green = path_pixels(shot, rect)
            print(f"\nrobot marker at ({cx:.0f}, {cy:.0f}) px, the truth at ({want[0]:.0f}, "
                  f"{want[1]:.0f}): {miss:.1f} px apart ({area} px of marker); {green} px of "
                  "path")  # fmt: skip
            assert area > 150, area
            held("live view: the robot's marker from the truth", miss, "<=", 3.0, "px")
            assert green > 200, green

            # -- the robot never gets anywhere: stuck, at the top of the page ---------------------
            t_alert = time.monotonic()
            wait_page(browser, "document.getElementById('alerts').dataset.active == "
                      "'robot_stuck'", STUCK_S + 25, "the robot_stuck alert")  # fmt: skip
            t_raised = time.monotonic()
            b = banner(browser)
            assert b["state"] == "raised" and b["items"] == 1, b
            assert "Nightstand stuck" in b["text"] and "TO_BEDSIDE with no progress" in b["text"]
            assert "since " in b["text"] and b["title"].startswith("⚠ Nightstand stuck"), b
            raised = gw.events("alert")
            assert [e["alert"] for e in raised] == ["robot_stuck"], raised
            doc = json.loads(http(url + "api/state", headers=bearer(TOKEN))[1])["alerts"]
            streamed = sse_until(url + "events?token=" + TOKEN, lambda d: d["alerts"]["active"])
            assert streamed["alerts"]["active"][0]["alert"] == "robot_stuck", streamed["alerts"]
            (active,) = doc["active"]
            assert active["alert"] == "robot_stuck" and active["reason"] == raised[0]["reason"]
            # since: when the trip began, not when it was raised
            assert active["raised"] - active["since"] >= STUCK_S - 0.5, active
            cv2.imwrite(str(tmp_path / "live-view-alert.png"), browser.screenshot())
            assert any(d["event"] == "alert" for d in json.loads(http(
                url + "api/state", headers=bearer(TOKEN))[1])["decisions"])  # fmt: skip
            # on a phone: the banner is the first thing, red, and fits the screen
            browser.viewport(390, 844, mobile=True)
            box = browser.js(
                "(() => { const li = document.querySelector('#alerts-active li'); "
                "const r = li.getBoundingClientRect(); return [r.top, r.right, "
                "innerWidth, getComputedStyle(li).backgroundColor, document."
                "getElementById('view-card').getBoundingClientRect().top]; })()"
            )
            assert box[0] < 120 and box[1] <= box[2] and box[0] < box[4], box
            assert box[3] == "rgb(229, 72, 77)", box  # --bad
            cv2.imwrite(str(tmp_path / "live-view-phone-alert.png"), browser.screenshot())
            browser.viewport(*DESKTOP, mobile=False)

            code, body, _ = http(url + "api/home", "POST", bearer(TOKEN))
            assert code == 200 and json.loads(body)["outcome"].startswith("accepted"), body
            wait_page(browser, "document.getElementById('mission-state').textContent == "
                      "'TO_BASE'", 10, "TO_BASE after send-home")  # fmt: skip
            # a new trip: the alert clears and leaves the banner, its history stays
            wait_page(browser, "document.getElementById('alerts').dataset.state == 'clear'",
                      10, "the alert cleared")  # fmt: skip
            b = banner(browser)
            assert b["items"] == 0 and "No alerts" in b["text"], b
            assert not b["title"].startswith("⚠"), b
            history = browser.js("document.querySelector('#alerts-history ol').textContent")
            assert "Nightstand stuck cleared" in history and "a new trip: TO_BASE" in history
            assert "Nightstand stuck raised" in history, history
            listed = browser.js("document.getElementById('decisions').innerText")
            assert "alert_cleared: Nightstand stuck" in listed, listed
            assert "alert: Nightstand stuck" in listed, listed
            cleared = gw.events("alert_cleared")
            assert [e["alert"] for e in cleared] == ["robot_stuck"], cleared
            t_cleared = time.monotonic()
            code, body, _ = http(url + "api/home", "POST", bearer(TOKEN))
            assert code == 409 and "already TO_BASE" in json.loads(body)["outcome"], body
            poses = browser.js("document.getElementById('bed-timeline').dataset.poses")
            assert poses and browser.js("document.querySelectorAll('#bed-timeline rect').length")
            print(
                f"bed timeline: {poses}; home and state files {t_config - t_start:.1f} s, "
                f"run 1 listening {t_listen - t_config:.1f} s later, done {t_run1 - t_start:.1f}"
                f" s after the start; run 2 listening {t_run2 - t_run1:.1f} s later, done "
                f"{time.monotonic() - t_run1:.1f} s later; the stuck alert shown "
                f"{t_raised - t_alert:.1f} s after the screenshot, cleared "
                f"{t_cleared - t_raised:.1f} s after"
            )
            assert gw.stop() == 0
            status = json.loads((tmp_path / "room" / "state" / "status.json").read_text())
            assert status["sections"]["web"] == {"url": url, "token": True, "commands": True}
        finally:
            gw.stop()
            robot.close()
            if browser is not None:
                browser.close()
