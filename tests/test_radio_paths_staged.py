"""Paths staged ahead (PathSender.stage / commit, PathReceiver.discard_pending): the chunks go to
the robot while the person lies, and the dispatch is one PATH_COMMIT.  A staged path is never
handed out before its commit; a STOP, a newer path or a restart supersedes it; a chunk that did
not arrive is sent again on MISSING_CHUNK.  Real endpoints (signed, sequenced frames) over the
in-memory radio shim of tests/mpy/check_radio.py."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "mpy"))
import check_radio as C  # noqa: E402

from host.radio.endpoint import PeerRestarted  # noqa: E402
from host.radio.paths import MAX_STAGED, to_mm  # noqa: E402


def counting(w: C.World) -> list[str]:
    """The names of the messages the room sends from now on."""
    sent: list[str] = []
    real = w.room.send
    real_cmd = w.room.command

    def send(name, fields=None):  # noqa: ANN001, ANN202
        sent.append(name)
        return real(name, fields)

    def command(name, fields, now):  # noqa: ANN001, ANN202
        sent.append(name)
        return real_cmd(name, fields, now)

    w.room.send, w.room.command = send, command
    return sent


def ready(w: C.World) -> list[list]:
    return [e for e in w.log if e[:2] == ["robot", "ready"]]


def test_a_staged_path_is_handed_out_only_on_its_commit_which_goes_out_alone() -> None:
    w = C.World()
    sent = counting(w)
    pid = w.sender.stage(C.path_points(30), w.now)
    assert sent == ["PATH_CHUNK"] * 3 and w.sender.staged == [pid]
    w.run(100)
    assert ready(w) == [] and w.receiver.current_path_id is None  # chunks kept, nothing driven
    sent.clear()
    assert w.sender.commit(pid, w.now) == pid
    assert sent == ["PATH_COMMIT"]  # the dispatch: one frame
    w.run(50)
    assert [e[2:4] for e in ready(w)] == [[pid, to_mm(C.path_points(30))]]
    assert [e for e in w.log if e[1] == "delivered"] == [["room", "delivered", pid, 1,
                                                          ["ACCEPTED"]]]  # fmt: skip
    assert sent.count("PATH_CHUNK") == 0 and w.sender.staged == []


def test_a_chunk_lost_on_the_way_is_sent_again_when_the_commit_finds_it_missing() -> None:
    w = C.World()
    real = w.room.send
    lost = []

    def send(name, fields=None):  # noqa: ANN001, ANN202
        if name == "PATH_CHUNK" and fields["index"] == 1 and not lost:
            lost.append(fields["index"])  # the radio lost it: never reaches the robot
            return None
        return real(name, fields)

    w.room.send = send
    pid = w.sender.stage(C.path_points(30), w.now)
    w.run(50)
    w.sender.commit(pid, w.now)
    w.run(100)
    assert [e[2:4] for e in ready(w)] == [[pid, to_mm(C.path_points(30))]]
    (done,) = [e for e in w.log if e[1] == "delivered"]
    assert done[3] == 2 and done[4] == ["MISSING_CHUNK", "ACCEPTED"]


def test_a_stop_a_newer_path_or_a_restart_supersedes_what_was_staged() -> None:
    # the room: a path sent afresh, or a STOP (discard_staged), leaves nothing to commit
    w = C.World()
    a = w.sender.stage(C.path_points(20), w.now)
    b = w.sender.stage(C.path_points(25), w.now)
    assert w.sender.staged == [a, b]
    c = w.sender.send(C.path_points(10), w.now)
    assert w.sender.staged == [] and w.sender.commit(a, w.now) is None
    w.run(100)
    assert [e[2] for e in ready(w)] == [c]  # only the path sent
    d = w.sender.stage(C.path_points(20), w.now)
    w.sender.discard_staged()
    assert w.sender.commit(d, w.now) is None
    # and only the newest MAX_STAGED are kept
    ids = [w.sender.stage(C.path_points(5), w.now) for _ in range(MAX_STAGED + 2)]
    assert w.sender.staged == ids[2:]
    # the robot: a STOP forgets the chunks; a commit then finds them missing and gets them again
    w = C.World()
    pid = w.sender.stage(C.path_points(20), w.now)
    w.run(50)
    w.receiver.discard_pending()
    assert w.receiver.stats.discarded == 1
    w.sender.commit(pid, w.now)
    w.run(100)
    (done,) = [e for e in w.log if e[1] == "delivered"]
    assert done[4] == ["MISSING_CHUNK", "ACCEPTED"]  # not driven from what it had before
    # the room restarted (a new session): the robot forgets what the old one staged
    w = C.World()
    w.sender.stage(C.path_points(20), w.now)
    w.run(50)
    w.receiver.handle(PeerRestarted(1), w.now)
    assert w.receiver.stats.discarded == 1
    assert (
        w.receiver.on_commit(
            {
                "path_id": 1,
                "n_points": 20,
                "n_chunks": 2,
                "crc32": 0,
                "max_speed_mm_s": 300,
                "goal_theta_mrad": 0,
                "flags": 0,
            }  # fmt: skip
        )[0]
        == C.M.PATH_STATUS_MISSING_CHUNK
    )
