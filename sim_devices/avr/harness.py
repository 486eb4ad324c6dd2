"""Run a board's real firmware ELF on simavr, with its peripherals modelled (the C harness).

`Harness` builds the C harness if needed (incrementally, into the git-ignored build/ folder),
starts it on an ELF, and talks to its control socket:

    with Harness("nightstand", "firmware/build/nightstand-atmega328p.elf") as h:
        port = h.link                       # a pty path: give it to BoardLink / pyserial
        h.control({"cmd": "set", "ir_mv": 2500})
        state = h.get()                     # servo pulse widths, lift pins, resets, ...

The control protocol is JSON lines; sim_devices/avr/README.md documents every command.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC_DIR = HERE / "src"
BUILD_DIR = HERE / "build"
BINARY = BUILD_DIR / "ns-avr-harness"
ROOT = HERE.parent.parent
PINS_DIR = ROOT / "firmware" / "include"
SIMAVR_INCLUDE = Path("/usr/include/simavr")
BOARDS = ("nightstand", "bedsense")
INSTALL_HINT = "apt-get install simavr libsimavr-dev libelf-dev"


class HarnessError(RuntimeError):
    """The harness could not be built, started, or answered with an error."""


# The board framing the bridge decodes to time commands: the firmware's own receiver.
FRAMING_DIR = PINS_DIR.parent / "common"
FRAMING_C = FRAMING_DIR / "ns_frame.c"


def _inputs() -> list[Path]:
    framing = [FRAMING_C, FRAMING_DIR / "ns_frame.h", FRAMING_DIR / "ns_proto.h"]
    return (
        sorted(SRC_DIR.glob("*.c"))
        + sorted(SRC_DIR.glob("*.h"))
        + [PINS_DIR / "ns_pins.h"]
        + framing
    )


def missing_tools() -> str | None:
    """Why the harness cannot be built here, or None."""
    if not (shutil.which("cc") or shutil.which("gcc")):
        return f"no C compiler (cc) found: install build-essential and {INSTALL_HINT}"
    if not (SIMAVR_INCLUDE / "sim_avr.h").exists():
        return f"simavr headers not found in {SIMAVR_INCLUDE}: {INSTALL_HINT}"
    if not (SIMAVR_INCLUDE / "avr_twi.h").exists() or not Path("/usr/include/gelf.h").exists():
        return f"libsimavr/libelf development headers missing: {INSTALL_HINT}"
    return None


def build(force: bool = False) -> Path:
    """Compiles the C harness if any source is newer than the binary; returns its path.

    Safe to call from parallel test processes: one builds under a lock, the others wait.
    """
    why = missing_tools()
    if why:
        raise HarnessError(why)
    BUILD_DIR.mkdir(exist_ok=True)
    with open(BUILD_DIR / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        newest = max(p.stat().st_mtime for p in _inputs())
        if not force and BINARY.exists() and BINARY.stat().st_mtime >= newest:
            return BINARY
        cc = shutil.which("cc") or shutil.which("gcc")
        tmp = BUILD_DIR / f".ns-avr-harness.{os.getpid()}"
        cmd = [
            cc, "-std=gnu11", "-O2", "-g", "-Wall", "-Wextra", "-Wno-unused-parameter",
            f"-I{SIMAVR_INCLUDE}", f"-I{PINS_DIR}", f"-I{FRAMING_DIR}",
            *[str(p) for p in sorted(SRC_DIR.glob("*.c"))], str(FRAMING_C),
            "-o", str(tmp),
            "-lsimavrparts", "-lsimavr", "-lelf", "-lpthread", "-lutil", "-lm",
        ]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            tmp.unlink(missing_ok=True)
            raise HarnessError(
                f"building the simavr harness failed ({INSTALL_HINT} if libraries are "
                f"missing):\n{proc.stderr[-4000:]}"
            )
        os.replace(tmp, BINARY)
        return BINARY


class Harness:
    """One simulated board: the C harness process, its pty link and its control socket."""

    def __init__(
        self,
        board: str,
        elf: str | os.PathLike,
        link: str | os.PathLike | None = None,
        control: str | os.PathLike | None = None,
        mcu: str | None = None,
        speed: float = 1.0,
    ) -> None:
        if board not in BOARDS:
            raise HarnessError(f"unknown board {board!r}: one of {', '.join(BOARDS)}")
        self.board = board
        self.elf = Path(elf)
        self.mcu = mcu
        self.speed = speed
        self._tmp: tempfile.TemporaryDirectory | None = None
        if link is None or control is None:
            # Unix socket paths are limited to 107 bytes: keep them short, under /tmp.
            self._tmp = tempfile.TemporaryDirectory(prefix="ns-avr-", dir="/tmp")
        self.link = str(link) if link else os.path.join(self._tmp.name, f"{board}.tty")
        self.control_path = str(control) if control else os.path.join(self._tmp.name, "ctl.sock")
        self.proc: subprocess.Popen | None = None
        self._sock: socket.socket | None = None
        self._rbuf = b""
        # one request and its answer at a time on the socket: the emulated home asks from its
        # sensor driver and from its control API's thread
        self._lock = threading.Lock()
        self._stderr_path = None

    # ---- lifecycle ----------------------------------------------------------------------------
    def start(self, timeout: float = 20.0) -> Harness:
        if not self.elf.exists():
            raise HarnessError(f"firmware ELF not found: {self.elf} (make -C firmware all)")
        binary = build()
        cmd = [str(binary), "--board", self.board, "--elf", str(self.elf), "--link", self.link,
               "--control", self.control_path, "--speed", repr(self.speed)]  # fmt: skip
        if self.mcu:
            cmd += ["--mcu", self.mcu]
        stderr_dir = self._tmp.name if self._tmp else tempfile.gettempdir()
        self._stderr_path = os.path.join(stderr_dir, f"harness-{os.getpid()}-{id(self)}.log")
        self._stderr = open(self._stderr_path, "w+b")
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._stderr
        )
        line = self._read_ready(timeout)
        if line != f"ready {self.link}":
            self.stop()
            raise HarnessError(f"harness did not start: {line!r}\n{self.stderr_tail()}")
        return self

    def _read_ready(self, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        buf = b""
        fd = self.proc.stdout.fileno()
        while b"\n" not in buf:
            left = deadline - time.monotonic()
            if left <= 0:
                return "(timed out waiting for the ready line)"
            r, _, _ = select.select([fd], [], [], left)
            if r:
                chunk = os.read(fd, 256)
                if not chunk:
                    return f"(exited with {self.proc.wait()})"
                buf += chunk
        return buf.split(b"\n", 1)[0].decode(errors="replace")

    def stderr_tail(self, n: int = 4000) -> str:
        if not self._stderr_path or not os.path.exists(self._stderr_path):
            return ""
        with open(self._stderr_path, "rb") as f:
            return f.read()[-n:].decode(errors="replace")

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, wait (SIGKILL if it does not exit); removes the link and socket if left."""
        if self._sock:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None
        rc = None
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGTERM)
                try:
                    self.proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            rc = self.proc.returncode
            self.proc.stdout.close()
            self._stderr.close()
            self.proc = None
        for path in (self.link, self.control_path):
            # only a crash leaves them behind; never remove anything that is not a link/socket
            if os.path.islink(path) or (os.path.exists(path) and _is_socket(path)):
                with contextlib.suppress(OSError):
                    os.unlink(path)
        if self._tmp:
            self._tmp.cleanup()
            self._tmp = None
        return rc

    def __enter__(self) -> Harness:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- control channel ----------------------------------------------------------------------
    def control(self, request: dict | str, timeout: float = 5.0, **fields: object) -> dict:
        """Sends one request ({"cmd": ...} or a command name plus fields) and returns the answer.

        Raises HarnessError when the harness answers ok=false, dies, or does not answer in time.
        Safe to call from several threads.
        """
        if isinstance(request, str):
            request = {"cmd": request, **fields}
        with self._lock:
            answer = self._exchange(request, timeout)
        if not answer.get("ok"):
            raise HarnessError(f"{request['cmd']}: {answer.get('error')}")
        return answer

    def _exchange(self, request: dict, timeout: float) -> dict:
        if not self.running():
            raise HarnessError(f"the harness is not running\n{self.stderr_tail()}")
        if self._sock is None:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self._sock.settimeout(timeout)
            self._sock.connect(self.control_path)
            self._rbuf = b""
        self._sock.sendall(json.dumps(request).encode() + b"\n")
        deadline = time.monotonic() + timeout
        while b"\n" not in self._rbuf:
            left = deadline - time.monotonic()
            if left <= 0:
                # its answer may still come: a new connection keeps it from answering the next
                self._sock.close()
                self._sock = None
                raise HarnessError(f"no answer to {request} within {timeout} s")
            self._sock.settimeout(left)
            try:
                chunk = self._sock.recv(65536)
            except TimeoutError:
                continue
            if not chunk:
                raise HarnessError(f"control socket closed\n{self.stderr_tail()}")
            self._rbuf += chunk
        line, self._rbuf = self._rbuf.split(b"\n", 1)
        return json.loads(line)

    def get(self) -> dict:
        return self.control({"cmd": "get"})

    def wait_until(self, predicate, timeout: float = 5.0, interval: float = 0.02) -> dict:
        """Polls `get` until predicate(state) is true; returns that state or raises."""
        deadline = time.monotonic() + timeout
        while True:
            state = self.get()
            if predicate(state):
                return state
            if time.monotonic() > deadline:
                raise HarnessError(f"condition not met within {timeout} s; last state: {state}")
            time.sleep(interval)


def _is_socket(path: str) -> bool:
    import stat

    with contextlib.suppress(OSError):
        return stat.S_ISSOCK(os.lstat(path).st_mode)
    return False
