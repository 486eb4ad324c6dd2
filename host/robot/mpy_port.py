"""A serial device path opened the way pyserial would, on MicroPython's unix port and CPython.

    port = SerialPort("/dev/ttyUSB0", baud=9600)
    port.maintain(now)                 # (re)opens when down and the backoff has passed
    data = port.read(20)               # waits at most 20 ms; b"" when nothing (or the port is down)
    port.write(data, 200)              # False (and the port closed) if it could not be written
    port.close()
    port.watch(poller)                 # keep this port's descriptor in a caller's select.poll

What it does: open(path, "r+b") (MicroPython's unix port has no os.open/fcntl, but its open()
returns a FileIO with a file descriptor), termios raw mode (8 data bits, no parity, no echo, no
line editing, no CR/LF translation), the baud rate, and VMIN = VTIME = 0 so that a read returns
at once with whatever is there (the unix port cannot set O_NONBLOCK); select.poll() provides the
waiting, with a timeout on every read and write.  POLLHUP/POLLERR (a USB adapter unplugged, the
emulator's pty gone) or an OSError closes the port; maintain() reopens it after `reopen_min_s`,
doubling the wait after each failed attempt up to `reopen_max_s`, back to the minimum once open.
`last_error` says why the port is down.

Limits: POSIX termios only (the unix port on Linux / macOS; a board's UART is machine.UART
instead); a write is given to the kernel in one call once poll() says the port is writable, so a
device that stops reading with the kernel's buffer nearly full can still block that one write;
no flow control, no break, no modem lines.
"""

import select
import sys
import termios

try:
    import tty  # CPython: setraw lives here
except ImportError:
    tty = None

# termios.VMIN / VTIME where the module has them (CPython), else Linux's / BSD's indices.
if hasattr(termios, "VMIN"):
    _VMIN, _VTIME = termios.VMIN, termios.VTIME
elif sys.platform == "darwin":
    _VMIN, _VTIME = 16, 17
else:
    _VMIN, _VTIME = 6, 5
_ERRORS = (OSError, termios.error) if hasattr(termios, "error") else (OSError,)
_BAD = select.POLLHUP | select.POLLERR


def _setraw(fd):
    if hasattr(termios, "setraw"):
        termios.setraw(fd)  # MicroPython
    else:
        tty.setraw(fd)


class SerialPort:
    """A reopening raw serial port on a device path; see the module docstring."""

    def __init__(self, path, baud=9600, reopen_min_s=0.1, reopen_max_s=2.0, chunk=256):
        speed = getattr(termios, "B%d" % baud, None) if isinstance(baud, int) else None
        if speed is None:
            raise ValueError(
                "baud = %r: not a rate this termios knows (9600, 115200, ...)" % (baud,)
            )
        if not 0 < reopen_min_s <= reopen_max_s:
            raise ValueError(
                "reopen_min_s = %r, reopen_max_s = %r: need 0 < min <= max"
                % (reopen_min_s, reopen_max_s)
            )
        self.path = path
        self.baud = baud
        self.reopen_min_s = reopen_min_s
        self.reopen_max_s = reopen_max_s
        self.opens = 0  # successful opens
        self.failures = 0  # failed opens and ports lost
        self.last_error = "not opened yet"
        self._speed = speed
        self._f = None
        self._poll = None
        self._wpoll = None
        self._next_try = None  # None: try at the next maintain()
        self._wait = reopen_min_s
        self._buf = bytearray(chunk)  # reads land here: no allocation when nothing arrived
        self._watcher = None  # a caller's select.poll: the open port is registered in it

    @property
    def connected(self):
        return self._f is not None

    def watch(self, poller):
        """Keep the port's file in `poller` (POLLIN) while it is open: one poll for many ports."""
        self._watcher = poller
        if self._f is not None:
            poller.register(self._f, select.POLLIN)

    def owns(self, obj):
        """Whether a poll result's object (MicroPython: the file; CPython: its descriptor) is
        this port's."""
        f = self._f
        return f is not None and (obj is f or obj == f.fileno())

    def next_deadline(self):
        """When maintain() will next try to open (None while open or when it may try now)."""
        return None if self._f is not None else self._next_try

    def maintain(self, now):
        """(Re)open if down and due; True when the port was opened by this call."""
        if self._f is not None:
            return False
        if self._next_try is not None and now < self._next_try:
            return False
        try:
            self._open()
        except _ERRORS as e:
            self._fail("open %s: %s" % (self.path, e), now)
            return False
        self.opens += 1
        self._wait = self.reopen_min_s
        self._next_try = None
        self.last_error = ""
        return True

    def _open(self):
        f = open(self.path, "r+b", buffering=0) if tty is not None else open(self.path, "r+b")
        try:
            fd = f.fileno()
            _setraw(fd)
            attr = termios.tcgetattr(fd)
            attr[4] = attr[5] = self._speed
            attr[6][_VMIN] = 0
            attr[6][_VTIME] = 0
            termios.tcsetattr(fd, termios.TCSANOW, attr)
            p = select.poll()
            p.register(f, select.POLLIN)
            w = select.poll()
            w.register(f, select.POLLOUT)
        except BaseException:
            f.close()
            raise
        self._f = f
        self._poll = p
        self._wpoll = w
        if self._watcher is not None:
            self._watcher.register(f, select.POLLIN)

    def _fail(self, why, now):
        self.failures += 1
        self.last_error = why
        self._drop()
        if now is not None:
            self._next_try = now + self._wait
            self._wait = min(self._wait * 2, self.reopen_max_s)

    def _drop(self):
        f = self._f
        self._f = None
        self._poll = None
        self._wpoll = None
        if f is not None:
            if self._watcher is not None:
                try:
                    self._watcher.unregister(f)
                except _ERRORS + (KeyError, ValueError):
                    pass
            try:
                f.close()
            except _ERRORS:
                pass

    def lost(self, why, now):
        """Close after a failure seen by the caller (or by read/write); reopen after backoff."""
        self._fail(why, now)

    def read(self, timeout_ms, now=None):
        """Bytes that arrived within timeout_ms (b"" if none or the port is down)."""
        n = self.readinto(timeout_ms, now)
        return bytes(self._buf[:n]) if n else b""

    def readinto(self, timeout_ms, now=None):
        """Like read(), into self.buffer; returns the count (0 if none or the port is down)."""
        if self._f is None:
            return 0
        try:
            ready = self._poll.poll(int(timeout_ms))
            if not ready:
                return 0
            if ready[0][1] & _BAD:
                self._fail("%s hung up (device gone)" % self.path, now)
                return 0
            n = self._f.readinto(self._buf)
        except _ERRORS as e:
            self._fail("read %s: %s" % (self.path, e), now)
            return 0
        return n or 0

    @property
    def buffer(self):
        return self._buf

    def write(self, data, timeout_ms=500, now=None):
        """Write all of data within timeout_ms; False (port closed) if it could not."""
        if not data:
            return True
        if self._f is None:
            return False
        try:
            while data:
                ready = self._wpoll.poll(int(timeout_ms))
                if not ready or ready[0][1] & _BAD:
                    self._fail("write %s: not writable within %d ms" % (self.path, timeout_ms), now)
                    return False
                n = self._f.write(data)
                # MicroPython writes it all; CPython's unbuffered FileIO may take part of it.
                if n is None or n >= len(data):
                    break
                data = data[n:]
        except _ERRORS as e:
            self._fail("write %s: %s" % (self.path, e), now)
            return False
        return True

    def write_now(self, data):
        """One write straight to the device: no poll(), nothing allocated (the SIGINT path, when
        the heap may be locked).  Can block only while the kernel's buffer is full; False if the
        port is down or the write failed (the port is left as it is)."""
        f = self._f
        if f is None:
            return False
        try:
            f.write(data)
        except _ERRORS:
            return False
        return True

    def close(self):
        self._drop()
        self.last_error = "closed"
