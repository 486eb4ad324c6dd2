"""The person's actions on the nightstand (a hand held near the IR sensor, a tilt, a press), each
held for its whole duration on the board's own clock.

The scenario says when each action begins and how long it lasts, in the night's (real) time.  The
Python emulators run in real time; the firmware on simavr runs slower than that on a busy machine
(two simulated ATmegas want most of a core each).  A hand held near for 1.5 s of real time can be
under the firmware's 400 ms dwell in its own time: the touch would never happen, and a person
would simply have held their hand there longer.  So an action begins at its scenario time and
ends once the board has seen all of its duration; a later action of the same kind waits until the
one before has ended and the board has seen the hand (or the stick) away for `GAP_S`, so two
touches never run together into one.  In real time (the emulators) this is the scenario itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .world.scenario import NightstandAction

GAP_S = 0.3  # board seconds between two actions of one kind (the IR touch re-arms in ~0.15 s)


class PacedActions:
    def __init__(self, actions: list[NightstandAction]) -> None:
        self._todo = sorted(actions, key=lambda a: a.at)
        self._held: dict[NightstandAction, float] = {}  # action -> the board's time it began
        self._ended: dict[str, float] = {}  # kind -> the board's time the last one ended

    def add(self, action: NightstandAction) -> None:
        """One more action (the control API's "now"), paced like the scenario's."""
        self._todo.append(action)
        self._todo.sort(key=lambda a: a.at)

    def at(self, t: float, board_now: Callable[[], float]) -> set[str]:
        """What the person is doing at scenario time t (the `do` of each action held)."""
        if not self._held and not (self._todo and self._todo[0].at <= t):
            return set()  # nothing under way: the board's clock is not even asked
        now = board_now()
        for a, since in list(self._held.items()):
            if t >= a.at + a.duration and now - since >= a.duration:
                del self._held[a]
                self._ended[a.do] = now
        for a in [a for a in self._todo if a.at <= t]:
            busy = any(h.do == a.do for h in self._held)
            if not busy and now - self._ended.get(a.do, -math.inf) >= GAP_S:
                self._todo.remove(a)
                self._held[a] = now
        return {a.do for a in self._held}
