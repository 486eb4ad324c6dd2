"""The `nightstand` command: one front door, a subcommand per job.

Each subcommand lives in its own module, imported only when it runs (so `nightstand proto`
does not load OpenCV).  `sim` is the emulated home: this front door dispatches to it by name;
the gateways themselves never import sim_devices (tests/test_sim_home.py checks that).
"""

from __future__ import annotations

import importlib
import sys

# subcommand -> (module with main(argv) -> int, or "module:function", one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "room": ("host.gateway.cli:room_main", "the room gateway: init DIR, check, status"),
    "robot": (
        "host.gateway.cli:robot_main",
        "the robot gateway: init DIR --key FILE, check, status",
    ),
    "board": ("host.boards.cli", "a board on a serial port: info PORT (HELLO, STATS, faults)"),
    "radio": ("host.radio.cli", "an XBee for a gateway: setup [PORT] --side room|robot"),
    "proto": ("protocol.cli", "inspect the protocol catalog, decode captured byte streams"),
    "bench": ("host.bench_cli", "benchmarks with a published contract (bench planner ...)"),
    "pose": ("host.pose.cli", "bed pose models: train and evaluate from load-cell recordings"),
    "sim": ("sim_devices.cli", "run the emulated home (every device on a pty, camera, world)"),
}


def usage() -> str:
    lines = ["usage: nightstand COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<8} {help_}" for name, (_, help_) in COMMANDS.items()]
    lines += ["", "`nightstand COMMAND --help` for a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"nightstand: unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module_name, _, func = COMMANDS[name][0].partition(":")
    entry = getattr(importlib.import_module(module_name), func or "main")
    try:
        return entry(rest)
    except BrokenPipeError:  # `nightstand proto decode ... | head`
        return 0
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
