"""`[mqtt]`: the room gateway on a care home's MQTT broker, for Home Assistant and the like.

One bridge per room gateway (paho-mqtt; its network loop on paho's own thread, `loop_start`):
- Home Assistant MQTT discovery, retained, under `<discovery_prefix>/<component>/nightstand_<room>/
  <object>/config`: binary sensors (in bed, sat up, the alerts of host/room/alerts.py), sensors
  (bed pose, mission state, robot link, board faults), an `event` entity for the alerts and, only
  when commands are allowed, two buttons (call the nightstand, send it home);
- the room's state as one retained JSON document on `<base_topic>/<room>/state`, published when
  it changes (at most every STATE_MIN_INTERVAL_S); alerts as events on `<base_topic>/<room>/event`;
- availability on `<base_topic>/<room>/availability`: `online` on every connect, `offline` as the
  last will (the broker says it when the gateway vanishes) and at a clean stop;
- on every (re)connect, discovery and the latest state again (a broker restarted without
  persistence has forgotten them); paho reconnects with a doubling delay up to reconnect_max_s.

Commands (`<base_topic>/<room>/command/call|home`, payload `PRESS`, as Home Assistant's button
sends it) are taken only when the config allows them, and then only with broker credentials:
who may publish to those topics is the broker's ACL's business, and an anonymous bridge would
make that ACL the only lock.  A command is never carried out late: one the broker kept (retained),
one from an earlier connection, one older than command_max_age_s (by its `at` when it carries
one, and by the time it waited here), or one the gateway's loop does not take in what is left of
that time is dropped with its reason on `<base_topic>/<room>/result` and in the log.  The session
is clean (nothing queued for us while we were away is delivered later).

The tap's methods run on the reactor's loop and never wait: a publish only queues the packet for
paho's thread.  A command is carried out from a small thread of its own, since
`RoomGateway.request` waits for the loop.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import re
import socket
import stat
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from host import logs
from host.config import ConfigError
from host.pose import UPRIGHT
from host.room.alerts import ALERT_TITLES, ALERTS
from host.room.taps import RoomTap

COMMANDS = {"call": "Call the nightstand", "home": "Send the nightstand home"}
PAYLOAD_PRESS = "PRESS"
ONLINE, OFFLINE = "online", "offline"
ROOM_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,31}$")
TOPIC_PART = re.compile(r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$")
QUEUED_MAX = 200  # packets paho may hold for a slow broker before a publish is refused
COMMAND_QUEUE = 4  # commands waiting for the command thread; more are refused as busy
STATE_MIN_INTERVAL_S = 0.2  # the state is published on change, at most this often
CLOSE_WAIT_S = 1.0  # at shutdown: how long `offline` may take to reach the broker
FUTURE_SKEW_S = 2.0  # a command's `at` this far ahead of our wall clock is refused too
WHO = "the care home (MQTT)"


@dataclass(frozen=True)
class MqttSettings:
    host: str
    port: int
    room: str
    name: str
    base_topic: str = "nightstand"
    discovery_prefix: str = "homeassistant"
    username: str | None = None
    password: str | None = field(default=None, repr=False)  # never in a log line
    tls: bool = False
    ca_file: str | None = None
    cert_file: str | None = None
    key_file: str | None = None
    keepalive_s: int = 30
    reconnect_max_s: int = 30
    commands: bool = False
    command_max_age_s: float = 3.0

    @property
    def node(self) -> str:
        return f"nightstand_{self.room}"

    def topic(self, leaf: str) -> str:
        return f"{self.base_topic}/{self.room}/{leaf}"

    def config_topic(self, component: str, obj: str) -> str:
        return f"{self.discovery_prefix}/{component}/{self.node}/{obj}/config"


# -- the config ---------------------------------------------------------------------------------
def read_password(path: str) -> str:
    """The broker password: the first line of a file only its owner can read (like the radio
    key); ConfigError with the fix otherwise."""
    try:
        st = os.stat(path)
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except FileNotFoundError:
        raise ConfigError(f"MQTT password file {path} not found: write the broker password "
                          f"into it and run: chmod 600 {path}") from None  # fmt: skip
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read MQTT password file {path}: {e}") from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(
            f"MQTT password file {path} can be read by other users (mode "
            f"{stat.S_IMODE(st.st_mode):04o}): anyone who reads it can command the robot; run: "
            f"chmod 600 {path}"
        )
    lines = text.splitlines()
    if not lines or not lines[0]:
        raise ConfigError(f"MQTT password file {path} is empty: the password goes on its first "
                          "line")  # fmt: skip
    return lines[0]


def _readable(sec: Any, option: str) -> str | None:
    if not sec.has(option):
        return None
    path = sec.getpath(option)
    if not os.path.isfile(path):
        raise sec.error(option, path, "must be a file that exists (PEM)")
    return path


def _check_tls(ca: str | None, cert: str | None, key: str | None) -> None:
    """Load the PEM files as the connection will (so `room check` finds a bad one)."""
    import ssl

    try:
        ctx = ssl.create_default_context(cafile=ca)
    except (ssl.SSLError, OSError) as e:
        raise ConfigError(f"[mqtt] ca_file {ca}: not a CA certificate in PEM ({e})") from None
    if cert is not None:
        try:
            ctx.load_cert_chain(cert, key)
        except (ssl.SSLError, OSError) as e:
            why = f"not a certificate and its key in PEM, or they do not match ({e})"
            raise ConfigError(f"[mqtt] cert_file {cert} with key_file {key}: {why}") from None


def read_settings(sec: Any) -> MqttSettings:
    """Every [mqtt] option, range-checked (host/config.py Section)."""
    host = sec.get("host", what="the broker's host name or address")
    if not host or any(c.isspace() for c in host) or "/" in host:
        raise sec.error("host", host, "must be a host name or address (no scheme, no path)")
    room = sec.get("room", what='this room\'s id (a-z, 0-9, _ or -), e.g. "room-12"')
    if not ROOM_ID.match(room):
        raise sec.error("room", room, "must be 1 to 32 of a-z, 0-9, _ and -, starting with a "
                        "letter or digit (it goes into topics and entity ids)")  # fmt: skip
    base = sec.get("base_topic", "nightstand")
    prefix = sec.get("discovery_prefix", "homeassistant")
    for option, value in (("base_topic", base), ("discovery_prefix", prefix)):
        if not TOPIC_PART.match(value):
            raise sec.error(option, value, "must be topic levels of A-Z, a-z, 0-9, _ and - "
                            "joined by /, with no wildcard (+, #)")  # fmt: skip
    tls = sec.getboolean("tls", False)
    ca, cert, key = (
        _readable(sec, "ca_file"),
        _readable(sec, "cert_file"),
        _readable(sec, "key_file"),
    )
    for option, value in (("ca_file", ca), ("cert_file", cert), ("key_file", key)):
        if value is not None and not tls:
            raise sec.error(option, value, "is only used with tls = true")
    if (cert is None) != (key is None):
        which = "key_file" if cert is not None else "cert_file"
        raise ConfigError(f"[mqtt]: cert_file and key_file go together (the client certificate "
                          f"and its key): {which} is missing")  # fmt: skip
    if tls:
        _check_tls(ca, cert, key)
    port = sec.getint("port", 8883 if tls else 1883, minval=1, maxval=65535)
    username = sec.get("username", None) if sec.has("username") else None
    password = None
    if sec.has("password_file"):
        if username is None:
            raise sec.error("password_file", sec.get("password_file"),
                            "needs username (the broker's user for this gateway)")  # fmt: skip
        password = read_password(sec.getpath("password_file"))
    elif username is not None:
        raise sec.error("username", username, "needs password_file (a file with the password, "
                        "mode 0600)")  # fmt: skip
    commands = sec.getboolean("commands", False)
    if commands and username is None:
        raise sec.error("commands", True, "needs the broker's authentication: set username and "
                        "password_file, and give only the care home's users write access to "
                        f"{base}/{room}/command/# in the broker's ACL")  # fmt: skip
    if not sec.config.has_section("alerts"):
        raise ConfigError(
            "[mqtt] publishes the room's alerts: add an [alerts] section (its "
            "defaults are fine; `nightstand room init` writes it commented)"
        )
    return MqttSettings(
        host=host, port=port, room=room, name=sec.get("name", f"Room {room}"), base_topic=base,
        discovery_prefix=prefix, username=username, password=password, tls=tls, ca_file=ca,
        cert_file=cert, key_file=key,
        keepalive_s=sec.getint("keepalive_s", 30, minval=5, maxval=600),
        reconnect_max_s=sec.getint("reconnect_max_s", 30, minval=1, maxval=600),
        commands=commands,
        command_max_age_s=sec.getfloat("command_max_age_s", 3.0, minval=0.5, maxval=30.0),
    )  # fmt: skip


# -- what is published (pure) -----------------------------------------------------------------
def discovery(s: MqttSettings, version: str = "") -> dict[str, str]:
    """Home Assistant discovery: config topic -> JSON payload ("" removes an entity: the buttons
    of a config that no longer allows commands)."""
    state, avail = s.topic("state"), s.topic("availability")
    device = {
        "identifiers": [s.node],
        "name": f"Nightstand {s.name}",
        "manufacturer": "Nightstand",
        "model": "room gateway",
        "sw_version": version,
    }
    common = {"availability_topic": avail, "payload_available": ONLINE,
              "payload_not_available": OFFLINE, "device": device,
              "origin": {"name": "nightstand", "sw_version": version}}  # fmt: skip

    def entity(obj: str, name: str, **kw: Any) -> dict:
        return {"name": name, "unique_id": f"{s.node}_{obj}", **common, **kw}

    def flag(key: str) -> str:
        return "{{ 'ON' if value_json." + key + " else 'OFF' }}"  # Jinja, for Home Assistant

    out: dict[str, Any] = {}
    binary = [("in_bed", "In bed", flag("in_bed"), "occupancy"),
              ("sat_up", "Sat up", flag("sat_up"), None)]  # fmt: skip
    binary += [(a, ALERT_TITLES[a], flag(f"alerts.{a}"), "problem") for a in ALERTS]
    for obj, name, tmpl, dc in binary:
        e = entity(obj, name, state_topic=state, value_template=tmpl, payload_on="ON",
                   payload_off="OFF")  # fmt: skip
        if dc:
            e["device_class"] = dc
        out[s.config_topic("binary_sensor", obj)] = e
    sensors = [("bed_pose", "Bed pose", "bed_pose", "mdi:bed"),
               ("mission", "Mission", "mission", "mdi:robot"),
               ("robot_link", "Robot link", "robot_link", "mdi:access-point-network"),
               ("board_faults", "Board faults", "board_faults", "mdi:alert")]  # fmt: skip
    for obj, name, key, icon in sensors:
        e = entity(obj, name, state_topic=state, value_template="{{ value_json." + key + " }}",
                   icon=icon)  # fmt: skip
        if obj == "mission":
            e["json_attributes_topic"] = state
        out[s.config_topic("sensor", obj)] = e
    kinds = [a for a in ALERTS] + [f"{a}_cleared" for a in ALERTS]
    out[s.config_topic("event", "alerts")] = entity("alerts", "Alerts",
                                                    state_topic=s.topic("event"),
                                                    event_types=kinds)  # fmt: skip
    for what, name in COMMANDS.items():
        topic = s.config_topic("button", what)
        out[topic] = (entity(what, name, command_topic=s.topic(f"command/{what}"),
                             payload_press=PAYLOAD_PRESS) if s.commands else "")  # fmt: skip
    return {t: (json.dumps(p, sort_keys=True) if p != "" else "") for t, p in out.items()}


def room_state(sections: dict[str, dict], alerts: dict[str, bool], faults: dict[str, str]) -> dict:
    """The state document from the gateway's status sections (only what changes rarely: it is
    published on every change)."""
    bed = sections.get("bed", {})
    mission = sections.get("mission", {})
    devices = sections.get("devices", {})
    link = devices.get("xbee_room", {})
    pose = bed.get("pose", "unknown")
    in_bed = bool(bed.get("in_bed", False))
    board = devices.get("bedsense", {})
    all_faults = dict(faults)
    if board and not board.get("connected", False):
        all_faults["bed board"] = f"{board.get('state') or 'down'}" + (
            f" ({board['reason']})" if board.get("reason") else "")  # fmt: skip
    return {
        "in_bed": in_bed,
        "sat_up": in_bed and pose in UPRIGHT,
        "bed_pose": pose,
        "bed_side": bed.get("side", "-"),
        "mission": mission.get("state", "unknown"),
        "mission_why": mission.get("why", "-"),
        "target": mission.get("target", "-"),
        "robot_link": link.get("state", "unknown"),
        "robot_link_why": link.get("reason", ""),
        "board_faults": "; ".join(f"{k}: {v}" for k, v in sorted(all_faults.items())) or "none",
        "alerts": {a: bool(alerts.get(a, False)) for a in ALERTS},
    }


def command_refusal(what: str, payload: bytes, retained: bool, epoch: int, epoch_now: int,
                    connected: bool, waited_s: float, max_age_s: float,
                    wall_now: float) -> str:  # fmt: skip
    """Why a command must not be carried out ("" when it may): never late, never replayed."""
    if what not in COMMANDS:
        return f"unknown command {what!r} (known: {', '.join(COMMANDS)})"
    if retained:
        return "a retained command (kept by the broker from earlier): never carried out"
    if not connected or epoch != epoch_now:
        return "the connection it came on has gone: a command from before is never carried out"
    if waited_s > max_age_s:
        return f"waited {waited_s:.1f} s here (more than {max_age_s:g} s): too late"
    text = payload.decode("utf-8", "replace").strip()
    if text == PAYLOAD_PRESS:
        return ""
    try:
        doc = json.loads(text)
    except ValueError:
        doc = None
    at = doc.get("at") if isinstance(doc, dict) else None
    if isinstance(at, bool) or not isinstance(at, (int, float)) or not math.isfinite(at):
        return f'payload must be {PAYLOAD_PRESS} or {{"at": <unix time in s>}}, not {text[:40]!r}'
    age = wall_now - at
    if age > max_age_s:
        return f"sent {age:.1f} s ago (more than {max_age_s:g} s): too late"
    if age < -FUTURE_SKEW_S:
        return f"sent {-age:.1f} s in the future: the sender's clock is wrong"
    return ""


# -- the bridge ---------------------------------------------------------------------------------
@dataclass
class _Command:
    what: str
    payload: bytes
    retained: bool
    epoch: int
    arrived: float


class MqttTap(RoomTap):
    name = "mqtt"

    def __init__(self, settings: MqttSettings, gateway: Any) -> None:
        import paho.mqtt.client as paho

        self.s = settings
        self.gateway = gateway
        self.log = gateway.log
        self.clock = gateway.clock
        self._lock = threading.Lock()  # the fields below, between the loop and paho's thread
        self.connected = False
        self.epoch = 0  # one more at each connect and disconnect
        self.connects = 0
        self._state: dict | None = None
        self._state_json = ""  # the last published, for a reconnect
        self._dirty = False  # a change not published yet
        self._state_at = -math.inf
        self._alerts: dict[str, bool] = {}
        self._faults: dict[str, str] = {}
        self._said = ""  # the last connection trouble logged (each distinct one once)
        self._shown: dict | None = None
        self._commands: queue.Queue[_Command | None] = queue.Queue(COMMAND_QUEUE)
        self._worker: threading.Thread | None = None
        self._closing = False
        self.discovery = discovery(settings, _version())
        s = settings
        c = paho.Client(paho.CallbackAPIVersion.VERSION2,
                        client_id=f"nightstand-{s.room}-{os.getpid()}",
                        protocol=paho.MQTTv311, clean_session=True)  # fmt: skip
        if s.username is not None:
            c.username_pw_set(s.username, s.password)
        if s.tls:
            c.tls_set(ca_certs=s.ca_file, certfile=s.cert_file, keyfile=s.key_file)
        c.will_set(s.topic("availability"), OFFLINE, qos=1, retain=True)
        c.reconnect_delay_set(1, s.reconnect_max_s)
        c.max_queued_messages_set(QUEUED_MAX)
        c.on_connect = self._guarded(self._on_connect)
        c.on_connect_fail = self._guarded(self._on_connect_fail)
        c.on_disconnect = self._guarded(self._on_disconnect)
        c.on_message = self._guarded(self._on_message)
        self.client = c

    # -- the tap (on the loop) --------------------------------------------------------------------
    def start(self, gateway: Any) -> None:
        self.gateway = gateway
        s = self.s
        if s.username is not None and not s.tls and not _loopback(s.host):
            logs.event(self.log, "mqtt_plaintext", level=logging.WARNING, host=s.host,
                       reason="the broker password goes over the network unencrypted: set "
                       "tls = true in [mqtt]")  # fmt: skip
        self._worker = threading.Thread(target=self._command_loop, name="mqtt commands",
                                        daemon=True)  # fmt: skip
        self._worker.start()
        # connect_async: no DNS, no socket here; paho's thread connects, and retries
        self.client.connect_async(s.host, s.port, keepalive=s.keepalive_s)
        self.client.loop_start()

    def status(self, sections: dict[str, dict], now: float) -> None:
        self._show()
        if sections.get("mission", {}).get("state") != "FAULT":
            self._faults.pop("nightstand board", None)  # a person has reset it
        state = room_state(sections, self._alerts, self._faults)
        if state != self._state:
            self._state = state
            self._dirty = True
        # At most one state message per STATE_MIN_INTERVAL_S: a flapping field cannot flood the
        # broker, and paho's thread (woken by each publish) rarely takes the GIL from the loop.
        if not self._dirty or now - self._state_at < STATE_MIN_INTERVAL_S:
            return
        with self._lock:
            self._state_json = json.dumps(state, sort_keys=True)
            sent = not self.connected or self._publish(self.s.topic("state"), self._state_json,
                                                       retain=True) is not None  # fmt: skip
        self._dirty = not sent  # lost in a disconnect not seen yet: the connect sends it
        self._state_at = now

    def _show(self) -> None:
        """The bridge's link on `nightstand room status` (a section of the status file)."""
        shown = {"broker": f"{self.s.host}:{self.s.port}", "room": self.s.room,
                 "connected": self.connected, "connects": self.connects,
                 "commands": "allowed" if self.s.commands else "off"}  # fmt: skip
        if shown != self._shown:
            self._shown = shown
            svc = getattr(self.gateway, "svc", None)
            if svc is not None:
                svc.status.section("mqtt", shown)

    def decision(self, log: Any, now: float) -> None:
        f = log.fields
        if log.event in ("alert", "alert_cleared"):
            name = f.get("alert", "")
            raised = log.event == "alert"
            self._alerts[name] = raised
            doc = {
                "event_type": name if raised else f"{name}_cleared",
                "alert": name,
                "raised": raised,
                "title": f.get("title", ""),
                "reason": log.reason,
                "at": time.time(),
                **{k: v for k, v in f.items() if k not in ("alert", "title")},
            }
            with self._lock:
                if self.connected:  # an event is news: not kept for a later connection
                    self._publish(self.s.topic("event"), json.dumps(doc, sort_keys=True))
        elif log.event == "nightstand_event" and f.get("what") == "BOARD_FAULT":
            self._faults["nightstand board"] = f"{f.get('cause')} (value {f.get('value')})"

    def close(self) -> None:
        self._closing = True
        try:
            self._commands.put_nowait(None)
        except queue.Full:
            pass
        with self._lock:
            info = None
            if self.connected:
                info = self._publish(self.s.topic("availability"), OFFLINE, retain=True)
        if info is not None:
            try:
                info.wait_for_publish(CLOSE_WAIT_S)
            except (RuntimeError, ValueError):
                pass  # not sent: the last will says offline instead
        self.client.disconnect()
        self.client.loop_stop()
        if self._worker is not None:
            self._worker.join(CLOSE_WAIT_S)

    # -- paho's thread ----------------------------------------------------------------------------
    def _guarded(self, fn: Any) -> Any:
        """A callback whose bug is logged: raised on paho's thread, it would end the bridge."""

        def call(*args: Any) -> None:
            try:
                fn(*args)
            except Exception as e:
                logs.event(self.log, "mqtt_callback_failed", level=logging.ERROR,
                           reason=f"{fn.__name__} raised {e!r}")  # fmt: skip

        return call

    def _publish(self, topic: str, payload: str, retain: bool = False) -> Any:
        """Queue one message for paho's thread (with self._lock held: never waits).

        QoS 0: a message the connection lost is not kept for the next one, where paho would send
        it after what on_connect published (an old state retained over the new).  Every
        connect publishes everything again instead."""
        info = self.client.publish(topic, payload, qos=0, retain=retain)
        return info if info.rc == 0 else None

    def _on_connect(self, client: Any, userdata: Any, flags: Any, reason: Any,
                    properties: Any) -> None:  # fmt: skip
        if reason.is_failure:
            self._say("mqtt_refused", f"the broker refused the connection: {reason}"
                      + (" (check username and password_file in [mqtt], and the broker's "
                         "password file)" if "authori" in str(reason).lower() or
                         "password" in str(reason).lower() else ""))  # fmt: skip
            return
        with self._lock:
            self.connected = True
            self.epoch += 1
            self.connects += 1
            self._publish(self.s.topic("availability"), ONLINE, retain=True)
            for topic, payload in self.discovery.items():
                self._publish(topic, payload, retain=True)
            if self._state_json:
                self._publish(self.s.topic("state"), self._state_json, retain=True)
            if self.s.commands:
                client.subscribe([(self.s.topic(f"command/{w}"), 1) for w in COMMANDS])
            again = self.connects > 1
        self._said = ""
        logs.event(self.log, "mqtt_connected", host=self.s.host, port=self.s.port,
                   room=self.s.room, discovery=len(self.discovery), commands=self.s.commands,
                   reason="reconnected: discovery and state published again" if again
                   else "connected: discovery and state published")  # fmt: skip

    def _on_connect_fail(self, client: Any, userdata: Any) -> None:
        self._say("mqtt_unreachable", f"cannot reach the broker at {self.s.host}:{self.s.port}; "
                  f"trying again (at most every {self.s.reconnect_max_s} s)")  # fmt: skip

    def _on_disconnect(self, client: Any, userdata: Any, flags: Any, reason: Any,
                       properties: Any) -> None:  # fmt: skip
        with self._lock:
            was = self.connected
            self.connected = False
            self.epoch += 1
        if was:
            logs.event(self.log, "mqtt_disconnected", level=logging.WARNING, host=self.s.host,
                       reason=f"{reason}; commands are refused until it is back"
                       if not self._closing else "the gateway stops")  # fmt: skip

    def _say(self, event: str, reason: str) -> None:
        if reason != self._said:
            self._said = reason
            logs.event(self.log, event, level=logging.WARNING, reason=reason, host=self.s.host)

    def _on_message(self, client: Any, userdata: Any, msg: Any) -> None:
        if not msg.payload:
            return  # how a retained message is cleared off the broker: not a command
        prefix = self.s.topic("command/")
        what = msg.topic[len(prefix) :] if msg.topic.startswith(prefix) else msg.topic
        with self._lock:
            epoch = self.epoch
        cmd = _Command(what, bytes(msg.payload), bool(msg.retain), epoch, self.clock())
        try:
            self._commands.put_nowait(cmd)
        except queue.Full:
            self._answer(cmd, "refused: busy with earlier commands")

    # -- the command thread -----------------------------------------------------------------------
    def _command_loop(self) -> None:
        while not self._closing:
            try:
                cmd = self._commands.get(timeout=0.5)
            except queue.Empty:
                continue
            if cmd is None:
                return
            with self._lock:
                connected, epoch = self.connected, self.epoch
            waited = self.clock() - cmd.arrived
            why = command_refusal(cmd.what, cmd.payload, cmd.retained, cmd.epoch, epoch,
                                  connected, waited, self.s.command_max_age_s,
                                  time.time())  # fmt: skip
            if why:
                self._answer(cmd, "not carried out: " + why)
                continue
            left = self.s.command_max_age_s - waited
            try:
                outcome = self.gateway.request(cmd.what, WHO, timeout=left)
            except Exception as e:  # the gateway's bug must not end the command thread
                outcome = f"not carried out: {e!r}"
            self._answer(cmd, outcome)

    def _answer(self, cmd: _Command, outcome: str) -> None:
        ok = outcome.startswith("accepted")
        logs.event(self.log, "mqtt_command", level=logging.INFO if ok else logging.WARNING,
                   reason=outcome, what=cmd.what, retained=cmd.retained)  # fmt: skip
        doc = {"command": cmd.what, "outcome": outcome, "accepted": ok, "at": time.time()}
        with self._lock:
            if self.connected:
                self._publish(self.s.topic("result"), json.dumps(doc, sort_keys=True))


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return socket.inet_pton(socket.AF_INET, host)[0] == 127
    except OSError:
        return host == "::1"


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("nightstand")
    except Exception:
        return ""


def make_tap(settings: MqttSettings, gateway: Any) -> MqttTap:
    return MqttTap(settings, gateway)
