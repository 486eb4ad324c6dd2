"""The gateways' state directory: files that survive a restart, written so that a crash or a
power cut leaves either the old file or the new one, never half of each; one writer per file;
and the radio key, which only its owner may read.

- Writes are atomic: a temporary file in the same folder, fsync, rename over the old one,
  fsync the folder (so the rename itself is on disk).
- `StateDir.lock(name)` takes an advisory lock (`fcntl.flock`) on `name.lock`: a second gateway
  on the same state directory stops at start-up with an error naming the process that holds it.
- Reads refuse a file that is not what we wrote (bad JSON, NaN or infinity, not an object) with
  one clear line saying which file and what to do, rather than starting from a wrong state.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import secrets
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

KEY_BYTES = 32  # what `init` writes
MIN_KEY_BYTES = 16  # what a gateway accepts


class StateError(RuntimeError):
    """A state file (or the key) cannot be used; `reason` says which file, why, and the fix."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, data: bytes, mode: int = 0o644) -> None:
    """Replace `path` by `data` all at once (temporary file, fsync, rename, fsync the folder)."""
    path = Path(path)
    # a name of its own per write: two writers of one file (a worker's and the shutdown's)
    # never share a temporary file
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(name)
    try:
        os.fchmod(fd, mode)  # the umask does not get a say over a key's mode
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
    os.close(fd)
    os.replace(tmp, path)
    fsync_dir(path.parent)


def dumps(obj: Any) -> bytes:
    """Canonical JSON for a state file; NaN and infinity are refused here, before they are
    written, as they would be when read back."""
    try:
        return (json.dumps(obj, allow_nan=False, sort_keys=True, indent=1) + "\n").encode()
    except ValueError as e:
        raise StateError(f"refusing to write a non-finite number into a state file: {e}") from e


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a state file may hold")


def parse(path: str | os.PathLike, data: bytes) -> dict[str, Any]:
    try:
        obj = json.loads(data, parse_constant=_no_constant)
    except (ValueError, UnicodeDecodeError) as e:
        raise StateError(
            f"{path} is damaged ({e}): it was cut short or written by something else; move it "
            "away and the gateway starts from a safe state without it"
        ) from e
    if not isinstance(obj, dict):
        raise StateError(f"{path} holds a JSON {type(obj).__name__}, not an object: move it away")
    return obj


class Lock:
    """An advisory lock held on `path` until release(); its file names the holder."""

    def __init__(self, path: Path, fd: int) -> None:
        self.path = path
        self._fd: int | None = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> Lock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def take_lock(path: str | os.PathLike, what: str) -> Lock:
    """Lock `path` (created if needed) or raise StateError naming the process that holds it."""
    path = Path(path)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        if e.errno not in (errno.EAGAIN, errno.EACCES):
            os.close(fd)
            raise
        holder = os.pread(fd, 512, 0).decode(errors="replace").strip() or "an unknown process"
        os.close(fd)
        raise StateError(
            f"{path} is held by {holder}: only one {what} may use it at a time; stop that one "
            "first (or give this one another state directory)"
        ) from e
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()} ({' '.join(sys.argv)[:400]})\n".encode(), 0)
    return Lock(path, fd)


class StateDir:
    """A gateway's state directory; created (mode 0700) if it is not there."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        try:
            self.path.mkdir(parents=True, exist_ok=True, mode=0o700)
        except OSError as e:
            raise StateError(f"cannot create the state directory {self.path}: {e}") from e
        if not os.access(self.path, os.W_OK):
            raise StateError(f"the state directory {self.path} is not writable by this user")

    def file(self, name: str) -> Path:
        if "/" in name or name.startswith("."):
            raise StateError(f"state file name {name!r}: a plain name inside the state directory")
        return self.path / name

    def lock(self, name: str, what: str = "gateway") -> Lock:
        """One writer: hold `name.lock` for as long as the files of `name` are written."""
        return take_lock(self.file(f"{name}.lock"), what)

    def write_json(self, name: str, obj: Any) -> None:
        atomic_write(self.file(name), dumps(obj))

    def read_json(self, name: str, default: dict[str, Any] | None = None) -> dict[str, Any] | None:
        """The object in `name`, or `default` when there is no such file (a fresh start)."""
        path = self.file(name)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return default
        except OSError as e:
            raise StateError(f"cannot read {path}: {e}") from e
        return parse(path, data)


# -- the radio key --------------------------------------------------------------------------------
def new_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def write_key(path: str | os.PathLike, key: bytes) -> None:
    """The key as hex on one line, mode 0600 (only this user reads it)."""
    atomic_write(path, key.hex().encode() + b"\n", mode=0o600)


def read_key(path: str | os.PathLike) -> bytes:
    """The shared radio key; refused if others can read it, if it is short or not hex."""
    path = Path(path)
    try:
        st = os.stat(path)
        text = path.read_text()
    except FileNotFoundError as e:
        raise StateError(
            f"radio key {path} not found: `nightstand room init DIR` writes one; copy it to the "
            "robot side with `nightstand robot init DIR --key FILE`"
        ) from e
    except (OSError, UnicodeDecodeError) as e:
        raise StateError(f"cannot read radio key {path}: {e}") from e
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise StateError(
            f"radio key {path} can be read by other users (mode {stat.S_IMODE(st.st_mode):04o}): "
            f"anyone who reads it can drive the robot; run: chmod 600 {path}"
        )
    hexkey = text.strip()
    try:
        key = bytes.fromhex(hexkey)
    except ValueError as e:
        raise StateError(
            f"radio key {path} is not hex digits on one line ({e}); write a new one with "
            "`nightstand room init`"
        ) from e
    if len(key) < MIN_KEY_BYTES:
        raise StateError(
            f"radio key {path} is {len(key)} bytes; at least {MIN_KEY_BYTES} are needed "
            f"({KEY_BYTES} is what `nightstand room init` writes)"
        )
    return key
