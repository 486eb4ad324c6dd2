"""`make bench` radio section: path transfer and restarts over the emulated XBee pair (real ptys).

Every figure is printed next to a baseline from the same run: the round trip of one STOP command
(signed frame out, ACK back) over the same pair.  The figures the README quotes come from here.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable

from bench import results
from host.radio.endpoint import CommandDone, RadioEndpoint, RadioMessage
from host.radio.paths import PathDelivered, PathFailed, PathReceiver, PathSender
from host.radio.serial_io import RadioSerial
from protocol.wire import messages as M
from sim_devices.rf_channel import LatencyModel
from sim_devices.xbee_radio import ROBOT, ROBOT_ADDR64, ROOM, ROOM_ADDR64, RadioPair

K_ROOM, K_ROBOT = bytes(range(32)), bytes(range(100, 132))
RUNS = 7


def polyline(n: int) -> list[tuple[float, float]]:
    return [(i * 0.05, ((i * 37) % 101 - 50) / 1000.0) for i in range(n)]


class Sides:
    def __init__(self, pair: RadioPair) -> None:
        self.pair = pair
        self.room_state: dict | None = None
        self.robot_state: dict | None = None
        self.room_ep = self.robot_ep = None  # type: ignore[assignment]
        self.start_room()
        self.start_robot()

    def start_room(self) -> None:
        if self.room_ep is not None:
            self.room.close()
        self.room_ep = RadioEndpoint(K_ROOM, 1, {2: K_ROBOT}, ROBOT_ADDR64, state=self.room_state)
        self.room_state = self.room_ep.to_persist()
        self.room = RadioSerial(self.pair.paths[ROOM], self.room_ep)
        self.sender = PathSender(self.room_ep, first_path_id=1 + int(time.monotonic() * 10) % 60000)
        self.done: list = []

    def start_robot(self) -> None:
        if self.robot_ep is not None:
            self.robot.close()
        self.robot_ep = RadioEndpoint(K_ROBOT, 2, {1: K_ROOM}, ROOM_ADDR64, state=self.robot_state)
        self.robot_state = self.robot_ep.to_persist()
        self.robot = RadioSerial(self.pair.paths[ROBOT], self.robot_ep)
        self.receiver = PathReceiver(self.robot_ep)
        self.robot_rx = 0

    def step(self) -> None:
        now = time.monotonic()
        for ev in self.room.step():
            if not self.sender.handle(ev, now):
                self.done.append(ev)
        self.sender.poll(now)
        self.done += self.sender.events()
        for ev in self.robot.step():
            if self.receiver.handle(ev, now):
                continue
            if isinstance(ev, RadioMessage):
                self.robot_rx += 1
                if ev.command:
                    self.robot_ep.ack(ev)
        self.receiver.events()

    def until(self, cond: Callable[[], bool], timeout: float) -> float:
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise RuntimeError("radio bench: timed out")
            self.step()
        return time.monotonic() - t0

    def close(self) -> None:
        self.room.close()
        self.robot.close()


def _stop_rtt(s: Sides) -> float:
    h = s.room_ep.command("STOP", {"reason": M.STOP_REASON_HOST}, time.monotonic())
    return s.until(lambda: any(isinstance(e, CommandDone) and e.handle == h for e in s.done), 5)


def _path(s: Sides, n: int = 60) -> tuple[float, int]:
    pid = s.sender.send(polyline(n), time.monotonic())
    dt = s.until(lambda: any(isinstance(e, (PathDelivered, PathFailed)) and e.path_id == pid
                             for e in s.done), 20)  # fmt: skip
    (ev,) = [e for e in s.done if isinstance(e, (PathDelivered, PathFailed)) and e.path_id == pid]
    if not isinstance(ev, PathDelivered):
        raise RuntimeError(f"radio bench: {ev}")
    return dt, ev.rounds


def _fmt(xs: list[float]) -> str:
    return f"median {statistics.median(xs) * 1000:6.0f} ms (min {min(xs) * 1000:.0f}, max " \
           f"{max(xs) * 1000:.0f})"  # fmt: skip


def _keep(key: str, xs: list[float], base: list[float], label: str) -> None:
    """The median in ms, next to the same run's STOP round trip."""
    rtt = statistics.median(base) * 1000
    results.figure(f"radio.{key}_ms", statistics.median(xs) * 1000, "ms",
                   {"stop_rtt_ms": rtt}, label)  # fmt: skip
    results.figure(f"radio.{key}_x_stop", statistics.median(xs) * 1000 / rtt, "x",
                   {"stop_rtt_ms": rtt}, label)  # fmt: skip


def main() -> None:
    fast = LatencyModel()
    with tempfile.TemporaryDirectory() as d:
        with RadioPair(d, seed=1, latency=fast) as pair:
            s = Sides(pair)
            s.until(lambda: s.room_ep.session_up and s.robot_ep.session_up, 5)
            rtt = [_stop_rtt(s) for _ in range(RUNS)]
            clean = [_path(s)[0] for _ in range(RUNS)]
            print(f"{'STOP round trip (baseline)':<46} {_fmt(rtt)}")
            results.figure("radio.stop_rtt_ms", statistics.median(rtt) * 1000, "ms")
            _keep("path_clean", clean, rtt, "60-point path, no loss")
            print(f"{'60-point path, no loss':<46} {_fmt(clean)}  "
                  f"{statistics.median(clean) / statistics.median(rtt):5.1f}x a STOP")  # fmt: skip
            # Restarts: from a new endpoint (persisted state) to the first frame accepted.
            lock_robot, lock_room = [], []
            for _ in range(RUNS):
                s.start_robot()
                t0 = time.monotonic()
                s.room_ep.send("HEARTBEAT", {"t_ms": 0, "mission": 0})
                n0 = s.robot_rx
                while s.robot_rx == n0:
                    s.step()
                    s.room_ep.send("HEARTBEAT", {"t_ms": 0, "mission": 0})
                    if time.monotonic() - t0 > 5:
                        raise RuntimeError("radio bench: robot restart locked out")
                lock_robot.append(time.monotonic() - t0)
                s.start_room()
                t0 = time.monotonic()
                lock_room.append(_stop_rtt(s))
            base = statistics.median(rtt)
            _keep("robot_restart", lock_robot, rtt, "robot restart -> room frames accepted")
            _keep("room_restart", lock_room, rtt, "room restart -> its first STOP acknowledged")
            print(f"{'robot restart -> room frames accepted again':<46} {_fmt(lock_robot)}  "
                  f"{statistics.median(lock_robot) / base:5.1f}x a STOP")  # fmt: skip
            print(f"{'room restart -> its first STOP acknowledged':<46} {_fmt(lock_room)}  "
                  f"{statistics.median(lock_room) / base:5.1f}x a STOP")  # fmt: skip
            s.close()
        with RadioPair(d, seed=4, latency=fast, retries=0) as pair:
            s = Sides(pair)
            s.until(lambda: s.room_ep.session_up and s.robot_ep.session_up, 5)
            rtt = [_stop_rtt(s) for _ in range(RUNS)]
            pair.set_loss(0.2)
            lossy = []
            rounds = []
            for _ in range(RUNS):
                dt, r = _path(s)
                lossy.append(dt)
                rounds.append(r)
            pair.set_loss(0.0)
            print(f"{'STOP round trip, radio retries off (baseline)':<46} {_fmt(rtt)}")
            _keep("path_lossy", lossy, rtt, "60-point path, 20 % loss, radio retries off")
            print(f"{'60-point path, 20 % loss, radio retries off':<46} {_fmt(lossy)}  "
                  f"{statistics.median(lossy) / statistics.median(rtt):5.1f}x a STOP, rounds "
                  f"{min(rounds)}..{max(rounds)}")  # fmt: skip
            s.close()


if __name__ == "__main__":
    main()
