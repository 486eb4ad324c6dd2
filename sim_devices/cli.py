"""`nightstand sim`: run the emulated home until Ctrl-C or SIGTERM.

    nightstand sim [--scenario NAME|FILE.toml] [--faults SPEC] [--backend python|avr]
                   [--devices-out FILE] [--dir DIR]

Prints the device map (TOML) once everything is up, writes it to --devices-out if given, then
runs.  On SIGINT/SIGTERM everything is shut down and the runtime directory removed.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import threading

from .faults import FaultSpecError
from .home import Home, HomeError
from .world import scenario as scenarios


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="nightstand sim", description=__doc__.split("\n\n")[0])
    builtin = ", ".join(scenarios.available())
    p.add_argument("--scenario", default="paper", help=f"built-in ({builtin}) or a .toml file")
    p.add_argument("--faults", default="", help="e.g. 'all:drop=0.001;pioneer:disconnect=30/2'")
    p.add_argument("--backend", choices=["python", "avr"], default="python",
                   help="boards emulated in Python, or the real firmware on simavr")  # fmt: skip
    p.add_argument("--devices-out", help="write the device map (TOML) here")
    p.add_argument("--radios", choices=["ready", "factory"], default="ready",
                   help="the XBees set up already, or out of the box for `nightstand radio "
                   "setup` (transparent mode, 9600 baud)")  # fmt: skip
    p.add_argument("--dir", help="runtime directory for the pty links (default: a new temp dir)")
    return p


def _write_atomically(path: str, text: str) -> None:
    """A gateway that reads the map while it is written sees the old one or the new one whole."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".devices-", dir=folder)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        home = Home(args.scenario, args.faults, args.backend, args.dir,
                    radios=args.radios).start()  # fmt: skip
    except (scenarios.ScenarioError, FaultSpecError, HomeError) as e:
        print(f"nightstand sim: {e}", file=sys.stderr)
        return 2
    try:
        text = home.device_map_toml()
        if args.devices_out:
            try:
                _write_atomically(args.devices_out, text)
            except OSError as e:
                print(f"nightstand sim: cannot write --devices-out: {e}", file=sys.stderr)
                return 2
        sys.stdout.write(text)
        sys.stdout.flush()
        while not stop.wait(0.5):
            failed = home.failures()
            if failed:  # a device that died must not look alive to the gateways
                for name, why in failed.items():
                    print(f"nightstand sim: {name} failed: {why}", file=sys.stderr)
                return 1
        return 0
    finally:
        home.stop()
