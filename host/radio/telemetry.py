"""What the two gateways tell each other besides paths: clocks, and the robot's progress.

- `PeerClock` (robot side): the room stamps POSE_FIX and HEARTBEAT with its own clock (t_ms,
  wrapping u32).  The robot maps those stamps onto its own clock by the smallest offset
  (local arrival - room stamp) seen over the last `window` messages: the smallest is the one
  that waited least in the radio, so it is the best estimate of the true offset plus the
  minimum latency (a few ms), as NTP's minimum-delay filter does.  A fix stamped in room time
  is then placed on the robot's odometry at the right moment.
- ROBOT_POSE `flags`: the follower's state, so the room's mission knows when the robot has
  arrived, is holding (a stale pose or fix) or has stopped (left its path, or told to stop).

MicroPython-compatible: no typing, no dataclasses, time always passed in.
"""

from protocol.wire import messages as M

# The catalog's RobotPoseFlag bits (generated into protocol.wire.messages): the one definition.
FLAG_FOLLOWING = M.ROBOT_POSE_FLAG_FOLLOWING
FLAG_ARRIVED = M.ROBOT_POSE_FLAG_ARRIVED
FLAG_HOLDING = M.ROBOT_POSE_FLAG_HOLDING
FLAG_STOPPED = M.ROBOT_POSE_FLAG_STOPPED

# PathFollower's states (host/robot/follower.py) by their names
_FLAGS = {"following": FLAG_FOLLOWING, "turning": FLAG_FOLLOWING, "arrived": FLAG_ARRIVED,
          "holding": FLAG_HOLDING, "holding_turn": FLAG_HOLDING,
          "stopped": FLAG_STOPPED}  # fmt: skip

WRAP_MS = 1 << 32


def follower_flags(state):
    """ROBOT_POSE flags for a PathFollower state ("idle" -> 0)."""
    return _FLAGS.get(state, 0)


def stamp_ms(t_s):
    """A clock reading in seconds as the catalog's wrapping t_ms (u32)."""
    return int(t_s * 1000.0) % WRAP_MS


class PeerClock:
    def __init__(self, window=32):
        self.window = window
        self._offsets = []  # local_s - peer_s, newest last
        self._last_peer_ms = None
        self._unwrap = 0  # whole wraps of the peer's t_ms seen so far, in ms

    def _peer_seconds(self, t_ms):
        if self._last_peer_ms is not None and t_ms < self._last_peer_ms - WRAP_MS // 2:
            self._unwrap += WRAP_MS  # the peer's u32 wrapped (every 49.7 days)
        self._last_peer_ms = t_ms
        return (t_ms + self._unwrap) / 1000.0

    def observe(self, t_ms, local_now):
        """A message stamped t_ms by the peer arrived at local_now (seconds, local clock)."""
        self._offsets.append(local_now - self._peer_seconds(t_ms))
        if len(self._offsets) > self.window:
            self._offsets.pop(0)

    @property
    def synced(self):
        return bool(self._offsets)

    @property
    def offset(self):
        """local - peer, seconds (None until a message has been seen)."""
        return min(self._offsets) if self._offsets else None

    def to_local(self, t_ms):
        """The peer's stamp t_ms on the local clock (None until synced)."""
        if not self._offsets:
            return None
        ms = t_ms + self._unwrap
        if self._last_peer_ms is not None and t_ms > self._last_peer_ms + WRAP_MS // 2:
            ms -= WRAP_MS  # a stamp from just before the last wrap
        return ms / 1000.0 + self.offset
