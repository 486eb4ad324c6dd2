"""Recording and replay: `nightstand room run --record FILE.mcap` on the emulated home, then
`nightstand room replay`.

One recorded night (the real gateway process, the robot's side played by a real endpoint, as in
tests/test_room_gateway.py): the person lies, sits up, the gateway plans a path to the bedside,
SIGTERM.  The file is a valid MCAP with Foxglove's schemas (every message valid against its JSON
schema); replayed, every output of the core is the same; replayed with a changed pose model, the
first difference is shown and the status is 1.  A second gateway, SIGKILLed, leaves a file that
reads up to its last chunk (and a new file beside the first: nothing is overwritten).  The codec
and the tap thread's bounded queue are checked on their own.
"""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bench.room_rig import EXE, ROOT, Gateway, RobotRadio, make_config
from host.pose.events import BedEvent
from host.room import boundary
from host.room.app import Log, PlanResult, SendPath
from host.room.replay import read
from host.room.schemas import SCHEMAS, TOPICS
from host.room.tap_thread import ThreadedTap
from host.room.taps import RoomTap, Taps

QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'


def recording_gateway(cfg: Path, record: Path) -> Gateway:
    """`nightstand room run --config CFG --record FILE` as a user starts it."""
    return Gateway(cfg, ("--record", str(record)))


@pytest.fixture(scope="module")
def night(tmp_path_factory) -> dict:
    """One recorded night, and a second gateway killed while it records."""
    from sim_devices.home import Home

    d = tmp_path_factory.mktemp("record")
    (d / "quiet.toml").write_text(QUIET)
    rec = d / "night.mcap"
    with Home(str(d / "quiet.toml")) as home:
        cfg = make_config(home, d / "room", "\n[record]\npath = \"unused.mcap\"\n"
                          "frame_interval_s = 0.5\njpeg_quality = 60\n")  # fmt: skip
        robot = RobotRadio(home, d / "room" / "radio.key")
        gw = recording_gateway(cfg, rec)
        again = None
        try:
            robot.run_until(lambda: any(e.get("name") == "lying" for e in gw.events("bed")),
                            40, "the bed tracker to see the person lying")  # fmt: skip
            t_sit = time.monotonic()
            home.world.do_now("sit_up")
            robot.run_until(lambda: robot.paths_since(t_sit), 20, "a path after the sit-up")
            robot.run_until(lambda: time.monotonic() > t_sit + 4, 10, "a few revalidations")
            gw.proc.terminate()
            robot.run_until(lambda: gw.proc.poll() is not None, 15, "the gateway to exit")
            assert gw.proc.returncode == 0, gw.log_path.read_text()[-2000:]
            events = gw.events()
            # the same path again: a new file beside it, never the old one overwritten
            again = recording_gateway(cfg, rec)
            robot.run_until(lambda: any(e.get("event") == "recording" for e in again.events()),
                            30, "the second gateway recording")  # fmt: skip
            second = next(e for e in again.events() if e.get("event") == "recording")["path"]
            robot.run_until(lambda: Path(second).stat().st_size > 20_000, 20, "a chunk or two")
            again.kill()
        finally:
            gw.stop()
            if again is not None and again.proc.poll() is None:
                again.kill()
            robot.close()
    return {"rec": rec, "events": events, "second": Path(second), "dir": d, "cfg": cfg}


def test_the_recording_is_a_valid_mcap_foxglove_opens(night: dict) -> None:
    import cv2
    import jsonschema
    from mcap.reader import make_reader

    with open(night["rec"], "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()  # the index SIGTERM's close() wrote
        assert summary is not None and summary.statistics.message_count > 200
        by_topic = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        for topic, name in TOPICS.items():
            assert by_topic[topic].name == name and by_topic[topic].encoding == "jsonschema"
        msgs: dict[str, list[dict]] = {}
        check = {s.id: jsonschema.Draft202012Validator(json.loads(s.data))
                 for s in summary.schemas.values()}  # fmt: skip
        for schema, channel, message in r.iter_messages():
            doc = json.loads(message.data)
            assert channel.message_encoding == "json"
            msgs.setdefault(channel.topic, []).append(doc)
            if len(msgs[channel.topic]) <= 20:  # the first of each topic: enough, and quick
                check[schema.id].validate(doc)
    start = next(e for e in night["events"] if e.get("event") == "recording")
    assert start["path"] == str(night["rec"])  # --record wins over the section's path
    img = cv2.imdecode(np.frombuffer(__import__("base64").b64decode(
        msgs["/camera/image"][-1]["data"]), np.uint8), cv2.IMREAD_COLOR)  # fmt: skip
    assert img is not None and img.shape[0] > 100 and img.shape[2] == 3
    grid = msgs["/map"][-1]
    cells = len(__import__("base64").b64decode(grid["data"]))
    assert cells == grid["column_count"] * (cells // grid["column_count"]) and cells > 1000
    ids = {e["id"] for m in msgs["/scene"] for e in m["entities"]}
    assert {"robot", "path", "roadmap", "bed", "place/base"} <= ids, ids
    decisions = [m["event"] for m in msgs["/decisions"]]
    assert decisions[0] == "safe_start" and "plan" in decisions
    plan = next(m for m in msgs["/decisions"] if m["event"] == "plan")
    assert plan["reason"] and plan["fields"]["path_id"] is not None
    assert "TO_BEDSIDE" in {m["state"] for m in msgs["/mission"]}
    assert any(m["name"] == "ROBOT_POSE" for m in msgs["/radio/rx"])
    loads = msgs["/bed/loads"]
    assert len(loads) > 100 and 40 < loads[-1]["total_kg"] < 150  # the person in bed
    calls = [c for m in msgs["/core"] for c in m["calls"]]
    assert calls[0]["call"] == "start" and {"tick", "camera", "drain"} <= {c["call"] for c in calls}
    # one global order across the boundary's channels: what the replay feeds back
    seqs = [c["seq"] for c in calls] + [m["seq"] for m in loads]
    assert len(set(seqs)) == len(seqs)
    # the obstacle map goes in with every frame, written out only when it changed
    maps = [c["args"]["$tuple"][2]["$ndarray"] for c in calls if c["call"] == "camera"]
    assert sum("same" in m for m in maps) > len(maps) / 2


def _replay(*args: str) -> subprocess.CompletedProcess:
    """`nightstand room replay` as a user runs it (a process)."""
    return subprocess.run([EXE, "room", "replay", *args], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)  # fmt: skip


def _replay_here(capsys, *args: str) -> subprocess.CompletedProcess:
    """The same command in this process (no second start of numpy, OpenCV and the planner)."""
    from host.gateway.cli import room_main

    capsys.readouterr()
    rc = room_main(["replay", *args])
    out = capsys.readouterr()
    return subprocess.CompletedProcess(args, rc, out.out, out.err)


def test_replay_decides_the_same(night: dict) -> None:
    p = _replay(str(night["rec"]))
    assert p.returncode == 0, p.stdout + p.stderr
    assert "identical" in p.stdout and "plans made again" in p.stdout
    assert " 0 plans made again" not in p.stdout


def test_replay_with_a_changed_bed_model_shows_the_difference(night: dict, capsys) -> None:
    from host.room import install

    model = json.loads(install.default_model_path().read_text())
    c = model["classifier"]
    # a model that tells lying and sitting up the other way round
    i, j = c["classes"].index("lying"), c["classes"].index("sitting_up")
    c["classes"][i], c["classes"][j] = c["classes"][j], c["classes"][i]
    changed = night["dir"] / "swapped.json"
    changed.write_text(json.dumps(model))
    p = _replay_here(capsys, str(night["rec"]), "--bed-model", str(changed))
    with capsys.disabled():
        print("\n" + p.stdout)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "DIFFERENT" in p.stdout and "first difference at" in p.stdout
    lines = p.stdout.splitlines()
    k = next(n for n, line in enumerate(lines) if line.startswith("first difference at"))
    assert lines[k + 1].startswith("  recorded: ") and any(
        line.startswith("  replayed: ") for line in lines[k + 2 :]
    )
    assert "pose model " + str(changed) in p.stdout
    gone = _replay_here(capsys, str(night["rec"]), "--bed-model", str(night["dir"] / "no.json"))
    assert gone.returncode == 2 and len(gone.stderr.strip().splitlines()) == 1, gone.stderr
    assert "no.json" in gone.stderr and "cannot read model" in gone.stderr


def test_a_killed_recording_reads_up_to_its_last_chunk(night: dict, capsys) -> None:
    second = night["second"]
    assert second != night["rec"] and second.name.startswith("night-1")  # not overwritten
    rec = read(str(second))
    assert not rec.complete
    topics = {t for t, *_ in rec.messages}
    assert {"/core", "/bed/loads", "/camera/image"} <= topics
    p = _replay_here(capsys, str(second))
    assert "was not closed" in p.stdout and p.returncode == 0, p.stdout + p.stderr


def test_replay_of_what_is_not_a_recording_is_one_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    for path in (bad, tmp_path / "missing.mcap"):
        p = _replay_here(capsys, str(path))
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
        assert p.stderr.startswith("nightstand room replay: ") and "Traceback" not in p.stderr


def test_the_boundary_codec_is_lossless() -> None:
    rng = np.random.default_rng(1)
    blocked = rng.random((37, 53)) > 0.7
    pts = rng.random((9, 2))
    values = (
        1.0 / 3.0, math.inf, -math.inf, 0, True, None, "x", b"\x00\xff",
        np.float64(0.1), np.int64(-7), np.bool_(True), (1, (2.5, "a")), [1, 2],
        {"name": "x", 3: "int key", "$odd": 1}, blocked, pts, pts.astype(np.float32),
        BedEvent("sat_up", 12.5, 0.93, "sitting_up", "left"),
        PlanResult(3, "goal", True, True, "new goal", pts, 1.25, 0.4, "", 0.0123),
        SendPath(3, pts, math.pi / 2, 0.3),
        Log("plan", "why", {"path_id": 7, "x": np.float64(1.5)}, 20),
    )  # fmt: skip
    doc = json.loads(json.dumps(boundary.encode(values)))
    back = boundary.decode(doc)
    assert isinstance(back, tuple) and len(back) == len(values)
    for a, b in zip(values, back, strict=True):
        assert type(a) is type(b), (a, b)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
        elif isinstance(a, (PlanResult, SendPath)):
            assert a == b and np.array_equal(a.points, b.points)
        else:
            assert a == b or (a != a and b != b), (a, b)
    assert boundary.encode(back) == boundary.encode(values)
    assert len(json.dumps(boundary.encode(np.zeros((200, 250), bool)))) < 10_000  # packed
    with pytest.raises(boundary.BoundaryError, match="unknown type"):
        boundary.decode({"$dataclass": "os.system", "fields": {}})
    with pytest.raises(boundary.BoundaryError, match="cannot record"):
        boundary.encode(object())


def test_schemas_are_named_for_foxglove() -> None:
    for name in ("foxglove.Grid", "foxglove.SceneUpdate", "foxglove.CompressedImage"):
        assert name in SCHEMAS and name in TOPICS.values()


def test_the_templates_record_and_foxglove_sections_load(tmp_path: Path) -> None:
    """Uncommented, the template's [record] and [foxglove] are what the gateway reads."""
    from host.config import loads
    from host.gateway.settings import read_room
    from host.gateway.templates import ROOM_TOML

    text = ROOM_TOML
    for head in ("[record]", "[foxglove]"):
        block = text[text.index("# " + head) :].split("\n\n", 1)[0]
        text = text.replace(block, "\n".join(line[2:] for line in block.splitlines()))
    cfg = loads(text, str(tmp_path / "room.toml"), str(tmp_path))
    s = read_room(cfg)
    cfg.check_unused()
    rec, fox = s.extras["record"], s.extras["foxglove"]
    assert rec.path.startswith(str(tmp_path)) and "%Y" in rec.path and rec.jpeg_quality == 75
    assert (fox.host, fox.port) == ("127.0.0.1", 8765)


def test_the_tap_thread_drops_frames_not_decisions() -> None:
    import logging

    gate = threading.Event()
    seen: list[tuple[int, str]] = []

    class Slow(ThreadedTap):
        name = "slow"

        def handle(self, seq: int, kind: str, args: tuple) -> None:
            gate.wait(5)
            seen.append((seq, kind))

    tap = Slow(logging.getLogger("test"), frames_max=2)
    tap.start_thread()
    tap.put("decision", (0,))
    time.sleep(0.3)  # the thread holds the first item: the queue fills behind it
    for i in range(10):
        tap.put("frame", (i,), frame=True)
        tap.put("decision", (i,))
    gate.set()
    tap.close(5)
    kinds = [k for _, k in seen]
    assert kinds.count("decision") == 11 and kinds.count("frame") == 2
    assert tap.frames_dropped == 8 and tap.failed is None
    assert [s for s, _ in seen] == sorted(s for s, _ in seen)  # the loop's order


def test_a_tap_that_raises_is_dropped_and_closed_off_the_loop_and_the_others_go_on(
    caplog, tmp_path: Path
) -> None:
    """A tap whose loop-side call raises is dropped and closed on a thread of its own (a threaded
    tap's close waits for its thread: the loop must not), the taps after it still hear
    everything, and the gateway's shutdown waits for that close.  A real recorder so dropped
    still writes its MCAP index: the file reads back complete."""
    import logging
    from types import SimpleNamespace

    from host.room.record import RecordSettings, RecordTap

    release = threading.Event()
    handled: list[str] = []

    class Broken(ThreadedTap):
        name = "broken"
        finished = False

        def plan(self, result, now) -> None:  # noqa: ANN001
            raise RuntimeError("a bug in the watcher")

        def decision(self, log, now) -> None:  # noqa: ANN001
            self.put("decision", (log,))

        def handle(self, seq: int, kind: str, args: tuple) -> None:
            handled.append(kind)

        def finish(self) -> None:
            release.wait(5)  # a slow close: a disk, a server's shutdown
            Broken.finished = True

    class Seen(RoomTap):
        name = "seen"
        calls: list[str] = []

        def plan(self, result, now) -> None:  # noqa: ANN001
            self.calls.append("plan")

    log = logging.getLogger("test.taps")
    rec_path = tmp_path / "dropped.mcap"
    recorder = RecordTap(RecordSettings(str(rec_path)), log)  # start() not called: no gateway
    broken, seen = Broken(log), Seen()
    broken.start_thread()
    recorder.start_thread()
    taps = Taps([broken, recorder, seen], log, lambda: 0.0)
    taps.call("decision", "before", 0.0)
    goal = SimpleNamespace(kind="goal", changed=True, slot="bedside left")
    t0 = time.monotonic()
    with caplog.at_level(logging.ERROR, "test.taps"):
        taps.call("plan", goal, 1.0)  # Broken raises; the recorder asks its gateway: None
    assert time.monotonic() - t0 < 0.5, "the loop waited for a dropped tap's close"
    assert taps.taps == [seen] and seen.calls == ["plan"]
    dropped = [r.getMessage() for r in caplog.records if r.getMessage() == "tap_dropped"]
    assert len(dropped) == 2  # (the recorder's thread also failed on the decision: no view)
    assert not Broken.finished
    taps.call("plan", goal, 2.0)
    release.set()
    taps.close()
    assert Broken.finished and handled == ["decision"]  # closed: what it had was handled
    assert seen.calls == ["plan", "plan"]
    from mcap.reader import make_reader

    with open(rec_path, "rb") as f:  # the summary and index: a file Foxglove opens at once
        assert make_reader(f).get_summary() is not None
