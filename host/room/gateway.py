"""`nightstand room run`: the room gateway as a long-running service (the I/O around RoomCore).

    settings = load_gateway_config("room.toml", "room")
    sys.exit(RoomGateway(settings).run())

On one reactor (host/reactor.py) through the Service lifecycle (host/gateway/service.py):
- the bed board (host/boards): LOAD_SAMPLE counts -> kg through the bed calibration from the
  state directory -> BedTracker (the pose model and the enrolled baseline) -> bed events;
- the room XBee (host/radio): a RadioEndpoint signed with the key file, its freshness state in
  `radio-room.json`, the robot's radio learnt from the first frame signed with the key (or
  configured), paths through PathSender;
- the camera (host/vision): CameraSource frames -> RoomPerception (the saved calibration and
  empty-room reference frames) -> robot pose fixes and the obstacle map.  The background it
  learns (a chair moved for good) is kept in `background.json` each time a new one is swapped
  in, and a restart starts from it when it belongs to the same calibration (host/room/learnt.py).
Perception and planning run on the reactor's worker threads, one job of each kind at a time, so
the loop keeps the heartbeats and the pose fixes on time while a plan is built.  RoomCore
(host/room/app.py) decides what is sent and planned.  The first thing sent is a STOP; the last,
at any stop of the process, is a STOP too.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import threading
import time
from typing import Any

import cv2
import numpy as np

from host import logs
from host.boards.session import READY, StateChanged, Telemetry
from host.gateway.service import Service
from host.planning import kernels as planning_kernels
from host.planning import voronoi as planning_voronoi
from host.planning.dynamic import PathKeeper
from host.planning.grid import GridFrame
from host.planning.metric import MetricPath
from host.pose.tracker import BedTracker
from host.radio.endpoint import (
    ROBOT_LINK_ID,
    ROOM_LINK_ID,
    CommandDone,
    CommandFailed,
    Dropped,
    ForgeryAlarm,
    PeerRestarted,
    RadioEndpoint,
    RadioMessage,
    TxFailed,
)
from host.radio.paths import PathDelivered, PathFailed, PathSender, next_path_id
from host.radio.serial_io import RadioSerial
from host.radio.state_file import StateFile
from host.reactor import NOW
from host.room import extras, install, learnt
from host.room.app import (
    TRIP_SLOT,
    BedClock,
    BedShape,
    Command,
    Log,
    PlanGoal,
    PlanResult,
    PlanUpdate,
    RoomCore,
    Send,
    SendPath,
    StagePath,
)
from host.room.coordinator import Coordinator
from host.room.service_point import ServicePoints
from host.room.taps import TappedCore, Taps
from host.statedir import StateError
from host.vision.floorgrid import GridSpec
from host.vision.perception import RoomPerception
from host.vision.robot import RobotPose
from host.vision.source import CameraSource
from host.vision.upkeep import UpkeepConfig
from protocol.wire import messages as M
from protocol.wire import xbee as X

TICK_S = 0.05  # heartbeats, PERSON, the path sender and the mission's clocks
CAMERA_POLL_S = 0.02
STOP_FLUSH_S = 0.5  # at exit: how long the last STOP may wait for its ACK
SWITCH_INTERVAL_S = 0.001
REQUEST_TIMEOUT_S = 2.0  # a tap's request not taken by the loop in this time is dropped
RADIO_STATE = "radio-room.json"
PEER_FILE = "radio-peer.json"
PATHS_FILE = "paths.json"  # the last path id sent: a restart numbers on from it
MISSION_FILE = "mission.json"
# The robot sends each NIGHTSTAND_EVENT several times (host/robot/app.py NIGHTSTAND_COPIES): the
# same event again within this long is one of its copies.
NIGHTSTAND_REPEAT_S = 0.5


class RoomGatewayError(StateError):
    """A state file the gateway needs is missing or wrong: `reason` names the command to run."""


class PlanWorker:
    """The plans, on a worker thread: the keepers are touched by one job at a time (RoomCore has
    one plan out at a time), never by the loop.  One keeper per slot: the trip's, and one per
    bedside point for its ready path (RoomCore.keep_ready)."""

    def __init__(self, keeper: PathKeeper) -> None:
        self.keeper = keeper  # the trip's
        self.keepers = {TRIP_SLOT: keeper}

    def _keeper(self, slot: str) -> PathKeeper:
        k = self.keepers.get(slot)
        if k is None:
            t = self.keeper
            k = self.keepers[slot] = PathKeeper(t.frame, t.robot_radius, t.margin, t.switch_gain)
        return k

    def run(self, req: PlanGoal | PlanUpdate) -> PlanResult:
        t0 = time.perf_counter()
        keeper = self._keeper(req.slot)
        if isinstance(req, PlanGoal) and req.keep is not None:
            keeper.set_map(req.blocked)
            k = req.keep
            u = keeper.adopt(req.goal, MetricPath(True, np.asarray(k.points, float), k.length,
                                                  k.clearance))  # fmt: skip
            kind = "adopt"
        elif isinstance(req, PlanGoal):
            if (
                req.slot != TRIP_SLOT
                and keeper.planner is not None
                and (keeper.planner.blocked.shape == np.shape(req.blocked))
            ):
                keeper.planner.update(req.blocked)  # a ready path's map: patched, not rebuilt
            else:
                keeper.set_map(req.blocked)
            u = keeper.set_goal(req.start, req.goal)
            kind = "goal"
        else:
            u = keeper.update(req.blocked, req.position)
            kind = "update"
        p = u.path
        return PlanResult(req.seq, kind, p.found, u.changed, u.reason, p.points, p.length,
                          p.clearance, p.message, time.perf_counter() - t0,
                          req.slot, escape=p.escape)  # fmt: skip


class RoomGateway:
    def __init__(self, settings: Any, log_level: str | None = None,
                 clock=time.monotonic) -> None:  # fmt: skip
        s = settings
        # Everything read from the state directory first: a missing calibration is one line.
        cam = install.load_camera(s.state_dir)
        bed_cal = install.load_bed(s.state_dir)
        # Not enrolled yet: the tracker takes the person's first still lying period (said below).
        baseline = install.load_baseline(s.state_dir) if install.enrolled(s.state_dir) else None
        model = install.default_model() if s.bed.model is None else _model(s.bed.model)
        self.svc = Service(s, log_level=log_level)
        if baseline is None:
            logs.event(self.svc.log, "not_enrolled", level=logging.WARNING,
                       reason="the lying baseline is taken from the first still lying period; "
                       "run `nightstand room enrol`")  # fmt: skip
        self.log = self.svc.log
        self.reactor = self.svc.reactor
        self.settings = s
        self.clock = clock
        self.state = self.svc.state
        self._loop_thread = threading.get_ident()  # run() sets it again: the loop's own thread
        try:
            self._build(s, cam, bed_cal, baseline, model)
        except BaseException:
            for dev in self.svc.devices.values():
                dev.close()
            self.svc.lock.release()
            self.reactor.close()
            raise

    # -- building ---------------------------------------------------------------------------------
    def _build(self, s: Any, cam: Any, bed_cal: Any, baseline: Any, model: Any) -> None:
        self.bed_shape = bed_shape(s)
        grid = GridSpec(s.camera.floor_width_m, s.camera.floor_depth_m, s.camera.cell_m)
        # A robot whose marker is lost stays out of the map as long as the core plans from its
        # last fix.
        reference = cam.reference
        self.perception = RoomPerception(cam.calibration, grid, reference, cam.markers,
                                         keep_out=[_bed_corners(self.bed_shape)],
                                         upkeep=UpkeepConfig(absorb_s=s.camera.absorb_s),
                                         hold_s=s.camera.fix_max_age_s)  # fmt: skip
        self.background_id = learnt.identity(reference.small, cam.calibration.to_dict(),
                                             [m.__dict__ for m in cam.markers])  # fmt: skip
        self.background_learnt: str | None = None  # when the background in use was learnt
        self._absorbed_before_m2 = 0.0  # what the restored background had learnt, over all runs
        self._restore_background(reference.small.shape)
        self.planner = make_planner(s)
        self.bed_cal = bed_cal
        self.tracker = BedTracker(model, s.bed.sample_rate_hz, baseline)
        self.restored = self.state.read_json(MISSION_FILE)
        self.core = make_core(s, self.restored)
        # the watchers ([web], [mqtt], [record], [foxglove]): they see the core's boundary
        self.taps = Taps(extras.build(getattr(s, "extras", {}), self), self.log, self.clock)
        if self.taps:
            self.core = TappedCore(self.core, self.taps)
        # the bed board
        self.bed_clock = BedClock(s.bed.sample_rate_hz)
        self._bed_samples = 0
        self.bed = self.svc.add_board("bedsense", M.BOARD_KIND_BEDSENSE, self._bed_event)
        # the radio
        self.radio_state = StateFile(os.path.join(s.state_dir, RADIO_STATE))
        dest = self._peer_address(s.radio.peer)
        self.ep = RadioEndpoint(self.svc.key, ROOM_LINK_ID, {ROBOT_LINK_ID: self.svc.key}, dest,
                                state=self.radio_state.load(), protocol=s.radio.protocol,
                                peer="the robot gateway")  # fmt: skip
        self.radio = RadioSerial(s.devices.xbee_room, self.ep, baud=s.radio.baud,
                                 state_file=self.radio_state)  # fmt: skip
        # Path ids go on from the last one sent before a restart (the robot orders them within a
        # session, so this is for the logs and the caregiver: one id is one path, all night).
        last = self.state.read_json(PATHS_FILE) or {}
        last_id = last.get("last_path_id")
        first = next_path_id(last_id) if isinstance(last_id, int) and 0 < last_id <= 0xFFFF else 1
        self.paths = PathSender(self.ep, first_path_id=first)
        self._nightstand_last: tuple[tuple | None, float] = (None, -math.inf)
        self.radio.attach(self.reactor, self._radio_events)
        self.svc.status.device("xbee_room", s.devices.xbee_room, False, "OPENING", "")
        # the camera
        self.camera = CameraSource(s.devices.camera)
        self.svc.status.device("camera", s.devices.camera, False, "OPENING", "")
        self._frame_seq = 0
        self._perceiving = False
        self.frames = 0
        self.plan_jobs = 0
        self.plan_max_s = 0.0
        self.perceive_max_s = 0.0
        self.fix_latency_max_s = 0.0  # frame arrival -> its result on the loop
        self.reactor.add_timer(self._poll_camera, NOW, name="camera frames")
        self.reactor.add_timer(self._tick, NOW, name="room tick")
        self.reactor.on_safe_stop("stop the base", self._stop_base)
        self.reactor.on_shutdown("close radio and camera", self._close)

    def _restore_background(self, shape: tuple[int, ...]) -> None:
        """Start from the background learnt before the restart, if it is this installation's;
        else (none, another calibration's, damaged) from the recorded empty room, saying why."""
        if self.perception.upkeep is None:
            return  # nothing is learnt without a camera model (load_camera insists on one)
        try:
            got = learnt.load(self.state, self.background_id, shape)
            if got is None:
                logs.event(self.log, "background_recorded",
                           reason="nothing learnt yet: the empty room as calibrated")  # fmt: skip
                return
            self.perception.restore(got.small)
        except Exception as e:  # a refused file, or a picture the static map cannot come from
            why = e.reason if isinstance(e, StateError) else f"its static map failed: {e!r}"
            logs.event(self.log, "background_refused", level=logging.WARNING, reason=why,
                       file=str(self.state.file(learnt.BACKGROUND_FILE)),
                       using="the recorded empty-room reference")  # fmt: skip
            return
        self.background_learnt = got.learnt_at
        self._absorbed_before_m2 = got.absorbed_m2
        logs.event(self.log, "background_restored", learnt=got.learnt_at,
                   absorbed_m2=got.absorbed_m2,
                   reason="the background learnt before the restart")  # fmt: skip

    def _peer_address(self, peer: str) -> bytes:
        if peer != "auto":
            self.peer_learnt = True
            return bytes.fromhex(peer)
        saved = self.state.read_json(PEER_FILE)
        self.peer_learnt = saved is not None
        if saved is not None:
            return bytes.fromhex(saved["addr64"])
        # Until the robot's radio is heard (a frame signed with our key), broadcast: the frames
        # are signed, so a stranger's radio learns nothing it could use.
        return X.ADDR64_BROADCAST

    # -- output of the core -----------------------------------------------------------------------
    def _flush(self) -> None:
        now = self.clock()
        sent = False
        while True:
            out = self.core.drain()
            if not out:
                break
            urgent = False  # a command or a path: on the radio before the log lines are written
            # the log lines last (a stable sort: their order is kept)
            for o in sorted(out, key=lambda o: isinstance(o, Log)):
                if urgent and isinstance(o, Log):
                    urgent = False
                    self.radio.write(self.ep.poll(now))
                if isinstance(o, Send):
                    self.ep.send(o.name, o.fields)
                    sent = True
                elif isinstance(o, Command):
                    if o.name == "STOP":
                        self.paths.discard_staged()  # the robot forgets them on the STOP too
                    self.ep.command(o.name, o.fields, now)
                    sent = urgent = True
                elif isinstance(o, StagePath):
                    pts = [(float(x), float(y)) for x, y in o.points]
                    pid = self.paths.stage(pts, now, max_speed=o.max_speed,
                                           goal_theta=o.goal_theta)  # fmt: skip
                    self.svc.write_later(PATHS_FILE, {"last_path_id": pid})
                    self.core.path_staged(o.slot, pid)
                    sent = True
                elif isinstance(o, SendPath):
                    pts = [(float(x), float(y)) for x, y in o.points]
                    # a staged path: its commit alone (None: superseded meanwhile, sent whole)
                    pid = None if o.staged is None else self.paths.commit(o.staged, now)
                    if o.ready is not None:
                        self.taps.call("plan", o.ready, now)
                    if pid is None:
                        pid = self.paths.send(pts, now, max_speed=o.max_speed,
                                              goal_theta=o.goal_theta)  # fmt: skip
                    self.svc.write_later(PATHS_FILE, {"last_path_id": pid})
                    self.core.path_sent(pid, now)
                    sent = urgent = True
                elif isinstance(o, PlanGoal):
                    self.reactor.run_in_thread(self.planner.run, o, on_done=self._planned,
                                               on_error=self._plan_failed, name="plan")  # fmt: skip
                elif isinstance(o, PlanUpdate):
                    self.reactor.run_in_thread(self.planner.run, o, on_done=self._planned,
                                               on_error=self._plan_failed,
                                               name="revalidate")  # fmt: skip
                elif isinstance(o, Log):
                    self.taps.call("decision", o, now)
                    if not self.log.isEnabledFor(o.level):
                        continue
                    # not logs.event(): a field may be called "name" (the bed event's)
                    self.log.log(o.level, o.event, extra={"event": o.event, "reason": o.reason,
                                                          "fields": o.fields})  # fmt: skip
        if self.core.persisted is not None:
            self.svc.write_later(MISSION_FILE, self.core.persisted)
            self.core.persisted = None
        if sent:
            self.radio.wake()

    def _planned(self, r: PlanResult) -> None:
        self.plan_jobs += 1
        self.plan_max_s = max(self.plan_max_s, r.took_s)
        if not self.core.is_ready_job(r.seq):  # a ready path is shown once it is sent
            self.taps.call("plan", r, self.clock())
        self.core.plan_done(r, self.clock())
        self._flush()

    def _plan_failed(self, e: BaseException) -> None:
        # A planner bug must not leave the robot driving an old path: stop it, and say why.
        logs.event(self.log, "plan_error", reason=repr(e), level=logging.ERROR)
        self.core.plan_error(repr(e), self.clock())
        self._flush()

    # -- the camera -------------------------------------------------------------------------------
    def _poll_camera(self, eventtime: float) -> float:
        if not self._perceiving:
            frame = self.camera.latest(after=self._frame_seq, timeout=0.0)
            if frame is not None:
                self._frame_seq = frame.seq
                self._perceiving = True
                if self.taps.wants_frames:
                    self.taps.call("frame", frame.t, frame.image)
                self.reactor.run_in_thread(self._perceive, frame.image, frame.t,
                                           on_done=self._perceived, on_error=self._percept_failed,
                                           name="perception")  # fmt: skip
        return max(eventtime, self.clock()) + CAMERA_POLL_S  # a late poll never catches up

    def _perceive(self, image: np.ndarray, t: float) -> Any:  # a worker thread
        t0 = time.perf_counter()
        p = self.perception.process(image, t)
        self.perceive_max_s = max(self.perceive_max_s, time.perf_counter() - t0)
        doc: dict | str | None = None
        if p.learnt is not None:  # rare: encoded here, off the loop
            up = self.perception.upkeep
            absorbed = self._absorbed_before_m2 + (0.0 if up is None else up.absorbed_m2)
            try:
                doc = learnt.document(p.learnt, self.background_id, absorbed)
            except (ValueError, cv2.error) as e:  # never the frame's fix lost for it
                doc = repr(e)
        return p, doc

    def _perceived(self, result: tuple[Any, dict | str | None]) -> None:
        p, doc = result
        self._perceiving = False
        if isinstance(doc, str):
            logs.event(self.log, "background_not_kept", level=logging.WARNING, reason=doc)
        elif doc is not None:
            self.svc.write_later(learnt.BACKGROUND_FILE, doc)
            self.background_learnt = doc["learnt"]
            logs.event(self.log, "background_learnt", absorbed_m2=doc["absorbed_m2"],
                       file=learnt.BACKGROUND_FILE,
                       reason="what changed for good is in the static map: kept")  # fmt: skip

        self.fix_latency_max_s = max(self.fix_latency_max_s, self.clock() - p.t)
        self.frames += 1
        robot = None
        if isinstance(p.robot, RobotPose):
            robot = (p.robot.x, p.robot.y, p.robot.theta, p.robot.confidence)
        person = (p.person.x, p.person.y) if p.person is not None else None
        self.taps.call("perceived", p.t, robot, p.blocked, person, self.clock())
        self.core.camera(p.t, robot, p.blocked, person, self.clock())
        self._flush()

    def _percept_failed(self, e: BaseException) -> None:
        self._perceiving = False
        logs.event(self.log, "perception_error", reason=repr(e), level=logging.ERROR)

    # -- the bed board ----------------------------------------------------------------------------
    def _bed_event(self, ev: Any) -> None:
        if isinstance(ev, StateChanged):
            if ev.old == READY and ev.new != READY:
                self.core.bed_link(False, ev.reason)
            return
        if not isinstance(ev, Telemetry) or ev.name != "LOAD_SAMPLE":
            return
        f = ev.fields
        if f["status"]:
            return  # a cell not ready or missing in this sample: no load from it
        t = self.bed_clock.seconds(f["t_us"])
        self._bed_samples += 1
        kg = self.bed_cal.to_kg(np.asarray(f["loads"], float), 0.0)
        now = self.clock()
        self.taps.call("bed_sample", t, kg, now)
        for bev in self.tracker.feed(t, kg):
            self.core.bed_event(bev, now)
        self._flush()

    # -- the radio --------------------------------------------------------------------------------
    def _radio_events(self, events: list) -> None:
        now = self.clock()
        for ev in events:
            self.taps.call("radio", ev, now)
            if self.paths.handle(ev, now):
                continue
            if isinstance(ev, RadioMessage):
                self._learn_peer(ev.src64)
                if ev.name == "ROBOT_POSE":
                    self.core.robot_pose(ev.fields, now)
                elif ev.name == "NIGHTSTAND_EVENT":
                    key = (ev.fields["event"], ev.fields["value"], ev.fields["cause"])
                    last_key, last_at = self._nightstand_last
                    if key != last_key or now - last_at > NIGHTSTAND_REPEAT_S:
                        self.core.nightstand(ev.fields, now)
                    self._nightstand_last = (key, now)
                elif ev.name == "MISSION_STATE":
                    f = ev.fields
                    logs.event(self.log, "robot_mission_state",
                               reason=M.enum_name("StopReason", f["reason"]) or "",
                               state=M.enum_name("MissionState", f["state"]),
                               path_id=f["path_id"])  # fmt: skip
                if ev.command:
                    self.ep.ack(ev)
            elif isinstance(ev, (CommandFailed, TxFailed)):
                logs.event(self.log, "radio_failed", reason=repr(ev), level=logging.WARNING)
            elif isinstance(ev, ForgeryAlarm):
                logs.event(self.log, "radio_forgery", reason=repr(ev), level=logging.WARNING)
            elif isinstance(ev, Dropped):
                logs.event(self.log, "radio_dropped", reason=ev.reason, level=logging.DEBUG,
                           detail=ev.detail)  # fmt: skip
            elif isinstance(ev, PeerRestarted):
                logs.event(self.log, "robot_restarted", reason="a handshake from a new boot")
                self.core.robot_restarted(now)
        self.paths.poll(now)
        for pev in self.paths.events():
            if isinstance(pev, PathFailed):
                logs.event(self.log, "path_failed", reason=pev.reason, level=logging.WARNING,
                           path_id=pev.path_id)  # fmt: skip
            elif isinstance(pev, PathDelivered):
                logs.event(self.log, "path_delivered", reason="the robot accepted it",
                           path_id=pev.path_id, rounds=pev.rounds,
                           elapsed_s=round(pev.elapsed_s, 3))  # fmt: skip
        self._flush()

    def _learn_peer(self, src64: bytes | None) -> None:
        if self.settings.radio.peer != "auto" or not src64 or src64 == self.ep.dest64:
            return
        self.ep.dest64 = bytes(src64)
        self.peer_learnt = True
        self.svc.write_later(PEER_FILE, {"addr64": bytes(src64).hex()})
        logs.event(self.log, "radio_peer", reason="learnt from a frame signed with the key",
                   addr64=bytes(src64).hex())  # fmt: skip

    # -- time -------------------------------------------------------------------------------------
    def _tick(self, eventtime: float) -> float:
        now = self.clock()
        self.core.tick(now)
        self.paths.poll(now)
        self._flush()
        self._status(now)
        # the heartbeat on its due time, not on the next 50 ms tick after it; a tick more than a
        # period late (the first: its due time is the reactor's NOW, 0.0) starts again from now,
        # never a burst of catch-up ticks
        nxt = eventtime + TICK_S if eventtime + TICK_S > now else now + TICK_S
        return min(nxt, self.core.next_deadline())

    def _status(self, now: float) -> None:
        st = self.svc.status
        s = self.settings
        up = self.radio.connected and self.ep.session_up
        why = "" if up else (self.radio.last_error or "no session with the robot yet")
        state = "READY" if up else ("NO SESSION" if self.radio.connected else "PORT DOWN")
        st.device("xbee_room", s.devices.xbee_room, up, state, why)
        st.device("camera", s.devices.camera, self.camera.connected,
                  "STREAMING" if self.camera.connected else "DOWN",
                  self.camera.last_error)  # fmt: skip
        sections = dict(self.core.status(now))
        for name, values in sections.items():
            st.section(name, values)
        rs = self.ep.stats.as_dict()
        radio = {k: rs.get(k, 0) for k in ("accepted", "forged", "replayed", "stale_session",
                                           "expired")}  # fmt: skip
        radio["lost"] = self.ep.link.stats.rx_lost
        radio["peer"] = self.ep.dest64.hex() if self.peer_learnt else "not heard yet"
        st.section("radio", radio)
        sections["radio"] = radio
        st.section("background", {"learnt": self.background_learnt or
                                  "never: the empty room as calibrated"})  # fmt: skip
        rx = self.reactor.stats

        def ms(s: float) -> float:
            return round(s * 1000, 1)

        st.section("loop", {"max_stall_ms": ms(rx.max_stall_s), "max_stall_in": rx.max_stall_name,
                            "frames": self.frames, "bed_samples": self._bed_samples,
                            "plan_jobs": self.plan_jobs, "plan_max_ms": ms(self.plan_max_s),
                            "perception_max_ms": ms(self.perceive_max_s),
                            "frame_to_fix_max_ms": ms(self.fix_latency_max_s)})  # fmt: skip
        if self.taps:
            sections["devices"] = {k: dict(v) for k, v in st.doc["devices"].items()}
            sections["loop"] = dict(st.doc["sections"]["loop"])
            self.taps.call("status", sections, now)

    # -- requests from the taps (the live view, MQTT) --------------------------------------------
    def request(self, what: str, who: str, timeout: float = REQUEST_TIMEOUT_S) -> str:
        """Call the nightstand ("call") or send it home ("home"), from any thread; returns the
        outcome in one line.  Carried out on the loop, and only if the loop takes it within
        `timeout`: a request that would arrive late is dropped, never carried out later."""
        if threading.get_ident() == self._loop_thread:
            return self._request_now(what, who)
        deadline = self.clock() + timeout
        done = threading.Event()
        box: list[str] = []

        def on_loop() -> None:
            if self.clock() > deadline:
                logs.event(self.log, "request_late", level=logging.WARNING, what=what, who=who,
                           reason="taken after its deadline: not carried out")  # fmt: skip
            else:
                box.append(self._request_now(what, who))
            done.set()

        self.reactor.call_from_thread(on_loop, name=f"request {what}")
        if not done.wait(timeout) or not box:
            return "not carried out: the gateway did not take it in time"
        return box[0]

    def _request_now(self, what: str, who: str) -> str:
        out = self.core.request(what, who, self.clock())
        self._flush()
        return out

    # -- stopping ---------------------------------------------------------------------------------
    def _stop_base(self, reason: str) -> None:
        """The last word to the robot: STOP, written now, and given a moment for its ACK."""
        now = self.clock()
        try:
            h = self.ep.command("STOP", {"reason": M.ENUMS["StopReason"]["HOST"]}, now)
        except Exception as e:  # the radio may be what failed
            logs.event(self.log, "stop_not_sent", reason=repr(e), level=logging.ERROR)
            return
        end = now + STOP_FLUSH_S
        outcome = "no answer"
        while self.clock() < end and outcome == "no answer":
            for ev in self.radio.step():
                if isinstance(ev, CommandDone) and ev.handle == h:
                    outcome = "acknowledged"
                elif isinstance(ev, CommandFailed) and ev.handle == h:
                    outcome = f"failed: {ev.reason}"
        logs.event(self.log, "stop_sent", reason=reason, outcome=outcome)

    def _close(self, reason: str) -> None:
        self.svc.flush_writes()
        self.state.write_json(MISSION_FILE, self.core.mission_state())
        self.taps.close()
        self.radio.close()
        self.camera.stop(timeout=2.0)

    def run(self) -> int:
        # A plan is partly pure Python: while a worker holds the GIL, every syscall the loop
        # makes (a port write, a log line) waits up to the switch interval to get it back.
        # 1 ms instead of 5 ms keeps a tick that makes a handful of them well inside budget.
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._loop_thread = threading.get_ident()
        self.camera.start()
        self._warm_planner()
        self.taps.call("start", self)
        self.core.start(self.clock())
        self._flush()
        return self.svc.run()

    def _warm_planner(self) -> None:
        """The planner's compiled loops loaded on a worker now (compiled, on a cold cache:
        seconds of a worker's time), not in the first plan; a plan meanwhile waits for them.
        And the allocator keeps freed pages: each new map's planner reuses the last one's
        (voronoi.keep_freed_pages), not thousands of fresh pages a build."""
        planning_voronoi.keep_freed_pages()
        t0 = time.perf_counter()

        def ready(_r: object) -> None:
            logs.event(self.log, "planner_ready", reason="the planner's compiled loops are loaded",
                       load_s=round(time.perf_counter() - t0, 3))  # fmt: skip

        self.reactor.run_in_thread(planning_kernels.warm_up, on_done=ready, name="planner kernels")


def make_planner(s: Any) -> PlanWorker:
    """The plans as the settings describe them (the gateway's worker, and a replay's)."""
    p = s.planning
    return PlanWorker(PathKeeper(GridFrame(s.camera.cell_m), p.robot_radius_m, p.margin_m,
                                 pose_tolerance=p.pose_tolerance_m,
                                 tracking=p.tracking_allowance_m))  # fmt: skip


def bed_shape(s: Any) -> BedShape:
    b = s.bed
    return BedShape(b.centre_x, b.centre_y, b.length_m, b.width_m, math.radians(b.theta_deg))


def make_core(s: Any, restored: dict | None) -> RoomCore:
    """The room core as the settings describe it (the gateway's, and a replay's)."""
    m = s.mission
    co = Coordinator(calm_s=m.calm_s, replan_s=m.replan_s,
                     dispatch_on_onset=m.dispatch_on_onset,
                     onset_confidence=m.onset_confidence, confirm_s=m.confirm_s,
                     stuck_after=m.stuck_after, stuck_near_m=m.stuck_near_m)  # fmt: skip
    return RoomCore(ServicePoints.from_settings(s), co, bed_shape(s), s.camera.fix_max_age_s,
                    s.planning.revalidate_s, s.planning.max_speed_mps, restored,
                    keep_ready=True, escape_speed=s.planning.escape_speed_mps)  # fmt: skip


def _bed_corners(b: BedShape) -> list[tuple[float, float]]:
    c, s = math.cos(b.theta), math.sin(b.theta)
    hl, hw = b.length / 2, b.width / 2
    return [(b.cx + c * dx - s * dy, b.cy + s * dx + c * dy)
            for dx, dy in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))]  # fmt: skip


def _model(path: str) -> Any:
    from host.pose.model import PoseModel

    try:
        return PoseModel.load(path)
    except (OSError, ValueError, KeyError) as e:
        raise RoomGatewayError(f"{path}: not a pose model ({e}): check [bed] model") from None
