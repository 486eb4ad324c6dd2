"""`nightstand room ...` and `nightstand robot ...`: set up and check a gateway.

nightstand room init DIR [--key FILE] [--force]    commented room.toml + a new radio key
nightstand robot init DIR --key ROOM/radio.key     robot.toml + a copy of the room's key
nightstand room check [--config FILE]              load and validate, as `run` will
nightstand robot run [--config FILE]               the robot gateway (host/robot/gateway.py)
nightstand room calibrate camera [--frames 4]      the empty room's frames -> camera.json
nightstand room calibrate bed --known-kg KG [--step tare|weight]   tare, known weight -> bed.json
nightstand room enrol [--seconds 20]               the person lying still -> baseline.json
nightstand room run [--record FILE.mcap]           the room gateway (host/room/gateway.py)
nightstand room replay FILE.mcap [--bed-model M]   decide again from a recording, report changes
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from host import logs
from host.config import ConfigError
from host.statedir import StateError, new_key, read_key, write_key

from . import status
from .settings import load_gateway_config
from .templates import TEMPLATES, render


def build_parser(side: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=f"nightstand {side}", description=f"the {side} gateway: set it up and check it"
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    init = sub.add_parser("init", help=f"write a commented {TEMPLATES[side][0]} and the radio key")
    init.add_argument("dir", help="the folder for the config (created if needed)")
    init.add_argument("--key", help="use this radio key (the other side's radio.key) instead of "
                                    "a new one")  # fmt: skip
    init.add_argument("--force", action="store_true", help="overwrite an existing config")
    init.add_argument("--devices", metavar="FILE",
                      help="take the devices from this device map (what `nightstand sim "
                           "--devices-out` writes) instead of listing them")  # fmt: skip
    check = sub.add_parser("check", help="load and validate the config, as `run` will")
    check.add_argument("--config", default=TEMPLATES[side][0], help="the config file")
    if side == "room":
        _room_run_parser(sub)
    status = sub.add_parser("status", help="what the running gateway says: devices, state")
    where = status.add_mutually_exclusive_group()
    where.add_argument("--config", default=TEMPLATES[side][0],
                       help="the config file (its state_dir holds the status)")  # fmt: skip
    where.add_argument("--state-dir", help="the state directory itself")
    status.add_argument("--json", action="store_true", help="the status file as it is")
    if side == "robot":
        _add_robot_run(sub)
    if side == "room":
        _add_install_commands(sub)
    return p


def _add_robot_run(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser("run", help="run the robot gateway (until SIGINT/SIGTERM)")
    run.add_argument("--config", default=TEMPLATES["robot"][0], help="the config file")
    logs.add_arguments(run)


def _robot_run(side: str, args: argparse.Namespace) -> int:
    from host.robot.gateway import RobotGateway  # the gateway's modules only when it runs

    settings = load_gateway_config(args.config, side)
    return RobotGateway(settings, log_level=args.log_level).run()


def _add_install_commands(sub: argparse._SubParsersAction) -> None:
    """`calibrate camera|bed` and `enrol` (host/room/install.py): the installer's steps."""
    cal = sub.add_parser("calibrate", help="calibrate the camera or the bed's load cells")
    what = cal.add_subparsers(dest="what", required=True)
    cam = what.add_parser("camera", help="the floor and the camera, from the empty room")
    cam.add_argument("--config", default="room.toml", help="the config file")
    cam.add_argument("--frames", type=int, default=4, help="frames to average (1..30)")
    bed = what.add_parser("bed", help="the four load cells: the empty bed, then a known weight")
    bed.add_argument("--config", default="room.toml", help="the config file")
    bed.add_argument("--known-kg", type=float, help="the known weight, kg (for the weight step)")
    bed.add_argument(
        "--step",
        choices=["tare", "weight"],
        help="one step only, for scripts (default: both, waiting for Enter between)",
    )
    enrol = sub.add_parser("enrol", help="the person's lying baseline (they lie still)")
    enrol.add_argument("--config", default="room.toml", help="the config file")
    enrol.add_argument("--seconds", type=float, default=20.0, help="how long they lie still")


def _calibrate(side: str, args: argparse.Namespace) -> int:
    from host.room import install
    from host.vision.calibration import FloorMarkerSpec

    settings = load_gateway_config(args.config, side)
    sd = settings.state_dir
    if args.what == "camera":
        if not 1 <= args.frames <= 30:
            raise install.InstallError(f"--frames {args.frames}: 1 to 30 frames")
        markers = [FloorMarkerSpec(**m) for m in settings.install.markers]
        install.calibrate_camera(sd, settings.devices.camera, markers, args.frames)
        return 0
    url = settings.devices.bedsense
    if args.step in (None, "weight") and args.known_kg is None:
        raise install.InstallError("--known-kg KG: the weight you will put on the bed (kg)")
    if args.step in (None, "tare"):
        install.calibrate_bed_tare(sd, url)
    if args.step is None:
        input(f"put the {args.known_kg:g} kg in the middle of the bed, then press Enter: ")
    if args.step in (None, "weight"):
        install.calibrate_bed_weight(sd, url, args.known_kg)
    if args.step == "tare":
        kg = f"{args.known_kg:g}" if args.known_kg else "KG"
        print(f"next: {kg} kg on the middle of the bed, then: nightstand room calibrate bed "
              f"--config {args.config} --known-kg {kg} --step weight")  # fmt: skip
    return 0


def _enrol(side: str, args: argparse.Namespace) -> int:
    from host.room import install

    settings = load_gateway_config(args.config, side)
    install.enrol(settings.state_dir, settings.devices.bedsense, args.seconds)
    return 0


def _init(side: str, args: argparse.Namespace) -> int:
    folder = Path(args.dir)
    name = TEMPLATES[side][0]
    devices = str(Path(args.devices).resolve()) if args.devices else None
    text = render(side, devices)
    cfg_path, key_path = folder / name, folder / "radio.key"
    if cfg_path.exists() and not args.force:
        print(f"nightstand {side} init: {cfg_path} exists; --force to overwrite it",
              file=sys.stderr)  # fmt: skip
        return 2
    key = read_key(args.key) if args.key else None  # refused here if short or readable by others
    folder.mkdir(parents=True, exist_ok=True)
    cfg_path.write_text(text)
    if key is not None:
        write_key(key_path, key)
        how = f"copied from {args.key}"
    elif key_path.exists() and not args.force:
        read_key(key_path)
        how = "kept (it was already there)"
    else:
        write_key(key_path, new_key())
        how = "new, 32 random bytes"
    other = "robot" if side == "room" else "room"
    if devices:
        print(f"wrote {cfg_path}: its devices come from {devices}")
    else:
        print(f"wrote {cfg_path}: edit [devices] for this machine's ports")
    print(f"radio key {key_path} ({how}, mode 0600)")
    if key is None:
        print(f"the {other} side needs the same key: copy it there (scp -p) and run "
              f"`nightstand {other} init DIR --key radio.key`")  # fmt: skip
    print(f"then: nightstand {side} check --config {cfg_path}")
    return 0


def _check(side: str, args: argparse.Namespace) -> int:
    settings = load_gateway_config(args.config, side)
    key = read_key(settings.radio.key_file)
    print(f"{args.config}: OK ({side} gateway)")
    for k, v in vars(settings.devices).items():
        print(f"  {k:<11} {v}")
    print(f"  radio key   {settings.radio.key_file} ({len(key)} bytes)")
    print(f"  state dir   {settings.state_dir}")
    print(f"  log file    {settings.logging.file} (level {settings.logging.level})")
    return 0


def _status(side: str, args: argparse.Namespace) -> int:
    state_dir = args.state_dir or load_gateway_config(args.config, side).state_dir
    doc = status.read(state_dir)
    if doc.get("gateway") != side:
        raise StateError(f"{state_dir} holds the {doc.get('gateway')} gateway's status, not the "
                         f"{side} gateway's: check state_dir in the configs")  # fmt: skip
    print(json.dumps(doc, indent=1) if args.json else status.render(doc))
    return 0 if status.healthy(doc) else 1


def _room_run_parser(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser("run", help="run the room gateway (until SIGINT/SIGTERM)")
    run.add_argument("--config", default=TEMPLATES["room"][0], help="the config file")
    run.add_argument(
        "--log-level", choices=["debug", "info", "warning", "error"], default=None,
        help="debug, info, warning or error (default: the config's, or info)",
    )  # fmt: skip
    run.add_argument("--record", metavar="FILE.mcap",
                     help="record the night for `room replay` and Foxglove (the [record] "
                          "section's settings, this path)")  # fmt: skip
    rep = sub.add_parser("replay", help="decide again from a recording; say where it differs")
    rep.add_argument("recording", help="the FILE.mcap `room run --record` wrote")
    rep.add_argument("--config", help="take the settings from this room.toml instead of the "
                                      "recording's")  # fmt: skip
    rep.add_argument(
        "--bed-model",
        metavar="MODEL.json",
        help="replay with this pose model instead of the recorded one",
    )
    rep.add_argument(
        "--show", type=int, default=3, metavar="N", help="differences to show in full (default 3)"
    )


def _room_run(side: str, args: argparse.Namespace) -> int:
    from host.room.gateway import RoomGateway  # numpy, cv2: only for `run`

    settings = load_gateway_config(args.config, side)
    if args.record:
        from host.room import record

        settings.extras["record"] = record.with_path(args.record, settings.extras.get("record"))
    try:
        gateway = RoomGateway(settings, log_level=args.log_level)
    except ValueError as e:  # a calibration, model or state file that is not what it must be
        print(f"nightstand room run: {getattr(e, 'reason', None) or e}", file=sys.stderr)
        return 2
    return gateway.run()


def _room_replay(side: str, args: argparse.Namespace) -> int:
    from host.room import replay  # numpy, the planner: only for `replay`

    return replay.main(args.recording, args.config, args.bed_model, args.show)


def main(side: str, argv: list[str] | None) -> int:
    args = build_parser(side).parse_args(argv)
    commands = {"init": _init, "check": _check, "status": _status}
    if side == "robot":
        commands["run"] = _robot_run
    if side == "room":
        commands.update(run=_room_run, calibrate=_calibrate, enrol=_enrol, replay=_room_replay)
    try:
        return commands[args.cmd](side, args)
    except (ConfigError, StateError) as e:  # an InstallError is a StateError
        print(f"nightstand {side} {args.cmd}: {e.reason}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"nightstand {side} {args.cmd}: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, EOFError):
        print(f"nightstand {side} {args.cmd}: interrupted; nothing was saved by this step",
              file=sys.stderr)  # fmt: skip
        return 130


def room_main(argv: list[str] | None = None) -> int:
    return main("room", argv)


def robot_main(argv: list[str] | None = None) -> int:
    return main("robot", argv)
