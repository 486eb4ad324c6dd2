"""The care home over MQTT (host/room/mqtt.py): a real Mosquitto on 127.0.0.1 with a password
file and an ACL, and two real `nightstand room run` processes on two emulated homes publishing
to it.

The night, in order: a command left retained on the broker before the gateways start is never
carried out; both rooms' discovery, availability and state reach the care home's subscriber; a
client without credentials reads nothing and commands nothing, a wrong password is refused; the
care home's command calls room A's nightstand (TO_BEDSIDE, a path at its robot) and room B does
not move; the robot that never moves is reported stuck; it is sent home; the broker is stopped
and started again: both gateways reconnect and publish discovery and state again, and no robot
is sent anything while the broker is away; a clean stop says `offline`, a killed gateway's last
will says it too.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import paho.mqtt.client as paho
import pytest

from bench.mqtt_rig import USERS, Broker, Client, StandIn
from bench.room_rig import Gateway, RobotRadio, make_config
from host.config import ConfigError, loads
from host.radio.telemetry import FLAG_ARRIVED
from host.room.alerts import ALERTS
from host.room.mqtt import command_refusal, discovery, read_settings

pytestmark = pytest.mark.timeout(240)  # two homes and two gateways on a loaded 2-core machine
QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'
# a room's discovery: 6 binary sensors, 4 sensors, the alerts' event entity, 2 buttons
DISCOVERY = 13
RUNNING: list[Gateway] = []  # the gateways expected to be running (a crash fails at once)


def pump(robots: list[RobotRadio], cond, timeout: float, what: str) -> float:
    """Play both robots' radios until cond() holds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for r in robots:
            r.step()
        for g in RUNNING:
            if g.proc.poll() is not None:
                raise AssertionError(f"{g.cfg} exited: {g.log_path.read_text()[-1500:]}")
        if cond():
            return time.monotonic()
        time.sleep(0.005)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def status(tmp_path: Path, room: str) -> dict:
    """The sections of a room gateway's status file (what `nightstand room status` shows)."""
    path = tmp_path / f"room-{room}" / "state" / "status.json"
    try:
        return json.loads(path.read_text())["sections"]
    except (OSError, ValueError, KeyError):  # not written yet
        return {}


def mqtt_section(room: str, port: int, folder: Path, commands: bool, stuck_s: float) -> str:
    pw = folder / "mqtt.pass"
    pw.write_text(USERS[f"room-{room}"] + "\n")
    os.chmod(pw, 0o600)
    return (f'\n[alerts]\nstuck_s = {stuck_s}\n\n[mqtt]\nhost = "127.0.0.1"\nport = {port}\n'
            f'room = "{room}"\nname = "Room {room.upper()}"\nusername = "room-{room}"\n'
            f'password_file = "mqtt.pass"\ncommands = {str(commands).lower()}\n'
            "reconnect_max_s = 2\nkeepalive_s = 10\n")  # fmt: skip


def test_two_rooms_one_broker(tmp_path: Path, held) -> None:
    from sim_devices.home import Home

    t0 = time.monotonic()
    broker = Broker(tmp_path)
    broker.start()
    scen = tmp_path / "quiet.toml"
    scen.write_text(QUIET)
    clients: list[Client] = []
    gws: list[Gateway] = []
    robots: list[RobotRadio] = []
    with Home(str(scen)) as home_a, Home(str(scen)) as home_b:
        try:
            # -- left on the broker before any gateway ran: a retained "call" for room A
            carer = Client(broker.port, "carer", USERS["carer"])
            clients.append(carer)
            carer.publish("nightstand/a/command/call", "PRESS", retain=True)
            carer.subscribe("nightstand/#")
            carer.subscribe("homeassistant/#")
            # room A may be commanded (and is soon stuck); room B publishes only
            for room, home, commands, stuck in (("a", home_a, True, 5.0),
                                                ("b", home_b, False, 60.0)):  # fmt: skip
                folder = tmp_path / f"room-{room}"
                folder.mkdir()
                extra = mqtt_section(room, broker.port, folder, commands, stuck)
                gws.append(Gateway(make_config(home, folder, extra)))  # A starts as B is made
            gw_a, gw_b = gws
            RUNNING[:] = gws
            robot_a = RobotRadio(home_a, tmp_path / "room-a" / "radio.key")
            robot_b = RobotRadio(home_b, tmp_path / "room-b" / "radio.key")
            robots += [robot_a, robot_b]

            # -- both rooms' discovery, availability and state at the care home
            def configs(node: str) -> dict[str, str]:
                return {t: p for t, p, _, _ in carer.got("homeassistant/") if f"/{node}/" in t}

            def ready() -> bool:
                return all(len(configs(f"nightstand_{r}")) >= DISCOVERY
                           and carer.last(f"nightstand/{r}/availability") == "online"
                           and isinstance(carer.last(f"nightstand/{r}/state"), dict)
                           for r in "ab")  # fmt: skip

            # generous: two gateways start (numpy, OpenCV, scikit-learn) on a shared machine
            pump(robots, ready, 90, "both rooms' discovery, availability and state")
            t_up = time.monotonic()
            for r in "ab":
                cfg = configs(f"nightstand_{r}")
                state = json.loads(cfg[f"homeassistant/binary_sensor/nightstand_{r}/in_bed/config"])
                assert state["state_topic"] == f"nightstand/{r}/state"
                assert state["availability_topic"] == f"nightstand/{r}/availability"
                assert state["device"]["identifiers"] == [f"nightstand_{r}"]
                for a in ALERTS:
                    assert f"homeassistant/binary_sensor/nightstand_{r}/{a}/config" in cfg
                for obj in ("bed_pose", "mission", "robot_link", "board_faults"):
                    assert f"homeassistant/sensor/nightstand_{r}/{obj}/config" in cfg
                doc = carer.last(f"nightstand/{r}/state")
                assert doc["mission"] == "AT_BASE" and set(doc["alerts"]) == set(ALERTS)
            button = json.loads(
                configs("nightstand_a")["homeassistant/button/nightstand_a/call/config"]
            )
            assert button["command_topic"] == "nightstand/a/command/call"
            # room B allows no commands: its buttons' configs are empty (which removes them)
            assert configs("nightstand_b")["homeassistant/button/nightstand_b/call/config"] == ""
            # the retained command was seen by room A's gateway and not carried out
            pump(robots, lambda: gw_a.events("mqtt_command"), 10, "the retained command's fate")
            (ret,) = gw_a.events("mqtt_command")
            assert ret["retained"] and ret["reason"].startswith("not carried out: a retained")
            carer.publish("nightstand/a/command/call", "", retain=True)  # clear it off the broker
            print(f"\nbroker + 2 homes + 2 gateways up, both rooms discovered: {t_up - t0:.1f} s")

            # -- no credentials: nothing to read, nothing to command; a wrong password: refused
            anon = Client(broker.port)
            clients.append(anon)
            anon.subscribe("#")
            pump(robots, lambda: anon.connack is not None, 5, "the anonymous CONNACK")
            assert not anon.connack.is_failure  # connected: it is the ACL that keeps it out
            anon.publish("nightstand/a/command/call", "PRESS")
            anon.publish("nightstand/b/command/call", "PRESS")
            wrong = Client(broker.port, "carer", "not-the-password")
            clients.append(wrong)
            pump(robots, lambda: wrong.connack is not None, 5, "the wrong password's CONNACK")
            assert wrong.connack.is_failure, wrong.connack
            t_anon = time.monotonic()
            pump(robots, lambda: time.monotonic() > t_anon + 1.5, 3, "a moment")
            assert anon.got() == [], anon.got()[:3]  # not one retained config, state or event
            for gw in gws:
                assert len(gw.events("mqtt_command")) == (1 if gw is gw_a else 0)
                assert not gw.events("request")
            assert not robot_a.paths_since(0) and not robot_b.paths_since(0)

            # -- the care home calls room A's nightstand: TO_BEDSIDE, a path at robot A.  Once
            # room A keeps a path ready to each bedside (planned while the person lies: on a
            # loaded machine a call in the gateway's first seconds may find none yet).
            pump(robots, lambda: len({e.get("slot") for e in gw_a.events("ready_path")
                                      if e["reason"] == "planned"}) >= 2, 20,
                 "room A's ready paths")  # fmt: skip
            t_call = time.monotonic()
            carer.publish("nightstand/a/command/call", "PRESS")
            pump(robots, lambda: robot_a.paths_since(t_call), 20, "a path at robot A")
            pump(robots, lambda: (carer.last("nightstand/a/state") or {}).get("mission")
                 == "TO_BEDSIDE", 5, "TO_BEDSIDE on MQTT")  # fmt: skip
            # The call's result may come just after the state (a ready path is sent at once);
            # until then the last result is the retained command's refusal.
            pump(robots, lambda: (carer.last("nightstand/a/result") or {}).get("accepted"), 5,
                 "the call's result on MQTT")  # fmt: skip
            res = carer.last("nightstand/a/result")
            assert res["command"] == "call" and res["accepted"], res
            carer.publish("nightstand/b/command/call", "PRESS")  # room B takes no commands
            (req,) = gw_a.events("request")
            assert req["who"] == "the care home (MQTT)" and req["what"] == "call"
            called = robot_a.paths_since(t_call)[0][0] - t_call
            print(f"MQTT call -> path at robot A: {called:.2f} s")
            # a path kept ready: the call sends it (or plans one, if the ready path is not current)
            held("MQTT: the care home's call -> path at robot A", called, "<=", 1.5, "s")

            # -- robot A never moves (no robot gateway drives it): stuck, as an MQTT event
            def stuck_event() -> dict | None:
                ev = [json.loads(p) for t, p, _, _ in carer.got("nightstand/a/event")]
                return next((e for e in ev if e["event_type"] == "robot_stuck"), None)

            pump(robots, stuck_event, 20, "room A's robot_stuck alert on MQTT")
            assert "TO_BEDSIDE with no progress" in stuck_event()["reason"]
            pump(robots, lambda: carer.last("nightstand/a/state")["alerts"]["robot_stuck"],
                 3, "robot_stuck in room A's state")  # fmt: skip
            assert any(e.get("alert") == "robot_stuck" for e in gw_a.events("alert"))
            pump(robots, lambda: status(tmp_path, "a").get("alerts", {}).get("active")
                 == "robot_stuck", 10, "robot_stuck on `room status`")  # fmt: skip

            # -- sent home, and arrived: AT_BASE (the robot says so for the path it was sent)
            t_home = time.monotonic()
            carer.publish("nightstand/a/command/home", "PRESS")
            pump(robots, lambda: robot_a.paths_since(t_home), 20, "the path home at robot A")
            robot_a.flags = FLAG_ARRIVED
            pump(robots, lambda: (carer.last("nightstand/a/state") or {}).get("mission")
                 == "AT_BASE", 10, "AT_BASE on MQTT")  # fmt: skip
            robot_a.flags = 0
            assert not carer.last("nightstand/a/state")["alerts"]["robot_stuck"]
            assert (
                not robot_b.paths_since(0)
                and carer.last("nightstand/b/state")["mission"] == "AT_BASE"
            )

            # -- the bed's state reaches the care home too: both persons lie in bed
            pump(robots, lambda: all((carer.last(f"nightstand/{r}/state") or {}).get("in_bed")
                                     for r in "ab"), 30, "in_bed in both rooms' state")  # fmt: skip
            # in bed first, the pose once the tracker has a window of it (a busy machine: later)
            pump(robots, lambda: carer.last("nightstand/b/state")["bed_pose"] in ("lying",
                 "reclining"), 30, "room B's bed pose on MQTT")  # fmt: skip

            # -- the broker away and back: reconnect, republish, and nobody moves meanwhile
            t_down = time.monotonic()
            for c in clients:
                c.close()
            clients.clear()
            broker.stop()
            pump(robots, lambda: all(g.events("mqtt_disconnected") for g in gws), 15,
                 "both gateways to see the broker gone")  # fmt: skip
            t_gone = time.monotonic()
            pump(robots, lambda: time.monotonic() > t_gone + 1.5, 5, "the broker away")
            broker.start()
            t_back = time.monotonic()
            carer = Client(broker.port, "carer", USERS["carer"])
            clients.append(carer)
            carer.subscribe("nightstand/#")
            carer.subscribe("homeassistant/#")
            pump(robots, ready, 20, "discovery and state published again")
            t_again = time.monotonic()
            for g in gws:
                again = g.events("mqtt_connected")
                assert len(again) == 2 and again[-1]["reason"].startswith("reconnected"), again
            assert not robot_a.paths_since(t_down) and not robot_b.paths_since(t_down)
            for gw in gws:
                assert len(gw.events("request")) == (2 if gw is gw_a else 0)
            assert carer.last("nightstand/a/state")["mission"] == "AT_BASE"
            pump(robots, lambda: all(status(tmp_path, r).get("mqtt", {}).get("connects") == 2
                                     for r in "ab"), 10, "the reconnects in status")  # fmt: skip
            assert status(tmp_path, "a")["mqtt"]["connected"] is True
            print(f"broker restarted -> both rooms republished: {t_again - t_back:.1f} s")
            # reconnect_max_s = 2: the longest wait between two tries, and the publishing
            held("MQTT: broker restarted -> both rooms republished", t_again - t_back, "<=", 2.5,
                 "s")  # fmt: skip

            # -- a clean stop says offline; a killed gateway's last will says it too
            t_end = time.monotonic()
            RUNNING.clear()
            gw_a.proc.terminate()
            gw_b.proc.kill()
            pump(robots, lambda: all(carer.last(f"nightstand/{r}/availability") == "offline"
                                     for r in "ab"), 15, "both rooms offline")  # fmt: skip
            assert gw_a.proc.wait(10) == 0
            for g in gws:  # a tap that raised would have been dropped, and said so
                assert not g.events("tap_dropped"), g.events("tap_dropped")
            for r in "ab":
                st = json.loads((tmp_path / f"room-{r}" / "state" / "status.json").read_text())
                print(f"room {r}: worst loop stall {st['sections']['loop']['max_stall_ms']} ms "
                      f"in {st['sections']['loop']['max_stall_in']}")  # fmt: skip
            assert not robot_a.paths_since(t_end)
            print(f"MQTT test: {time.monotonic() - t0:.1f} s in all")
        finally:
            RUNNING.clear()
            for c in clients:
                c.close()
            for g in gws:
                g.stop()
            for r in robots:
                r.close()
            broker.stop()


# -- the pure parts ------------------------------------------------------------------------------
def test_command_refusal_never_late_never_replayed() -> None:
    ok = dict(what="call", payload=b"PRESS", retained=False, epoch=3, epoch_now=3,
              connected=True, waited_s=0.1, max_age_s=3.0, wall_now=1_000_000.0)  # fmt: skip
    assert command_refusal(**ok) == ""
    assert command_refusal(**{**ok, "payload": b'{"at": 999999.0}'}) == ""
    cases = {
        "retained": {"retained": True},
        "the connection it came on has gone": {"epoch": 2},
        "the connection": {"connected": False},
        "waited 3.5 s": {"waited_s": 3.5},
        "unknown command 'dance'": {"what": "dance"},
        "sent 10.0 s ago": {"payload": b'{"at": 999990.0}'},
        "in the future": {"payload": b'{"at": 1000010.0}'},
        "payload must be PRESS": {"payload": b"press please"},
    }
    for want, change in cases.items():
        assert want in command_refusal(**{**ok, **change}), (want, change)


def _mqtt(tmp_path: Path, body: str, alerts: bool = True):
    text = ("[alerts]\n" if alerts else "") + "[mqtt]\n" + body
    cfg = loads(text, str(tmp_path / "room.toml"), str(tmp_path))
    return read_settings(cfg.section("mqtt"))


def test_settings_name_what_is_wrong(tmp_path: Path) -> None:
    pw = tmp_path / "mqtt.pass"
    pw.write_text("s3cret\n")
    os.chmod(pw, 0o600)
    base = 'host = "broker"\nroom = "r1"\nusername = "r1"\npassword_file = "mqtt.pass"\n'
    s = _mqtt(tmp_path, base + "commands = true\n")
    assert (s.password, s.port, s.commands, s.tls) == ("s3cret", 1883, True, False)
    assert "s3cret" not in repr(s)
    assert s.topic("state") == "nightstand/r1/state"
    assert _mqtt(tmp_path, base + "tls = true\n").port == 8883
    os.chmod(pw, 0o644)
    with pytest.raises(ConfigError, match=r"can be read by other users.*chmod 600"):
        _mqtt(tmp_path, base)
    os.chmod(pw, 0o600)
    bad = {
        'host = "broker"\nroom = "R 1"\n': r"mqtt\.room = \"R 1\": must be 1 to 32",
        'host = "broker"\nroom = "r1"\ncommands = true\n': r"commands = true: needs the broker",
        'host = "broker"\nroom = "r1"\nusername = "r1"\n': r"needs password_file",
        'host = "broker"\nroom = "r1"\nca_file = "mqtt.pass"\n': r"only used with tls = true",
        'host = "broker"\nroom = "r1"\nbase_topic = "a/#"\n': r"no wildcard",
        'host = "broker"\nroom = "r1"\nport = 0\n': r"mqtt\.port = 0: must be at least 1",
    }
    for body, want in bad.items():
        with pytest.raises(ConfigError, match=want):
            _mqtt(tmp_path, body)
    (tmp_path / "junk.pem").write_text("not a certificate\n")
    with pytest.raises(ConfigError, match=r"ca_file .*junk\.pem: not a CA certificate in PEM"):
        _mqtt(tmp_path, 'host = "b"\nroom = "r1"\ntls = true\nca_file = "junk.pem"\n')
    with pytest.raises(ConfigError, match=r"cert_file and key_file go together"):
        _mqtt(tmp_path, 'host = "b"\nroom = "r1"\ntls = true\ncert_file = "junk.pem"\n')
    with pytest.raises(ConfigError, match=r"add an \[alerts\] section"):
        _mqtt(tmp_path, 'host = "broker"\nroom = "r1"\n', alerts=False)
    with pytest.raises(ConfigError, match=r"password file .*missing\.pass not found"):
        _mqtt(tmp_path, 'host = "b"\nroom = "r1"\nusername = "u"\npassword_file = "missing.pass"\n')


def test_discovery_removes_the_buttons_when_commands_are_off(tmp_path: Path) -> None:
    s = _mqtt(Path(tempfile.mkdtemp(dir=tmp_path)), 'host = "b"\nroom = "r1"\n')
    d = discovery(s, "1.0")
    assert len(d) == DISCOVERY
    assert d["homeassistant/button/nightstand_r1/call/config"] == ""  # "" deletes the entity
    sensor = json.loads(d["homeassistant/binary_sensor/nightstand_r1/out_of_bed_night/config"])
    assert (
        sensor["device_class"] == "problem"
        and "alerts.out_of_bed_night" in sensor["value_template"]
    )
    event = json.loads(d["homeassistant/event/nightstand_r1/alerts/config"])
    assert set(event["event_types"]) == set(ALERTS) | {f"{a}_cleared" for a in ALERTS}


# -- TLS, client certificates and a command that waited too long --------------------------------
def openssl(*args: str, cwd: Path) -> None:
    exe = shutil.which("openssl")
    if not exe:
        pytest.fail("openssl not found: the TLS test makes its certificates with it: "
                    "apt-get install openssl")  # fmt: skip
    subprocess.run([exe, *args], cwd=cwd, check=True, capture_output=True, timeout=30)


def make_certs(folder: Path) -> None:
    """A CA, a server certificate for 127.0.0.1 and a client certificate, signed by it."""
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    openssl("req", "-x509", *ec, "-days", "2", "-subj", "/CN=nightstand test CA",
            "-keyout", "ca.key", "-out", "ca.crt", cwd=folder)  # fmt: skip
    (folder / "san.ext").write_text("subjectAltName=IP:127.0.0.1\n")
    for who, cn in (("server", "127.0.0.1"), ("client", "room-t")):
        openssl("req", *ec, "-subj", f"/CN={cn}", "-keyout", f"{who}.key", "-out", f"{who}.csr",
                cwd=folder)  # fmt: skip
        ext = ["-extfile", "san.ext"] if who == "server" else []
        openssl("x509", "-req", "-in", f"{who}.csr", "-CA", "ca.crt", "-CAkey", "ca.key",
                "-CAcreateserial", "-days", "2", *ext, "-out", f"{who}.crt",
                cwd=folder)  # fmt: skip
        os.chmod(folder / f"{who}.key", 0o600)


def test_tls_with_client_certificates_and_a_command_that_waited_too_long(tmp_path: Path) -> None:
    from host.room.mqtt import MqttTap

    make_certs(tmp_path)
    broker = Broker(tmp_path)
    text = broker.conf.read_text().replace("listener", "# plain listener off:")
    broker.conf.write_text(
        text + f"listener {broker.port} 127.0.0.1\ncafile {tmp_path / 'ca.crt'}\n"
        f"certfile {tmp_path / 'server.crt'}\nkeyfile {tmp_path / 'server.key'}\n"
        "require_certificate true\n"
    )
    pw = tmp_path / "mqtt.pass"
    pw.write_text(USERS["room-a"] + "\n")
    os.chmod(pw, 0o600)
    body = (f'host = "127.0.0.1"\nport = {broker.port}\nroom = "a"\nusername = "room-a"\n'
            'password_file = "mqtt.pass"\ntls = true\nca_file = "ca.crt"\n'
            'cert_file = "client.crt"\nkey_file = "client.key"\ncommands = true\n'
            "command_max_age_s = 0.5\n")  # fmt: skip
    settings = _mqtt(tmp_path, body)
    gw = StandIn(busy_s=1.0)
    tap = MqttTap(settings, gw)
    broker.start()
    carer = None
    try:
        tap.start(gw)
        end = time.monotonic() + 15
        while not tap.connected and time.monotonic() < end:
            time.sleep(0.02)
        assert tap.connected, f"no TLS connection: {broker.log_text()}"
        tap.status({"mission": {"state": "AT_BASE", "why": "-"}}, time.monotonic())
        # the care home's client over TLS with its own certificate (the broker requires one)
        carer = paho.Client(paho.CallbackAPIVersion.VERSION2, protocol=paho.MQTTv311)
        carer.tls_set(ca_certs=str(tmp_path / "ca.crt"), certfile=str(tmp_path / "client.crt"),
                      keyfile=str(tmp_path / "client.key"))  # fmt: skip
        carer.username_pw_set("carer", USERS["carer"])
        got: list[tuple[str, str]] = []
        carer.on_message = lambda c, u, m: got.append((m.topic, m.payload.decode()))
        carer.connect("127.0.0.1", broker.port)
        carer.loop_start()
        carer.subscribe("nightstand/#", 1)
        end = time.monotonic() + 10
        while not any(t == "nightstand/a/state" for t, _ in got) and time.monotonic() < end:
            time.sleep(0.02)
        assert json.loads(dict(got)["nightstand/a/state"])["mission"] == "AT_BASE"
        # two presses at once: the first keeps the "loop" 1 s, the second waited past 0.5 s
        for _ in range(2):
            carer.publish("nightstand/a/command/call", "PRESS", qos=1).wait_for_publish(5)
        end = time.monotonic() + 10
        while len([t for t, _ in got if t == "nightstand/a/result"]) < 2:
            assert time.monotonic() < end, got
            time.sleep(0.02)
        first, second = [json.loads(p) for t, p in got if t == "nightstand/a/result"]
        assert first["accepted"] and len(gw.requests) == 1
        assert not second["accepted"] and "too late" in second["outcome"], second
        assert 0 < gw.requests[0][2] <= 0.5  # the loop was given only what was left of 0.5 s
        # without a client certificate the broker does not even let it in
        bare = paho.Client(paho.CallbackAPIVersion.VERSION2, protocol=paho.MQTTv311)
        bare.tls_set(ca_certs=str(tmp_path / "ca.crt"))
        bare.username_pw_set("carer", USERS["carer"])
        seen: list[str] = []
        bare.on_connect = lambda c, u, f, rc, p: seen.append(f"connack {rc}")
        bare.on_disconnect = lambda c, u, f, rc, p: seen.append("closed")
        try:
            bare.connect("127.0.0.1", broker.port)  # TLS 1.3: the refusal comes just after
            bare.loop_start()
            end = time.monotonic() + 5
            while "closed" not in seen and time.monotonic() < end:
                time.sleep(0.02)
        except OSError as e:  # the handshake itself refused (TLS 1.2)
            seen.append(f"refused {e}")
        finally:
            bare.loop_stop()
        assert seen and not any(x.startswith("connack") for x in seen), seen
    finally:
        if carer is not None:
            carer.disconnect()
            carer.loop_stop()
        tap.close()
        broker.stop()


def test_a_missing_broker_fails_with_the_install_line() -> None:
    from bench.mqtt_rig import MissingTool, tool

    with pytest.raises(MissingTool, match="apt-get install mosquitto"):
        tool("mosquitto-that-is-not-installed")
    assert tool("mosquitto") and tool("mosquitto_passwd")
