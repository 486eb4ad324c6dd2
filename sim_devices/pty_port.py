"""An emulated device's serial port: a real pseudo-terminal behind a stable path.

The gateway opens `path` (a symlink to the pty's slave) with pyserial exactly as it would open
/dev/ttyACM0.  Bytes the device writes are paced at the configured baud rate (a pty is otherwise
infinitely fast, which would hide latency and buffering problems) and pass through the link's
faults.  `disconnect()` removes the device as an unplugged cable does: the pty goes away (the
host's reads fail) and a new one appears behind the same path when it comes back.

With `strict_baud`, the rate the host set on its end (termios, which a pty shares between its
two ends) must be the device's: bytes either way at another rate arrive as garbage (zeros,
as a UART reads a wrong-rate wire: framing errors and breaks), counted in `baud_garbled`.

Not thread-safe: one emulator thread owns a port.  Every wait is bounded by a timeout.  The
LinkFaults object is shared, not copied: changing its fields at run time changes the faults.
"""

from __future__ import annotations

import errno
import os
import random
import select
import termios
import time
import tty
from collections import deque

from .faults import ByteMangler, LinkFaults

READ_CHUNK = 4096
# termios speed codes -> bits per second (the rates a host may set)
_SPEEDS = {getattr(termios, f"B{r}"): r for r in (1200, 2400, 4800, 9600, 19200, 38400, 57600,
                                                  115200, 230400, 460800, 921600)}  # fmt: skip


class PtyPort:
    def __init__(
        self,
        path: str,
        baud: int = 115200,
        faults: LinkFaults | None = None,
        seed: int = 0,
        strict_baud: bool = False,
    ) -> None:
        self.path = path
        self.baud = baud
        self.strict_baud = strict_baud
        self.baud_garbled = 0
        self.faults = faults or LinkFaults()
        rng = random.Random(seed)
        self._rx = ByteMangler(self.faults.rx, rng)
        self._tx = ByteMangler(self.faults.tx, rng)
        self._rx_delayed: deque[tuple[float, bytes]] = deque()
        self._tx_queue: deque[tuple[float, bytes, int]] = deque()  # due, bytes, sent at baud
        self._tx_free_at = 0.0  # when the emulated UART finishes sending what is queued
        self._master = -1
        self._slave = -1
        self._down_until = 0.0
        self._next_disconnect = (
            time.monotonic() + self.faults.disconnect_every_s
            if self.faults.disconnect_every_s
            else float("inf")
        )
        self.connects = 0
        self.bytes_in = 0
        self.bytes_out = 0
        self.overrun = 0  # bytes dropped because the host did not read them
        self._open()

    # -- lifecycle --------------------------------------------------------------------------------
    def _open(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no CR/LF translation before a client sets its mode
        os.set_blocking(self._master, False)
        tmp = f"{self.path}.tmp{os.getpid()}"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(self._slave), tmp)
        os.replace(tmp, self.path)  # atomic: a client never sees the path missing while up
        self.connects += 1

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def close(self) -> None:
        self._close_fds()
        if os.path.lexists(self.path):
            os.unlink(self.path)

    @property
    def connected(self) -> bool:
        return self._master >= 0

    def disconnect(self, for_s: float) -> None:
        """Unplug now; plug back in after `for_s` seconds (at the same path)."""
        self._close_fds()
        if os.path.lexists(self.path):
            os.unlink(self.path)
        self._rx_delayed.clear()
        self._tx_queue.clear()
        self._down_until = time.monotonic() + for_s

    def _maybe_reconnect(self, now: float) -> None:
        if not self.connected and now >= self._down_until:
            self._open()
        if self.connected and now >= self._next_disconnect:
            self._next_disconnect = now + self.faults.disconnect_every_s
            self.disconnect(self.faults.disconnect_for_s)

    def fileno(self) -> int:
        return self._master

    def host_baud(self) -> int | None:
        """The rate the host set on its end of the pty (None: not a rate we know)."""
        if not self.connected:
            return None
        try:
            return _SPEEDS.get(termios.tcgetattr(self._master)[4])
        except termios.error:
            return None

    def _at_rate(self, data: bytes, baud: int | None = None) -> bytes:
        """What crosses the wire when both ends agree on the rate; zeros when they do not.
        `baud`: the device's rate when it sent them (default: now)."""
        if not self.strict_baud or not data or self.host_baud() == (baud or self.baud):
            return data
        self.baud_garbled += len(data)
        return bytes(len(data))

    # -- I/O --------------------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        """Queue bytes from the device to the host (paced at the baud rate, with faults)."""
        if not self.connected or not data:
            return
        now = time.monotonic()
        start = max(now, self._tx_free_at) + self._tx.delay_s()
        self._tx_free_at = start + len(data) * 10.0 / self.baud
        self._tx_queue.append((self._tx_free_at, self._tx.apply(data), self.baud))
        self.pump()

    def pump(self) -> None:
        """Deliver what is due.  Call from the device loop; next_deadline() says when."""
        now = time.monotonic()
        self._maybe_reconnect(now)
        while self.connected and self._tx_queue and self._tx_queue[0][0] <= now:
            _, data, baud = self._tx_queue.popleft()
            self._write_now(self._at_rate(data, baud))

    def _write_now(self, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + 0.005
        while view:
            try:
                n = os.write(self._master, view)
                self.bytes_out += n
                view = view[n:]
            except BlockingIOError:
                # The host is not reading and the pty's buffer is full.  A real device's UART
                # would overrun the host's buffer too: give it a few ms, then drop and count, so
                # that one stalled host never stalls the emulator thread (or a second device).
                if time.monotonic() >= deadline:
                    self.overrun += len(view)
                    return
                select.select([], [self._master], [], 0.001)
            except OSError as e:
                if e.errno in (errno.EIO, errno.EBADF):
                    return
                raise

    def read(self, timeout: float) -> bytes:
        """Bytes from the host (after faults and delay), waiting at most `timeout` seconds."""
        now = time.monotonic()
        self._maybe_reconnect(now)
        out = bytearray()
        while self._rx_delayed and self._rx_delayed[0][0] <= now:
            out += self._rx_delayed.popleft()[1]
        if out:
            return bytes(out)
        wait = min(timeout, max(0.0, self.next_deadline() - now))
        if not self.connected:
            time.sleep(wait)
            return b""
        r, _, _ = select.select([self._master], [], [], wait)
        if not r:
            return b""
        try:
            data = os.read(self._master, READ_CHUNK)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as e:
            if e.errno == errno.EIO:  # no client has the port open right now
                time.sleep(wait)
                return b""
            raise
        self.bytes_in += len(data)
        data = self._rx.apply(self._at_rate(data))
        delay = self._rx.delay_s()
        if delay:
            self._rx_delayed.append((time.monotonic() + delay, data))
            return b""
        return data

    def next_deadline(self) -> float:
        """Monotonic time of the next queued delivery or scheduled (dis)connection."""
        t = self._next_disconnect if self.connected else self._down_until
        if self._tx_queue:
            t = min(t, self._tx_queue[0][0])
        if self._rx_delayed:
            t = min(t, self._rx_delayed[0][0])
        return t

    def stats(self) -> dict[str, int]:
        return {
            "bytes_in": self.bytes_in,
            "bytes_out": self.bytes_out,
            "connects": self.connects,
            "corrupted": self._rx.corrupted + self._tx.corrupted,
            "dropped": self._rx.dropped + self._tx.dropped,
            "overrun": self.overrun,
            "baud_garbled": self.baud_garbled,
        }
