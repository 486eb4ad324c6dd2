"""A real Mosquitto for the MQTT bridge's tests and benchmark (tests/test_mqtt.py, bench/mqtt.py):
on 127.0.0.1 on a free port, with a password file made by `mosquitto_passwd`, an ACL, and no
persistence; a recording paho client; and a stand-in for what the bridge needs of a RoomGateway.
"""

from __future__ import annotations

import getpass
import json
import logging
import os
import shutil
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import paho.mqtt.client as paho


class MissingTool(AssertionError):
    """A tool the tests need is not installed: a failure, never a skip."""


INSTALL = "apt-get install mosquitto"
USERS = {"room-a": "pw-a-1234", "room-b": "pw-b-5678", "carer": "pw-carer-9"}
ACL = """\
# anonymous clients: nothing at all (no line before the first user)
user room-a
topic readwrite nightstand/a/#
topic write homeassistant/+/nightstand_a/+/config
user room-b
topic readwrite nightstand/b/#
topic write homeassistant/+/nightstand_b/+/config
user carer
topic read nightstand/#
topic read homeassistant/#
topic write nightstand/+/command/+
"""


def tool(name: str) -> str:
    found = shutil.which(name) or next(
        (p for p in (f"/usr/sbin/{name}", f"/usr/bin/{name}") if os.access(p, os.X_OK)), None
    )
    if not found:
        raise MissingTool(
            f"{name} not found: the MQTT tests and bench need Debian's broker: {INSTALL}"
        )
    return found


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Broker:
    """Mosquitto on 127.0.0.1:port: a password file made by mosquitto_passwd, the ACL above, no
    persistence (a restart forgets every retained message: what comes back was published
    again)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.port = free_port()
        pw = folder / "passwd"
        for i, (user, password) in enumerate(USERS.items()):
            args = [tool("mosquitto_passwd"), "-b"] + (["-c"] if i == 0 else [])
            subprocess.run(args + [str(pw), user, password], check=True, timeout=20,
                           capture_output=True)  # fmt: skip
        (folder / "acl").write_text(ACL)
        self.conf = folder / "mosquitto.conf"
        self.conf.write_text(
            f"listener {self.port} 127.0.0.1\nallow_anonymous true\npassword_file {pw}\n"
            f"acl_file {folder / 'acl'}\npersistence false\nuser {getpass.getuser()}\n"
            "log_type error\nlog_type warning\nlog_type notice\n"
        )
        self.proc: subprocess.Popen | None = None
        self.runs = 0

    def start(self) -> None:
        self.runs += 1
        self._log = open(self.folder / f"mosquitto-{self.runs}.log", "w")
        self.proc = subprocess.Popen([tool("mosquitto"), "-c", str(self.conf)],
                                     stdout=self._log, stderr=subprocess.STDOUT)  # fmt: skip
        end = time.monotonic() + 10
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise AssertionError(f"mosquitto exited: {self.log_text()}")
            try:
                socket.create_connection(("127.0.0.1", self.port), 0.2).close()
                return
            except OSError:
                time.sleep(0.05)
        raise AssertionError(f"mosquitto did not listen on {self.port}: {self.log_text()}")

    def log_text(self) -> str:
        return (self.folder / f"mosquitto-{self.runs}.log").read_text()[-2000:]

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)
        self.proc = None
        if getattr(self, "_log", None):
            self._log.close()


class Client:
    """A paho client that records what it receives: (topic, payload, retained, monotonic)."""

    def __init__(self, port: int, user: str | None = None, password: str | None = None) -> None:
        self.msgs: list[tuple[str, str, bool, float]] = []
        self.lock = threading.Lock()
        self.connack: Any = None
        self.c = paho.Client(paho.CallbackAPIVersion.VERSION2, protocol=paho.MQTTv311)
        if user is not None:
            self.c.username_pw_set(user, password)
        self.c.on_connect = self._on_connect
        self.c.on_message = self._on_message
        self.subs: list[str] = []
        self.c.connect("127.0.0.1", port, keepalive=30)
        self.c.loop_start()

    def _on_connect(self, c, userdata, flags, reason, props) -> None:
        self.connack = reason
        if not reason.is_failure:
            for t in self.subs:
                c.subscribe(t, 1)

    def _on_message(self, c, userdata, msg) -> None:
        with self.lock:
            self.msgs.append((msg.topic, msg.payload.decode(), bool(msg.retain), time.monotonic()))

    def subscribe(self, topic: str) -> None:
        self.subs.append(topic)
        self.c.subscribe(topic, 1)

    def publish(self, topic: str, payload: str, retain: bool = False) -> None:
        self.c.publish(topic, payload, qos=1, retain=retain).wait_for_publish(5)

    def got(self, prefix: str = "", since: float = 0.0) -> list[tuple[str, str, bool, float]]:
        with self.lock:
            return [m for m in self.msgs if m[0].startswith(prefix) and m[3] >= since]

    def last(self, topic: str) -> Any:
        m = [p for t, p, _, _ in self.got(topic) if t == topic]
        return json.loads(m[-1]) if m and m[-1].startswith("{") else (m[-1] if m else None)

    def close(self) -> None:
        self.c.disconnect()
        self.c.loop_stop()


class StandIn:
    """What the bridge needs of a RoomGateway: its log, its clock, and `request` (here, one that
    takes `busy_s` to answer, as a loop busy with a plan would)."""

    def __init__(self, busy_s: float = 0.0) -> None:
        self.log = logging.getLogger("test.mqtt")
        self.clock = time.monotonic
        self.busy_s = busy_s
        self.requests: list[tuple[str, str, float]] = []

    def request(self, what: str, who: str, timeout: float) -> str:
        self.requests.append((what, who, timeout))
        time.sleep(self.busy_s)
        return "accepted: TO_BEDSIDE (the care home (MQTT) asked for it)"
