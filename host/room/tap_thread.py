"""A RoomTap whose work runs on a thread of its own: on the loop each call is only queued.

The queue keeps the calls in the loop's order (each gets a sequence number there, the order a
replay feeds them back in).  It is bounded for camera frames only: with `frames_max` frames
waiting, the next is dropped and counted.  Everything else (decisions, the core's inputs and
outputs) is always queued; only a queue `queue_max` long, a writer hopelessly behind (a stalled
disk), makes the tap give up altogether, with a log line, so the gateway's memory is safe.  A
failure on the thread (disk full) ends the tap the same way: watching never stops the gateway.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Any

from host import logs
from host.room.taps import RoomTap
from host.room.views import roadmap_segments

QUEUE_MAX = 50_000
FRAMES_MAX = 4
BATCH_S = 0.1  # the thread takes the queue this often; idle() after each batch


class ThreadedTap(RoomTap):
    def __init__(self, log: logging.Logger, queue_max: int = QUEUE_MAX,
                 frames_max: int = FRAMES_MAX) -> None:  # fmt: skip
        self.log = log
        self.queue_max = queue_max
        self.frames_max = frames_max
        self._q: deque[tuple[int, str, tuple]] = deque()
        self._cv = threading.Condition()
        self._frames = 0  # frames in the queue
        self._seq = 0
        self._closing = False
        self.frames_dropped = 0
        self.items = 0
        self.failed: str | None = None
        self.thread_cpu_s = 0.0  # the thread's own CPU time, at its end (what the tap cost)
        self._thread = threading.Thread(target=self._run, name=f"tap-{self.name}", daemon=True)

    # -- the loop's side --------------------------------------------------------------------------
    def start_thread(self) -> None:
        self._thread.start()

    def put(self, kind: str, args: tuple, frame: bool = False) -> None:
        """Queue one call (on the loop: never blocks)."""
        if self.failed is not None:
            return
        with self._cv:
            if frame and self._frames >= self.frames_max:
                self.frames_dropped += 1
                return
            if len(self._q) >= self.queue_max:
                self._fail(f"its thread is {len(self._q)} items behind (a stalled disk?)")
                return
            self._seq += 1
            self._q.append((self._seq, kind, args))
            self._frames += frame
            # no notify: the thread takes what is queued every BATCH_S (one wake-up for the
            # hundred calls a second, not one each)

    def close(self, timeout: float = 5.0) -> None:
        """Let the thread finish what is queued (at most `timeout`), then finish()."""
        with self._cv:
            self._closing = True
            self._cv.notify()
        if self._thread.is_alive():
            self._thread.join(timeout)
        if self._thread.is_alive():
            logs.event(self.log, "tap_close_late", level=logging.ERROR, tap=self.name,
                       reason=f"{len(self._q)} items still queued after {timeout:g} s: left "
                       "unwritten", queued=len(self._q))  # fmt: skip

    # -- the thread's side ------------------------------------------------------------------------
    def handle(self, seq: int, kind: str, args: tuple) -> None:
        """One queued call (on the thread)."""
        raise NotImplementedError

    def idle(self, now: float) -> None:
        """After each batch, every BATCH_S (on the thread): flush, say."""

    def finish(self) -> None:
        """After the last item (on the thread): close files, servers."""

    def _fail(self, reason: str) -> None:
        if self.failed is None:
            self.failed = reason
            logs.event(self.log, "tap_failed", level=logging.ERROR, tap=self.name,
                       reason=f"{self.name} stopped: {reason}")  # fmt: skip

    def _run(self) -> None:
        try:
            while True:
                with self._cv:
                    if not self._closing:
                        self._cv.wait(BATCH_S)
                    batch = list(self._q)
                    self._q.clear()
                    self._frames = 0
                    done = self._closing and not batch
                for seq, kind, args in batch:
                    if self.failed is None:
                        self.handle(seq, kind, args)
                        self.items += 1
                if done:
                    break
                if self.failed is None:
                    self.idle(time.monotonic())
        except Exception as e:  # the disk, a bug: this tap ends, the gateway goes on
            self._fail(repr(e))
        finally:
            try:
                self.thread_cpu_s = time.thread_time()
                self.finish()
            except Exception as e:
                self._fail(f"finishing: {e!r}")


STATUS_EVERY_S = 0.25  # the status screen's sections are queued at most this often


class ViewTap(ThreadedTap):
    """A threaded tap that takes the gateway's whole view (the recorder, the Foxglove server):
    camera frames at most every `settings.frame_interval_s`, the status at most every
    STATUS_EVERY_S, and with each new path the roadmap it was found on."""

    settings: Any  # has frame_interval_s
    gateway: Any

    def __init__(self, log: logging.Logger, queue_max: int = QUEUE_MAX,
                 frames_max: int = FRAMES_MAX) -> None:  # fmt: skip
        super().__init__(log, queue_max, frames_max)
        self._frame_at = -1e18
        self._status_at = -1e18

    def frame(self, t: float, image: Any) -> None:
        if t - self._frame_at >= self.settings.frame_interval_s:
            self._frame_at = t
            self.put("frame", (t, image), frame=True)

    def perceived(self, t, robot, blocked, person, now) -> None:  # noqa: ANN001
        self.put("perceived", (t, robot, blocked, person, now))

    def bed_sample(self, t: float, kg: Any, now: float) -> None:
        self.put("bed_sample", (t, kg, now))

    def radio(self, ev: Any, now: float) -> None:
        self.put("radio", (ev, now))

    def plan(self, result: Any, now: float) -> None:
        roadmap = None
        if result.kind == "goal" or result.changed:  # a new path: the roadmap it was found on
            planner = self.gateway.planner  # the keeper of its slot (a ready path has its own)
            roadmap = roadmap_segments(planner.keepers.get(result.slot, planner.keeper))
        self.put("plan", (result, now, roadmap))

    def decision(self, log: Any, now: float) -> None:
        self.put("decision", (log, now))

    def status(self, sections: dict, now: float) -> None:
        if now - self._status_at >= STATUS_EVERY_S:
            self._status_at = now
            self.put("status", (sections, now))
