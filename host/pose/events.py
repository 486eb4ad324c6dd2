"""Bed events for the coordinator."""

from __future__ import annotations

from dataclasses import dataclass

EVENT_NAMES = (
    "in_bed",
    "out_of_bed",
    "lying",
    "sitting_up_started",  # a sit-up (or a move to the edge) has begun: the person still moves
    "sitting_up_side",  # ... and its side, clear now, is not the one it was started with
    "sitting_up_cancelled",  # ... and it was not one: they lay on without sitting up
    "sat_up",
    "lay_down",
    "restless",
    "bed_exit_imminent",
)


@dataclass(frozen=True)
class BedEvent:
    name: str  # one of EVENT_NAMES
    t: float  # s, time of the last sample that decided it
    confidence: float  # 0..1
    pose: str | None = None  # the filtered pose at that moment
    # sitting_up_started / sitting_up_side / sat_up: the side of the bed the person sits up
    # towards, from the bed's lateral centre of pressure ("left" / "right" as they lie on their
    # back)
    side: str | None = None

    def to_dict(self) -> dict:
        return {
            "event": self.name,
            "t": self.t,
            "confidence": self.confidence,
            "pose": self.pose,
            "side": self.side,
        }
