"""Path transfer over a RadioEndpoint: PathSender (room) and PathReceiver (robot), sans-I/O.

A path is too long for one RF payload (NP = 84 bytes), so it travels as PATH_CHUNKs (telemetry,
at most 13 points of x_mm:i16 y_mm:i16 each, indexed from 0) followed by a PATH_COMMIT command
(ACKed) that carries n_points, n_chunks, the CRC-32 of all points packed as in the chunks
(`<hh` per point, in order), the speed limit and the goal heading.  The robot answers every
commit with PATH_STATUS:

  ACCEPTED       every chunk 0..n_chunks-1 is there, n_points and CRC-32 match: the path is handed
                 out (PathReady) exactly once; a repeated commit of it is answered ACCEPTED again.
  MISSING_CHUNK  missing_chunk = the first chunk not received: the room resends from there, then
                 commits again.
  BAD_CHECKSUM   the chunks are there but do not add up (a corrupted or mixed-up chunk): the robot
                 forgets them all and the room resends every chunk.
  STALE          path_id is not newer than the path the robot already accepted.
  TOO_LONG       more points than the robot holds (max_points).
  REFUSED        an impossible commit (no points, more chunks than points).

Staged paths: the room may send a path's chunks ahead (PathSender.stage: the ready path to a
bedside point while the person lies) and later only its commit (PathSender.commit), so that a
dispatch is one frame.  The robot keeps them as it keeps any chunks not committed yet: nothing is
driven before its commit; a STOP (PathReceiver.discard_pending), a newer accepted path or a
restart of either side forgets them, and a commit that finds a chunk missing gets it sent again.

Safety: the robot never hands out a path it did not get whole and intact; a newer path_id
supersedes an older one on both sides.  Path ids are u16 compared in serial-number arithmetic
(RFC 1982), so they may wrap; 0 is never used ("no path" in ROBOT_POSE).

Because PATH_STATUS is telemetry, the room also covers its loss: when the commit was ACKed but no
status came within `status_timeout_s`, it commits again (the robot evaluates each new commit
afresh).  Rounds are bounded (`max_rounds`), then PathFailed says why.

Units at the API: metres, radians, m/s; on the wire: mm, mrad, mm/s.  MicroPython-compatible.
The robot side (PathReceiver) and the wire facts both sides share are in
host/radio/path_receiver.py, re-exported here.
"""

import math

from protocol.wire import messages as M

from .endpoint import CommandDone, CommandFailed, RadioMessage
from .path_receiver import (  # noqa: F401 (the robot side, re-exported)
    CHUNK_POINTS,
    DEFAULT_MAX_POINTS,
    FLAG_TURN_AT_END,
    MAX_CHUNKS,
    STATUS_NAMES,
    PathReady,
    PathReceiver,
    PathRejected,
    newer,
    pack_points,
    path_crc,
    status_name,
)

MAX_SENDABLE_POINTS = CHUNK_POINTS * MAX_CHUNKS
MAX_STAGED = 4  # paths the room keeps staged at once (one per bedside point, and spares)


# -- pure helpers ----------------------------------------------------------------------------------
def to_mm(points_m):
    """[(x, y) metres] -> [(x_mm, y_mm) ints]; raises ValueError for a point outside +-32.767 m."""
    out = []
    for i, p in enumerate(points_m):
        x = int(round(p[0] * 1000.0))
        y = int(round(p[1] * 1000.0))
        if not (-32768 <= x <= 32767 and -32768 <= y <= 32767):
            raise ValueError(
                "path point %d (%r, %r) m is outside the +-32.767 m a PATH_CHUNK can carry"
                % (i, p[0], p[1])
            )
        out.append((x, y))
    return out


def split_chunks(points_mm, per_chunk=CHUNK_POINTS):
    """[[points of chunk 0], [chunk 1], ...], each at most per_chunk points."""
    return [points_mm[i : i + per_chunk] for i in range(0, len(points_mm), per_chunk)]


def next_path_id(path_id):
    n = (path_id + 1) & 0xFFFF
    return n if n else 1


def _wrap_angle(theta):
    return math.atan2(math.sin(theta), math.cos(theta))


# -- events ----------------------------------------------------------------------------------------
class PathDelivered:
    """Room side: the robot accepted the path.  rounds: chunk/commit rounds it took; history: the
    PATH_STATUS names seen (NO_STATUS for a status that never came), last one ACCEPTED."""

    def __init__(self, path_id, rounds, elapsed_s, history):
        self.path_id = path_id
        self.rounds = rounds
        self.elapsed_s = elapsed_s
        self.history = history

    def __repr__(self):
        return "PathDelivered(%d, rounds=%d, %.3f s, %r)" % (
            self.path_id, self.rounds, self.elapsed_s, self.history
        )  # fmt: skip


class PathFailed:
    """Room side: the path was not delivered; reason says why and what to do."""

    def __init__(self, path_id, reason, history, superseded=False):
        self.path_id = path_id
        self.reason = reason
        self.history = history
        self.superseded = superseded

    def __repr__(self):
        return "PathFailed(%d: %s)" % (self.path_id, self.reason)


# -- room side -------------------------------------------------------------------------------------
class _Transfer:
    def __init__(self, path_id, chunks, commit, now):
        self.path_id = path_id
        self.chunks = chunks  # PATH_CHUNK field dicts
        self.commit = commit  # PATH_COMMIT field dict
        self.started = now
        self.rounds = 0
        self.history = []
        self.commit_handle = None
        self.status_deadline = None


class PathSender:
    """Room side.  Feed it every endpoint event with handle(ev, now) (True: it was the sender's);
    call poll(now) regularly; read PathDelivered / PathFailed from events().

    first_path_id: the first id used (the robot orders ids within one run of the room: after a
    restart of the room it accepts ids from the start again).  max_rounds: chunk+commit rounds
    before giving up.  chunk_points: points per
    chunk (at most 13).
    """

    def __init__(
        self,
        endpoint,
        first_path_id=1,
        max_rounds=6,
        status_timeout_s=0.3,
        chunk_points=CHUNK_POINTS,
    ):
        if not 1 <= chunk_points <= CHUNK_POINTS:
            raise ValueError("chunk_points must be 1..%d" % CHUNK_POINTS)
        if not 1 <= first_path_id <= 0xFFFF:
            raise ValueError("first_path_id must be 1..65535 (0 means 'no path')")
        self.endpoint = endpoint
        self.max_rounds = max_rounds
        self.status_timeout_s = status_timeout_s
        self.chunk_points = chunk_points
        self._next_id = first_path_id
        self.active = None  # the _Transfer in progress
        self._handles = {}  # commit handles of this sender (also of superseded rounds)
        self._events = []
        self.last_path_id = None
        self._staged = {}  # path id -> (PATH_CHUNK fields, PATH_COMMIT fields): sent ahead
        self._staged_order = []  # oldest first (MicroPython dicts are unordered)

    def send(self, points_m, now, max_speed=0.3, goal_theta=None):
        """Start sending a polyline [(x, y) m]; returns its path_id.  Supersedes a path in flight
        and every staged one.

        max_speed: m/s (0 < v <= 65.535); goal_theta: rad to turn to at the end, or None.
        """
        path_id, chunk_fields, commit = self._build(points_m, max_speed, goal_theta)
        self._start(path_id, chunk_fields, commit, now, 0)
        return path_id

    def stage(self, points_m, now, max_speed=0.3, goal_theta=None):
        """Send a path's PATH_CHUNKs ahead, without its commit; returns its path_id.

        The robot keeps the chunks and drives nothing until commit(path_id) sends the
        PATH_COMMIT alone (a chunk lost on the way is sent again on MISSING_CHUNK).  A path
        sent or committed after it, discard_staged() (on a STOP) or a restart of either side
        supersedes it.  At most MAX_STAGED are kept, the oldest dropped first.
        """
        path_id, chunk_fields, commit = self._build(points_m, max_speed, goal_theta)
        self._staged[path_id] = (chunk_fields, commit)
        self._staged_order.append(path_id)
        while len(self._staged_order) > MAX_STAGED:
            self._staged.pop(self._staged_order.pop(0), None)
        for fields in chunk_fields:
            self.endpoint.send("PATH_CHUNK", fields)
        return path_id

    def commit(self, path_id, now):
        """Commit a staged path: only its PATH_COMMIT goes out.  Returns path_id, or None when
        it is not staged (any more): then send the path afresh."""
        staged = self._staged.get(path_id)
        if staged is None:
            return None
        self._start(path_id, staged[0], staged[1], now, len(staged[0]))
        return path_id

    def discard_staged(self):
        """Forget every staged path (a STOP went out: nothing from before it is committed)."""
        self._staged = {}
        self._staged_order = []

    @property
    def staged(self):
        """The path ids staged and not yet committed, oldest first."""
        return list(self._staged_order)

    def _build(self, points_m, max_speed, goal_theta):
        pts = to_mm(points_m)
        if not pts:
            raise ValueError("a path needs at least one point")
        if len(pts) > MAX_SENDABLE_POINTS:
            raise ValueError(
                "path of %d points is longer than the %d (255 chunks of %d) PATH_COMMIT can "
                "describe: simplify it" % (len(pts), MAX_SENDABLE_POINTS, CHUNK_POINTS)
            )
        speed = int(round(max_speed * 1000.0))
        if not 0 < speed <= 0xFFFF:
            raise ValueError("max_speed %r m/s must be in 0.001..65.535" % (max_speed,))
        flags = 0
        theta = 0
        if goal_theta is not None:
            flags |= FLAG_TURN_AT_END
            theta = int(round(_wrap_angle(goal_theta) * 1000.0))
            theta = max(-32768, min(32767, theta))
        chunks = split_chunks(pts, self.chunk_points)
        if len(chunks) > MAX_CHUNKS:
            raise ValueError("path needs %d chunks; at most %d" % (len(chunks), MAX_CHUNKS))
        path_id = self._next_id
        self._next_id = next_path_id(path_id)
        chunk_fields = []
        for i in range(len(chunks)):
            chunk_fields.append(
                {
                    "path_id": path_id,
                    "index": i,
                    "points": [{"x_mm": p[0], "y_mm": p[1]} for p in chunks[i]],
                }
            )
        commit = {
            "path_id": path_id,
            "n_points": len(pts),
            "n_chunks": len(chunks),
            "crc32": path_crc(pts),
            "max_speed_mm_s": speed,
            "goal_theta_mrad": theta,
            "flags": flags,
        }
        return path_id, chunk_fields, commit

    def _start(self, path_id, chunk_fields, commit, now, first_chunk):
        """Path path_id goes out now (from chunk first_chunk on, then its commit)."""
        self.discard_staged()  # a newer path for the robot: nothing staged before it goes
        if self.active is not None:
            old = self.active
            self._events.append(
                PathFailed(
                    old.path_id,
                    "path %d was superseded by path %d before the robot accepted it"
                    % (old.path_id, path_id),
                    old.history,
                    superseded=True,
                )
            )
        self.active = _Transfer(path_id, chunk_fields, commit, now)
        self.last_path_id = path_id
        self._round(first_chunk, now)

    def _round(self, first_chunk, now):
        t = self.active
        t.rounds += 1
        for fields in t.chunks[first_chunk:]:
            self.endpoint.send("PATH_CHUNK", fields)
        t.commit_handle = self.endpoint.command("PATH_COMMIT", t.commit, now)
        self._handles[t.commit_handle] = t.path_id
        t.status_deadline = None

    def _fail(self, reason):
        t = self.active
        self.active = None
        self._events.append(PathFailed(t.path_id, reason, t.history))

    def _retry(self, first_chunk, now, why):
        t = self.active
        if t.rounds >= self.max_rounds:
            self._fail(
                "path %d not accepted after %d rounds (last: %s; statuses %r): the radio link is "
                "too lossy or the robot keeps refusing it" % (t.path_id, t.rounds, why, t.history)
            )
            return
        self._round(first_chunk, now)

    def handle(self, ev, now):
        """Process one endpoint event; True when it belonged to path transfer."""
        if isinstance(ev, RadioMessage):
            if ev.name != "PATH_STATUS":
                return False
            self._status(ev.fields, now)
            return True
        if isinstance(ev, CommandDone) or isinstance(ev, CommandFailed):
            path_id = self._handles.pop(ev.handle, None)
            if path_id is None:
                return False
            t = self.active
            if t is None or ev.handle != t.commit_handle:
                return True  # a commit of an earlier round or path: its status decided already
            if isinstance(ev, CommandDone):
                t.status_deadline = now + self.status_timeout_s
            else:
                self._fail("PATH_COMMIT of path %d failed: %s" % (t.path_id, ev.reason))
            return True
        return False

    def _status(self, f, now):
        t = self.active
        if t is None or f["path_id"] != t.path_id:
            return  # about an older path (or a repeated answer): nothing to do
        st = f["status"]
        t.history.append(status_name(st))
        if st == M.PATH_STATUS_ACCEPTED:
            self.active = None
            self._events.append(PathDelivered(t.path_id, t.rounds, now - t.started, t.history))
        elif st == M.PATH_STATUS_MISSING_CHUNK:
            first = f["missing_chunk"]
            self._retry(first if first < len(t.chunks) else 0, now, "MISSING_CHUNK %d" % first)
        elif st == M.PATH_STATUS_BAD_CHECKSUM:
            self._retry(0, now, "BAD_CHECKSUM")
        elif st == M.PATH_STATUS_STALE:
            self._fail(
                "the robot refused path %d as STALE: it already follows a newer path id; start "
                "the PathSender above the last id used (persist it across restarts)" % t.path_id
            )
        elif st == M.PATH_STATUS_TOO_LONG:
            self._fail(
                "the robot refused path %d (%d points) as TOO_LONG: simplify the path or raise "
                "the robot's max_points" % (t.path_id, t.commit["n_points"])
            )
        else:
            self._fail("the robot refused path %d: %s" % (t.path_id, status_name(st)))

    def poll(self, now):
        """Commit again when the commit was ACKed but its PATH_STATUS never came."""
        t = self.active
        if t is not None and t.status_deadline is not None and now >= t.status_deadline:
            t.history.append("NO_STATUS")
            self._retry(len(t.chunks), now, "no PATH_STATUS")

    def events(self):
        ev = self._events
        self._events = []
        return ev
