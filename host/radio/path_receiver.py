"""The robot side of the path transfer (host/radio/paths.py says how a path travels):
PathReceiver, its events, and the wire facts both sides share (chunk size, the CRC over the
packed points, path id order).  Sans-I/O, MicroPython-compatible.

A module of its own so that the robot, which only receives paths, does not keep the room's
PathSender in its heap (6 KB under MicroPython); host.radio.paths re-exports all of it.
"""

from binascii import crc32
from struct import pack

from protocol.wire import messages as M
from protocol.wire.stats import Counters

from .endpoint import PeerRestarted, RadioMessage

CHUNK_POINTS = M.MAX_LEN[M.PATH_CHUNK]["points"]  # the catalog's MAX_PATH_CHUNK_POINTS
MAX_CHUNKS = 255  # n_chunks is a u8
FLAG_TURN_AT_END = 0x01
DEFAULT_MAX_POINTS = 1000  # what the robot core keeps in RAM by default (4 kB of points)

STATUS_NAMES = {}
for _k in M.ENUMS["PathStatus"]:
    STATUS_NAMES[M.ENUMS["PathStatus"][_k]] = _k


def status_name(status):
    return STATUS_NAMES.get(status, "status %d" % status)


# -- pure helpers ----------------------------------------------------------------------------------
def pack_points(points_mm):
    """The points as packed in the chunks: `<hh` per point, in order (what the CRC covers)."""
    return b"".join([pack("<hh", p[0], p[1]) for p in points_mm])


def path_crc(points_mm):
    return crc32(pack_points(points_mm)) & 0xFFFFFFFF


def newer(a, b):
    """True when path id a is newer than b (serial-number arithmetic on u16)."""
    return 0 < ((a - b) & 0xFFFF) < 0x8000


# -- events ----------------------------------------------------------------------------------------
class PathReady:
    """Robot side: a whole, checked path to follow.  points: [(x, y) m]; goal_theta: rad or None
    (no final turn); max_speed: m/s; points_mm: as received."""

    def __init__(self, path_id, points_mm, max_speed_mm_s, goal_theta_mrad, flags):
        self.path_id = path_id
        self.points_mm = points_mm
        self.points = [(p[0] / 1000.0, p[1] / 1000.0) for p in points_mm]
        self.max_speed = max_speed_mm_s / 1000.0
        self.turn_at_end = bool(flags & FLAG_TURN_AT_END)
        self.goal_theta = goal_theta_mrad / 1000.0 if self.turn_at_end else None
        self.flags = flags

    def __repr__(self):
        return "PathReady(%d, %d points)" % (self.path_id, len(self.points_mm))


class PathRejected:
    """Robot side: a commit was answered with something other than ACCEPTED (for the log)."""

    def __init__(self, path_id, status, missing_chunk):
        self.path_id = path_id
        self.status = status
        self.status_name = status_name(status)
        self.missing_chunk = missing_chunk

    def __repr__(self):
        return "PathRejected(%d, %s)" % (self.path_id, self.status_name)


# -- robot side ------------------------------------------------------------------------------------
class PathReceiver:
    """Robot side: collects chunks per path id, answers commits, hands out whole paths only.

    The pure core is on_chunk(fields) / on_commit(fields) -> (status, missing_chunk, PathReady or
    None); handle(ev, now) glues it to a RadioEndpoint (PATH_STATUS out, ACK, events()).
    max_points: longest path kept; max_pending: path ids collected at once (older ones dropped);
    current_path_id: the last accepted id, if persisted.
    """

    def __init__(
        self,
        endpoint=None,
        max_points=DEFAULT_MAX_POINTS,
        max_pending=2,
        current_path_id=None,
        chunk_points=CHUNK_POINTS,
    ):
        self.endpoint = endpoint
        self.max_points = max_points
        self.max_chunks = min(MAX_CHUNKS, max_points)  # a chunk holds at least one point
        self.max_pending = max_pending
        self.chunk_points = chunk_points
        self.current_path_id = current_path_id
        self._accepted = None  # (n_points, crc32) of the current path
        self._pending = {}  # path id -> {chunk index: [(x_mm, y_mm), ...]}
        self._order = []  # pending path ids, oldest first (MicroPython dicts are unordered)
        self._events = []
        self.stats = Counters(("chunks", "stale_chunks", "oversize_chunks", "evicted_paths",
                               "accepted", "missing", "bad_checksum", "stale", "too_long",
                               "refused", "discarded"))  # fmt: skip

    def _forget(self, path_id):
        if path_id in self._pending:
            del self._pending[path_id]
            self._order.remove(path_id)

    def on_chunk(self, f):
        """Store one PATH_CHUNK; False when it was dropped (stale, or beyond max_points)."""
        pid = f["path_id"]
        if self.current_path_id is not None and not newer(pid, self.current_path_id):
            self.stats.stale_chunks += 1
            return False
        if f["index"] >= self.max_chunks:
            self.stats.oversize_chunks += 1
            return False
        parts = self._pending.get(pid)
        if parts is None:
            parts = {}
            self._pending[pid] = parts
            self._order.append(pid)
            while len(self._order) > self.max_pending:
                self.stats.evicted_paths += 1
                self._forget(self._order[0])
        # A later copy of the same index replaces the earlier one (a resend after BAD_CHECKSUM).
        parts[f["index"]] = [(p["x_mm"], p["y_mm"]) for p in f["points"]]
        self.stats.chunks += 1
        return True

    def on_commit(self, f):
        """(status, missing_chunk, PathReady or None) for one PATH_COMMIT."""
        pid = f["path_id"]
        n_points = f["n_points"]
        n_chunks = f["n_chunks"]
        cur = self.current_path_id
        if cur is not None and not newer(pid, cur):
            if pid == cur and self._accepted == (n_points, f["crc32"]):
                return M.PATH_STATUS_ACCEPTED, 0, None  # a repeated commit: already handed out
            self.stats.stale += 1
            return M.PATH_STATUS_STALE, 0, None
        if n_points > self.max_points or n_chunks > self.max_chunks:
            self.stats.too_long += 1
            self._forget(pid)
            return M.PATH_STATUS_TOO_LONG, 0, None
        if n_points == 0 or n_chunks == 0 or n_chunks > n_points:
            self.stats.refused += 1
            self._forget(pid)
            return M.PATH_STATUS_REFUSED, 0, None
        parts = self._pending.get(pid) or {}
        for i in range(n_chunks):
            if i not in parts:
                self.stats.missing += 1
                return M.PATH_STATUS_MISSING_CHUNK, i, None
        points = []
        for i in range(n_chunks):
            points.extend(parts[i])
        if len(points) != n_points or path_crc(points) != f["crc32"]:
            # Forget every chunk of this path: the sender resends them all, and no corrupted
            # chunk can survive into the next attempt.
            self.stats.bad_checksum += 1
            self._forget(pid)
            return M.PATH_STATUS_BAD_CHECKSUM, 0, None
        self.stats.accepted += 1
        self.current_path_id = pid
        self._accepted = (n_points, f["crc32"])
        for old in list(self._order):
            if not newer(old, pid):
                self._forget(old)
        ready = PathReady(pid, points, f["max_speed_mm_s"], f["goal_theta_mrad"], f["flags"])
        return M.PATH_STATUS_ACCEPTED, 0, ready

    def discard_pending(self):
        """Forget the chunks of every path not committed yet (paths staged ahead of a trip): after
        a STOP only a path whose chunks came after it can be driven."""
        if self._order:
            self.stats.discarded += len(self._order)
        for pid in list(self._order):
            self._forget(pid)

    def handle(self, ev, now=None):
        """Process one endpoint event; True when it was PATH_CHUNK or PATH_COMMIT."""
        if isinstance(ev, PeerRestarted):
            # The room restarted: its path ids start again, and nothing from its previous run
            # can arrive any more (a new session), so the order of ids starts again too.
            self.current_path_id = None
            self._accepted = None
            self.discard_pending()
            return False
        if not isinstance(ev, RadioMessage):
            return False
        if ev.name == "PATH_CHUNK":
            self.on_chunk(ev.fields)
            return True
        if ev.name != "PATH_COMMIT":
            return False
        status, missing, ready = self.on_commit(ev.fields)
        # The status goes out before the ACK, so the sender usually knows the outcome by the time
        # its commit is acknowledged.
        self.endpoint.send(
            "PATH_STATUS",
            {"path_id": ev.fields["path_id"], "status": status, "missing_chunk": missing},
        )
        if ev.command:
            self.endpoint.ack(ev, M.ACK_STATUS_OK)
        if ready is not None:
            self._events.append(ready)
        elif status != M.PATH_STATUS_ACCEPTED:
            self._events.append(PathRejected(ev.fields["path_id"], status, missing))
        return True

    def events(self):
        ev = self._events
        self._events = []
        return ev
