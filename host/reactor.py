"""One process, one loop: file descriptors, timers, signals and worker threads (CPython).

The gateways run every device and every core on this loop, in the manner of Klipper's host
reactor: a handler is called when its file descriptor is readable; a timer's callback gets the
time it was due and returns when it wants to run next (`NEVER` to sleep until someone updates
it); heavy work (a map rebuild, a plan) runs in a worker thread and its result comes back *on
the loop*, through a self-pipe, so no core is ever touched by two threads.  SIGINT and SIGTERM
start the shutdown chain: safe-stop actions first (stop the base), then the rest (close ports,
flush logs), each one even if an earlier one failed.

Nothing here may block: the loop's worst stall (the longest time one handler, timer or result
callback held it) is measured, named and kept in `stats`, for the benchmark and the logs.
"""

from __future__ import annotations

import logging
import math
import os
import select
import signal
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

NOW = 0.0  # a waketime that is already due
NEVER = math.inf  # a waketime that never comes (until update_timer)

log = logging.getLogger("nightstand.reactor")


class ReactorError(RuntimeError):
    """A misuse of the reactor (a closed fd registered twice, a timer from another reactor)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class Timer:
    """A registered timer; `waketime` is when its callback runs next (NEVER: not scheduled)."""

    def __init__(self, callback: Callable[[float], float], waketime: float, name: str) -> None:
        self.callback = callback
        self.waketime = waketime
        self.name = name

    def __repr__(self) -> str:
        return f"Timer({self.name}, waketime={self.waketime})"


class FdHandler:
    """A registered file descriptor; `callback(eventtime)` runs when it is readable (or hung up)."""

    def __init__(self, fd: int, callback: Callable[[float], None], name: str) -> None:
        self.fd = fd
        self.callback = callback
        self.name = name

    def __repr__(self) -> str:
        return f"FdHandler({self.name}, fd={self.fd})"


class Job:
    """Work handed to a worker thread; its result (or exception) is delivered on the loop."""

    def __init__(self, name: str, on_done: Callable[[Any], None] | None,
                 on_error: Callable[[BaseException], None] | None) -> None:  # fmt: skip
        self.name = name
        self.on_done = on_done
        self.on_error = on_error
        self.cancelled = False
        self.done = False
        self.future: Future | None = None

    def cancel(self) -> None:
        """Its result will not be delivered (the thread itself runs to its end)."""
        self.cancelled = True


class ReactorStats:
    """What the loop has done, and its worst stall (the project's one stats shape)."""

    def __init__(self) -> None:
        self.passes = 0
        self.timer_calls = 0
        self.fd_calls = 0
        self.jobs_started = 0
        self.jobs_done = 0
        self.jobs_failed = 0
        self.callback_errors = 0
        self.max_stall_s = 0.0  # the longest one callback held the loop
        self.max_stall_name = ""  # ... and which callback that was
        self.max_late_s = 0.0  # the latest a timer ran after its waketime

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class Reactor:
    NOW = NOW
    NEVER = NEVER

    def __init__(self, clock: Callable[[], float] = time.monotonic, workers: int = 2) -> None:
        self.monotonic = clock
        self.stats = ReactorStats()
        self._timers: list[Timer] = []
        self._fds: dict[int, FdHandler] = {}
        self._poll = select.poll()
        self._workers = workers
        self._pool: ThreadPoolExecutor | None = None
        self._finished: deque[Job] = deque()  # filled by worker threads, drained on the loop
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._poll.register(self._wake_r, select.POLLIN)
        self._safe_stops: list[tuple[str, Callable[[str], None]]] = []
        self._shutdowns: list[tuple[str, Callable[[str], None]]] = []
        self._signalled: int | None = None
        self._old_handlers: dict[int, Any] = {}
        self._running = False
        self.shutdown_reason: str | None = None
        self.error: BaseException | None = None  # the exception that stopped the loop, if any

    # -- timers ----------------------------------------------------------------------------------
    def add_timer(self, callback: Callable[[float], float], waketime: float = NOW,
                  name: str | None = None) -> Timer:  # fmt: skip
        t = Timer(callback, waketime, name or getattr(callback, "__qualname__", "timer"))
        self._timers.append(t)
        return t

    def update_timer(self, timer: Timer, waketime: float) -> None:
        if timer not in self._timers:
            raise ReactorError(f"{timer!r} is not registered with this reactor")
        timer.waketime = waketime

    def remove_timer(self, timer: Timer) -> None:
        if timer in self._timers:
            self._timers.remove(timer)

    # -- file descriptors ------------------------------------------------------------------------
    def add_reader(self, fd: int, callback: Callable[[float], None],
                   name: str | None = None) -> FdHandler:  # fmt: skip
        if fd in self._fds:
            raise ReactorError(f"fd {fd} already has a handler ({self._fds[fd].name})")
        h = FdHandler(fd, callback, name or getattr(callback, "__qualname__", f"fd {fd}"))
        self._fds[fd] = h
        self._poll.register(fd, select.POLLIN | select.POLLPRI)
        return h

    def remove_reader(self, handler: FdHandler) -> None:
        if self._fds.get(handler.fd) is handler:
            del self._fds[handler.fd]
            try:
                self._poll.unregister(handler.fd)
            except (KeyError, ValueError):  # the fd was closed already
                pass

    # -- worker threads --------------------------------------------------------------------------
    def run_in_thread(self, fn: Callable[..., Any], *args: Any,
                      on_done: Callable[[Any], None] | None = None,
                      on_error: Callable[[BaseException], None] | None = None,
                      name: str | None = None) -> Job:  # fmt: skip
        """Run fn(*args) off the loop; on_done(result) or on_error(exc) runs later, on the loop.

        Without on_error an exception in fn stops the loop (it is a bug, not a result)."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self._workers, thread_name_prefix="reactor-worker")
        job = Job(name or getattr(fn, "__qualname__", "job"), on_done, on_error)
        job.future = self._pool.submit(fn, *args)
        job.future.add_done_callback(lambda _f, job=job: self._deliver(job))
        self.stats.jobs_started += 1
        return job

    def call_from_thread(self, fn: Callable[..., Any], *args: Any, name: str | None = None) -> Job:
        """Run fn(*args) on the loop, soon: safe from any thread (a web or MQTT server's).

        An exception in fn stops the loop, as any handler's would."""
        job = Job(name or getattr(fn, "__qualname__", "call"), lambda _r: fn(*args), None)
        job.future = Future()
        job.future.set_result(None)
        self._deliver(job)
        return job

    def _deliver(self, job: Job) -> None:  # a worker thread
        self._finished.append(job)
        self._wake()

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"\0")
        except BlockingIOError:  # the pipe is full: the loop is already awake
            pass
        except OSError:  # closed at the very end
            pass

    def _drain_finished(self) -> None:
        try:
            while os.read(self._wake_r, 4096):
                pass
        except BlockingIOError:
            pass
        if self._signalled is not None:
            sig, self._signalled = self._signalled, None
            self.shutdown(f"signal {signal.Signals(sig).name}")
            return
        while self._finished:
            job = self._finished.popleft()
            job.done = True
            if job.cancelled:
                continue
            assert job.future is not None
            exc = job.future.exception()
            if exc is None:
                self.stats.jobs_done += 1
                if job.on_done is not None:
                    self._call(job.on_done, job.future.result(), name=f"{job.name} (result)")
            else:
                self.stats.jobs_failed += 1
                if job.on_error is None:
                    self._fail(f"worker job {job.name} raised {exc!r}", exc)
                else:
                    self._call(job.on_error, exc, name=f"{job.name} (error)")
            if not self._running:
                return

    # -- signals and shutdown --------------------------------------------------------------------
    def on_safe_stop(self, name: str, action: Callable[[str], None]) -> None:
        """action(reason) runs first at shutdown (stop the base, release actuators)."""
        self._safe_stops.append((name, action))

    def on_shutdown(self, name: str, action: Callable[[str], None]) -> None:
        """action(reason) runs after every safe stop (close ports, write state, flush logs)."""
        self._shutdowns.append((name, action))

    def handle_signals(self, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        """SIGINT/SIGTERM start the shutdown chain from the loop (main thread only)."""
        for sig in signals:
            self._old_handlers[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, _frame: object) -> None:
        # A Python signal handler runs between two bytecodes of the main thread: only note it
        # and wake the poll; the chain itself runs on the loop.
        self._signalled = signum
        self._wake()

    def shutdown(self, reason: str) -> None:
        """Run the safe stops, then the shutdowns (once), and end run()."""
        if self.shutdown_reason is not None:
            return
        self.shutdown_reason = reason
        log.info("shutting down", extra={"event": "shutdown", "reason": reason})
        for name, action in self._safe_stops + self._shutdowns:
            try:
                action(reason)
            except Exception as e:  # the next stop must still run
                self.stats.callback_errors += 1
                extra = {"event": "shutdown_step_failed", "reason": repr(e)}
                log.exception("shutdown step %s failed", name, extra=extra)
        self._running = False

    def _fail(self, reason: str, exc: BaseException) -> None:
        self.stats.callback_errors += 1
        if self.error is None:
            self.error = exc
        log.error(reason, exc_info=exc, extra={"event": "loop_error", "reason": reason})
        self.shutdown(reason)

    # -- the loop --------------------------------------------------------------------------------
    def _call(self, fn: Callable[[Any], Any], arg: Any, name: str) -> Any:
        start = self.monotonic()
        try:
            return fn(arg)
        except Exception as e:  # any error in a handler: safe stop, then out
            self._fail(f"{name} raised {e!r}", e)
            return None
        finally:
            held = self.monotonic() - start
            if held > self.stats.max_stall_s:
                self.stats.max_stall_s = held
                self.stats.max_stall_name = name

    def _run_timers(self) -> float:
        """Run every due timer; return the next waketime."""
        now = self.monotonic()
        for t in list(self._timers):
            if not self._running:
                return NOW
            if t.waketime > now or t not in self._timers:
                continue
            late = now - t.waketime if t.waketime > NOW else 0.0
            self.stats.max_late_s = max(self.stats.max_late_s, late)
            self.stats.timer_calls += 1
            due = t.waketime
            t.waketime = NEVER  # a callback that raises is not run again
            nxt = self._call(t.callback, due, name=t.name)
            if isinstance(nxt, (int, float)) and not math.isnan(nxt):
                # the callback may have called update_timer itself: the sooner wins
                t.waketime = min(t.waketime, float(nxt))
            now = self.monotonic()
        return min((t.waketime for t in self._timers), default=NEVER)

    def run(self) -> str:
        """Run until shutdown(); returns its reason (self.error: the exception that ended it)."""
        self._running = True
        try:
            while self._running:
                self.stats.passes += 1
                nxt = self._run_timers()
                if not self._running:
                    break
                wait = nxt - self.monotonic()
                if wait == math.inf:
                    timeout_ms = -1
                else:
                    timeout_ms = max(0, math.ceil(wait * 1000))
                for fd, _mask in self._poll.poll(timeout_ms):
                    if not self._running:
                        break
                    if fd == self._wake_r:
                        self._drain_finished()
                        continue
                    h = self._fds.get(fd)
                    if h is None:
                        continue
                    self.stats.fd_calls += 1
                    self._call(h.callback, self.monotonic(), name=h.name)
        except BaseException as e:  # KeyboardInterrupt without handle_signals, or a bug here
            self.error = self.error or e
            self.shutdown(f"loop stopped by {e!r}")
            raise
        return self.shutdown_reason or "stopped"

    def close(self) -> None:
        """Give back the pipe, the threads and the signal handlers (after run())."""
        for sig, old in self._old_handlers.items():
            signal.signal(sig, old)
        self._old_handlers = {}
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> Reactor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
