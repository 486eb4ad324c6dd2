"""`nightstand radio setup [PORT] --side room|robot [--config FILE]`: set up an XBee for a gateway.

Everything it needs comes from that gateway's config: the port (`[devices] xbee_room` or
`xbee_robot`) unless given, the link's baud rate and protocol (`[radio]`) and the shared key
(`[radio] key_file`), from which both sides derive the same PAN id.  The room's radio becomes
the ZigBee coordinator, the robot's joins it.  `--link-key FILE` also turns on the radios' own
link encryption (ZigBee EE=1 with that 128-bit key, the same file on both sides); the
gateways sign every frame either way.  `--dry-run` says what it would change and changes nothing.
"""

from __future__ import annotations

import argparse
import sys

from host.config import ConfigError
from host.gateway.settings import load_gateway_config
from host.gateway.templates import TEMPLATES
from host.radio import setup as S
from host.statedir import StateError, read_key
from protocol.wire import xbee as X


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="nightstand radio", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("setup", help="set up an XBee (factory-fresh or not) for a gateway")
    s.add_argument("port", nargs="?", help="the radio's port or URL (default: the config's)")
    s.add_argument("--side", choices=("room", "robot"), required=True,
                   help="whose radio this is (the room's coordinates the network)")  # fmt: skip
    s.add_argument("--config", help="the gateway's config (default: room.toml / robot.toml)")
    s.add_argument("--name", help="the node name (NI), default 'NS ROOM' / 'NS ROBOT'")
    s.add_argument("--link-key", metavar="FILE",
                   help="ZigBee link encryption with this 32-hex-digit key file")  # fmt: skip
    s.add_argument("--dry-run", action="store_true", help="say what would change, change nothing")
    return p


def _target(args: argparse.Namespace) -> tuple[str, S.Target]:
    path = args.config or TEMPLATES[args.side][0]
    settings = load_gateway_config(path, args.side)
    radio = settings.radio
    key = read_key(radio.key_file)
    port = args.port or getattr(settings.devices, f"xbee_{args.side}")
    link_key = None
    if args.link_key:
        link_key = read_key(args.link_key)
        if len(link_key) != 16:
            raise StateError(f"--link-key {args.link_key}: a ZigBee link key is 16 bytes (32 hex "
                             f"digits), this one is {len(link_key)}")  # fmt: skip
        if radio.protocol != X.ZIGBEE:
            raise StateError("--link-key: link encryption is set up here for ZigBee radios only")
    name = args.name if args.name is not None else S.NODE_NAMES[args.side]
    if len(name.encode("latin-1", "replace")) > 20:
        raise StateError(f"--name {name!r}: a node name is at most 20 characters")
    return port, S.Target(radio.baud, S.pan_from_key(key, radio.protocol), name,
                          args.side == "room", radio.protocol, link_key)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        port, target = _target(args)
        if args.dry_run:
            found, p = S.find(port, S.likely_bauds(target.baud))
            try:
                S.leave(p, found)
            finally:
                p.close()
            changes = S.plan(found.values, target)
            print(f"found an XBee at {found.baud} baud ({found.mode} mode); would change:"
                  if changes else "nothing to change")  # fmt: skip
            for c in changes:
                print(f"  {c.cmd}: {S.describe(c.cmd, c.old)} -> {S.describe(c.cmd, c.new)}"
                      f" ({c.why})")  # fmt: skip
            return 0
        changes = S.setup(port, target)
    except (ConfigError, StateError, S.SetupError) as e:
        print(f"nightstand radio setup: {getattr(e, 'reason', e)}", file=sys.stderr)
        return 2
    print(f"done: {len(changes)} setting(s) changed and saved (WR)" if changes else "done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
