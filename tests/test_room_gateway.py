"""`nightstand room run` as a real process on the emulated home's ptys and camera stream.

The test plays the robot's side with a real RadioEndpoint on the robot XBee's pty, signed with
the key `room init` wrote.  One night, in order: the safe start (STOP first), the bed board
unplugged for 5 s (no false bed event), the person sits up (a path to the service point on the
side they sit up on), a box pushed onto the path (a new path round it), the gateway killed and
started again (a new session, STOP first, the trip planned again, nothing replayed), SIGTERM
(STOP before it exits).
"""

from __future__ import annotations

import calendar
import json
import math
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from bench.room_rig import Gateway, RobotRadio, make_config, points_m
from host.config import loads
from host.gateway.settings import load_gateway_config, read_room
from host.gateway.templates import ROOM_TOML
from host.radio.paths import newer

pytestmark = pytest.mark.timeout(150)

QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'
FALSE_WHILE_LYING = ("sitting_up_started", "sat_up", "out_of_bed", "bed_exit_imminent")


def post(home, route: str, body: dict) -> dict:
    req = urllib.request.Request(home.control.url + route, json.dumps(body).encode(),
                                 {"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.loads(r.read())


def wait_log(gw: Gateway, robot: RobotRadio, cond, timeout: float, what: str) -> float:
    return robot.run_until(lambda: cond(gw), timeout, what)


def seg_rect_distance(points: np.ndarray, cx: float, cy: float, w: float, h: float) -> float:
    """The least distance from a polyline to an axis-aligned rectangle (sampled every 1 cm)."""
    best = math.inf
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(2, int(np.hypot(*(b - a)) / 0.01))
        for s in np.linspace(0, 1, n):
            x, y = a + s * (b - a)
            dx = max(abs(x - cx) - w / 2, 0.0)
            dy = max(abs(y - cy) - h / 2, 0.0)
            best = min(best, math.hypot(dx, dy))
    return best


def test_room_gateway_night(tmp_path: Path, capsys, held) -> None:
    from sim_devices.home import Home

    scen = tmp_path / "quiet.toml"
    scen.write_text(QUIET)
    with Home(str(scen)) as home:
        cfg = make_config(home, tmp_path / "room")
        settings = load_gateway_config(str(cfg), "room")
        robot = RobotRadio(home, tmp_path / "room" / "radio.key")
        gw = Gateway(cfg)
        try:
            # -- the safe start: STOP before anything else that commands the robot
            robot.run_until(lambda: "STOP" in robot.kinds(), 20, "the first STOP")
            cmds = [k for k in robot.kinds() if k in ("STOP", "PATH")]
            assert cmds[0] == "STOP"
            wait_log(gw, robot, lambda g: any(e.get("name") == "lying" for e in g.events("bed")),
                     25, "the bed tracker to see the person lying")  # fmt: skip

            # -- the bed board unplugged for 5 s: it comes back, and no false bed event
            t_fault = time.time()
            post(home, "/fault", {"device": "bedsense", "disconnect": 5.0})
            wait_log(gw, robot, lambda g: any(e.get("new") == "READY" and
                                              _ts(e) > t_fault + 4.0
                                              for e in g.events("board_state")),
                     15, "the bed board back")  # fmt: skip
            robot.run_until(lambda: False if time.time() < t_fault + 9.0 else True, 5, "settle")
            downs = [e for e in gw.events("board_state") if _ts(e) > t_fault and
                     e.get("new") != "READY"]  # fmt: skip
            assert downs, "the unplugged bed board was not noticed"
            false = [e for e in gw.events("bed") if _ts(e) > t_fault and
                     e.get("name") in FALSE_WHILE_LYING]  # fmt: skip
            assert not false, f"false bed events while the board was away: {false}"
            assert not any(_ts(e) > t_fault for e in gw.events("mission"))

            # -- the person sits up: a path to the service point on their side
            t_sit = time.monotonic()
            post(home, "/person", {"do": "sit_up"})
            robot.run_until(lambda: robot.paths_since(t_sit), 20, "a path after the sit-up")
            ((t_path, first),) = robot.paths_since(t_sit)[:1]
            # the path may reach the robot before the room's log line of the event is read
            wait_log(gw, robot, lambda g: any(e.get("name") == "sitting_up_started"
                                              for e in g.events("bed")),
                     5, "the onset in the room's log")  # fmt: skip
            onset = [e for e in gw.events("bed") if e.get("name") == "sitting_up_started"]
            side = onset[0]["side"]
            assert side in ("left", "right")
            sp = settings.service_left if side == "left" else settings.service_right
            pts = points_m(first)
            assert math.hypot(pts[-1][0] - sp.x, pts[-1][1] - sp.y) < 0.03
            assert abs(first.goal_theta - math.remainder(sp.theta, 2 * math.pi)) < 0.01
            x0, y0, _ = home.world.robot_pose()
            assert (
                math.hypot(pts[0][0] - x0, pts[0][1] - y0) < 0.15
            )  # from where the camera sees it
            plan = gw.events("plan")[-1]
            assert plan["path_id"] == first.path_id and plan["length_m"] > 0.5
            robot.run_until(lambda: False if time.monotonic() < t_path + 1.2 else True, 3, "status")
            from host.gateway.cli import room_main

            capsys.readouterr()
            room_main(["status", "--config", str(cfg)])
            screen = capsys.readouterr().out
            for want in ("room gateway: running", "bedsense", "xbee_room", "camera", "mission:",
                         "TO_BEDSIDE", "the person is sitting up", "bed:", "last_fix",
                         "radio:", "accepted", "0013a200"):  # fmt: skip
                assert want in screen, (want, screen)
            with capsys.disabled():
                print("\n" + screen)
            print(f"\nsit-up posted -> path at the robot: {t_path - t_sit:.2f} s ({side} side)")
            # the onset (1.2 s median on night 0, 1.7 s p95) and a plan sent at once
            held("room gateway: sit-up posted -> path at the robot", t_path - t_sit, "<=", 2.5, "s")

            # -- a box pushed onto the path: a new path round it, soon
            along = np.cumsum(np.r_[0, np.hypot(*np.diff(pts, axis=0).T)])
            bx = float(np.interp(along[-1] * 0.45, along, pts[:, 0]))
            by = float(np.interp(along[-1] * 0.45, along, pts[:, 1]))
            t_box = time.monotonic()
            post(home, "/obstacle", {"name": "box", "x": bx, "y": by, "w": 0.35, "h": 0.35})
            robot.run_until(lambda: robot.paths_since(t_box), 10, "a new path round the box")
            ((t_new, new),) = robot.paths_since(t_box)[:1]
            assert new.path_id != first.path_id
            npts = points_m(new)
            clear = seg_rect_distance(npts, bx, by, 0.35, 0.35)
            assert clear >= settings.planning.robot_radius_m - 0.05, clear
            assert math.hypot(npts[-1][0] - sp.x, npts[-1][1] - sp.y) < 0.03
            replan = [e for e in gw.events("replan") if e.get("path_id") == new.path_id]
            assert replan and replan[0]["reason"] == "blocked"
            print(f"box on the path -> new path at the robot: {t_new - t_box:.2f} s, "
                  f"{clear:.2f} m clear of the box")  # fmt: skip
            # a new map at most every revalidate_s (0.5 s) and the plan and transfer: 0.46 s
            # on a quiet machine, 1.01 s once in make test's parallel pass
            held("room gateway: box on the path -> new path at the robot", t_new - t_box, "<=",
                 1.5, "s")  # fmt: skip
            held("room gateway: the new path clear of the box", clear, ">=", 0.40, "m")

            # -- killed and started again: a new session, STOP first, the trip planned again
            gw.kill()
            t_kill = time.monotonic()
            robot.run_until(lambda: False if time.monotonic() < t_kill + 0.5 else True, 2, "gap")
            gw = Gateway(cfg)
            robot.run_until(lambda: "session" in robot.kinds(t_kill), 20, "the new session")
            robot.run_until(lambda: robot.paths_since(t_kill), 20, "the trip planned again")
            after = [k for k in robot.kinds(t_kill) if k in ("STOP", "PATH", "session")]
            assert after.index("session") < after.index("STOP") < after.index("PATH"), after
            ((t_re, again),) = robot.paths_since(t_kill)[:1]
            apts = points_m(again)
            assert math.hypot(apts[-1][0] - sp.x, apts[-1][1] - sp.y) < 0.03
            assert any(e for e in gw.events("mission_restored"))
            # the robot took nothing from before the restart: its endpoint refused no replay
            # as accepted, and the only path after the restart is the new plan
            assert all(t >= t_kill for t, _ in robot.paths_since(t_kill))
            # ... and its path ids go on from the last one sent before (paths.json)
            assert newer(again.path_id, new.path_id), (again.path_id, new.path_id)

            # -- SIGTERM: STOP sent to the robot before the process exits
            t_term = time.monotonic()
            gw.proc.terminate()
            robot.run_until(lambda: gw.proc.poll() is not None, 10, "the gateway to exit")
            t_exit = time.monotonic()
            stops = [t for t, k, _ in robot.log if k == "STOP" and t >= t_term]
            assert stops and stops[0] <= t_exit, "no STOP before the gateway exited"
            assert gw.proc.returncode == 0
            print(f"SIGTERM -> STOP at the robot {stops[0] - t_term:.2f} s later; exited "
                  f"{t_exit - t_term:.2f} s after the signal")  # fmt: skip
            # 0.02 s on a quiet machine, 0.18 s once in make test's parallel pass beside other
            # work; well inside the 0.5 s in which the robot stops on the radio's silence anyway.
            held("room gateway: SIGTERM -> STOP at the robot", stops[0] - t_term, "<=", 0.3, "s")
            status = json.loads((tmp_path / "room" / "state" / "status.json").read_text())
            assert status["stopped"] == "signal SIGTERM"
            assert status["sections"]["mission"]["state"] == "TO_BEDSIDE"
        finally:
            gw.stop()
            robot.close()


def _ts(e: dict) -> float:
    """A log line's wall-clock time (seconds)."""
    t = calendar.timegm(time.strptime(e["time"][:19], "%Y-%m-%dT%H:%M:%S"))
    return t + int(e["time"][20:23]) / 1000


def test_room_template_reads_and_names_a_bad_service_point() -> None:
    s = read_room(loads(ROOM_TOML, "room.toml", tempfile.gettempdir()))
    assert (s.service_right.x, s.service_right.y) == (1.3, 1.35)
    assert s.planning.robot_radius_m == 0.35 and s.mission.dispatch_on_onset
    bad = ROOM_TOML.replace("[service_point.left]\nx = 2.45", '[service_point.left]\nx = "a"')
    from host.config import ConfigError

    with pytest.raises(ConfigError, match=r"service_point\.left\.x"):
        read_room(loads(bad, "room.toml", tempfile.gettempdir()))
    gone = ROOM_TOML.replace("[service_point.left]\nx = 2.45\ny = 3.0\ntheta = 180.0\n", "")
    with pytest.raises(ConfigError, match=r"service_point\.left"):
        read_room(loads(gone, "room.toml", tempfile.gettempdir()))


def test_run_without_the_installation_state_is_one_line(tmp_path: Path) -> None:
    """No calibration in the state directory: `room run` says so in one line and stops."""
    import subprocess
    import sys

    from host.gateway.cli import room_main

    assert room_main(["init", str(tmp_path)]) == 0
    cfg = str(tmp_path / "room.toml")
    exe = str(Path(sys.executable).parent / "nightstand")
    p = subprocess.run([exe, "room", "run", "--config", cfg], capture_output=True, text=True,
                       timeout=60)  # fmt: skip
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert lines[0].startswith("nightstand room run: ") and "Traceback" not in p.stderr
    assert "nightstand room calibrate camera" in lines[0]  # it names the command that fixes it
    assert not (tmp_path / "state" / "status.json").exists()  # nothing ran
