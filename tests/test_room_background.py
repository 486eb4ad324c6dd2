"""The learnt background kept across a restart of the room gateway (host/room/learnt.py).

The file on its own: a saved background round-trips to the very picture (and to the same static
map); one of another calibration, another shape, or damaged in any of the ways a state file can
be, is refused with its reason; `calibrate camera` drops it.

The real process on the emulated home: the camera was calibrated with the room's chair at its
old place, and it has since been moved for good.  The gateway (`[camera] absorb_s` short, so
the test takes seconds) learns the move, is killed, and started again: its first obstacle map
has no ghost at the chair's old place and has the chair at its new one.  Started once more with
the file damaged, it says why in a log line and its first map has the ghost again (what every
restart gave before the background was kept).
"""

from __future__ import annotations

import base64
import dataclasses
import functools
import hashlib
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from test_vision_support import _calibration, empty_frames, grid, markers, perception

from bench.room_rig import Gateway, RobotRadio, make_config
from host.config import ConfigError, loads
from host.gateway.settings import read_room
from host.gateway.templates import ROOM_TOML
from host.room import install, learnt
from host.room.replay import ReplayError, read
from host.statedir import StateDir
from host.vision.perception import RoomPerception
from host.vision.upkeep import UpkeepConfig
from sim_devices.world.geometry import Rect
from sim_devices.world.room import default_room

pytestmark = pytest.mark.timeout(120)

ABSORB_S = 2.0  # [camera] absorb_s for the process test
NEW_CHAIR = (2.9, 2.7, 0.5, 0.5)  # where the chair stands now (it was calibrated at its old place)
QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'


@functools.cache
def _calib() -> dict:
    return _calibration().to_dict()


def _ident(p: RoomPerception) -> str:
    """What the gateway would compute for an installation with `p`'s recorded reference (each
    rendering of the empty room has its own noise, so each perception() its own reference)."""
    return learnt.identity(p.reference.small, _calib(), [m.__dict__ for m in markers()])


# -- the file --------------------------------------------------------------------------------------
def test_a_saved_background_round_trips_to_the_same_picture_and_static_map(tmp_path: Path) -> None:
    p = perception()
    rng = np.random.default_rng(5)
    small = p.reference.small.copy()
    small[100:140, 200:260] = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)  # "learnt"
    state = StateDir(tmp_path)
    ident = _ident(p)
    assert ident == _ident(p)  # the same installation, the same identity
    state.write_json(learnt.BACKGROUND_FILE, learnt.document(small, ident, 0.25, now=0.0))
    got = learnt.load(state, ident, small.shape)
    assert got is not None and got.learnt_at == "1970-01-01T00:00:00Z" and got.absorbed_m2 == 0.25
    assert got.small.dtype == np.uint8 and np.array_equal(got.small, small)  # lossless
    # restored: the perception's reference and static map are what that picture gives
    q = perception()
    q.restore(got.small)
    assert np.array_equal(q.reference.small, small)
    assert np.array_equal(q.static, q._build_static(small))
    assert np.array_equal(q.upkeep.working, small)  # upkeep goes on from it
    assert learnt.load(StateDir(tmp_path / "fresh"), ident, small.shape) is None


def test_another_calibration_or_a_damaged_file_is_refused_with_its_reason(tmp_path: Path) -> None:
    p = perception()
    small = p.reference.small
    state = StateDir(tmp_path)
    ident = _ident(p)
    path = state.file(learnt.BACKGROUND_FILE)
    good = learnt.document(small, ident, 0.1)

    def refused(doc_or_bytes: dict | bytes, ident: str = ident, shape=small.shape) -> str:
        if isinstance(doc_or_bytes, dict):
            state.write_json(learnt.BACKGROUND_FILE, doc_or_bytes)
        else:
            path.write_bytes(doc_or_bytes)
        with pytest.raises(learnt.BackgroundRefused) as e:
            learnt.load(state, ident, shape)
        return e.value.reason

    # another calibration: a moved camera, or another empty-room reference
    moved = dataclasses.replace(markers()[0], x=markers()[0].x + 0.01).__dict__
    other = learnt.identity(small, _calib(), [moved, *[m.__dict__ for m in markers()[1:]]])
    assert other != ident
    assert "another camera calibration" in refused(good, ident=other)
    recal = json.loads(json.dumps(_calib()))
    recal["H"][0][0] *= 1.001  # a camera nudged and calibrated again, the same markers
    recalibrated = learnt.identity(small, recal, [m.__dict__ for m in markers()])
    assert recalibrated != ident
    assert "another camera calibration" in refused(good, ident=recalibrated)
    brighter = learnt.identity(np.clip(small.astype(int) + 1, 0, 255).astype(np.uint8),
                               _calib(), [m.__dict__ for m in markers()])  # fmt: skip
    assert brighter != ident
    assert "another camera calibration" in refused(good, ident=brighter)
    assert "picture" in refused(good, shape=(small.shape[0] // 2, small.shape[1] // 2, 3))
    # damaged: cut short, not ours, a picture that is not its checksum's or does not decode
    state.write_json(learnt.BACKGROUND_FILE, good)
    whole = path.read_bytes()
    assert "damaged" in refused(whole[: len(whole) // 2])
    assert "not a nightstand-background" in refused({**good, "format": "nightstand-camera"})
    png = bytearray(base64.b64decode(good["png"]))
    png[len(png) // 2] ^= 0xFF
    flipped = {**good, "png": base64.b64encode(bytes(png)).decode()}
    assert "checksum" in refused(flipped)
    junk = base64.b64encode(b"not a png").decode()
    undecodable = {**good, "png": junk, "png_sha256": hashlib.sha256(b"not a png").hexdigest()}
    assert "does not decode" in refused(undecodable)
    assert "base64" in refused({**good, "png": "%%%"})
    # and a good one is taken again
    state.write_json(learnt.BACKGROUND_FILE, good)
    assert learnt.load(state, ident, small.shape) is not None


def test_restore_refuses_another_shape_and_leaves_the_recorded_reference() -> None:
    p = perception()
    before = p.static.copy()
    with pytest.raises(ValueError, match="learnt background"):
        p.restore(np.zeros((10, 10, 3), np.uint8))
    assert np.array_equal(p.static, before) and p.reference.full is not None


def test_calibrating_the_camera_again_drops_the_learnt_background(tmp_path: Path) -> None:
    state = StateDir(tmp_path)
    p = perception()
    state.write_json(learnt.BACKGROUND_FILE, learnt.document(p.reference.small, _ident(p), 0.1))
    said: list[str] = []
    install.save_camera(str(tmp_path), empty_frames(), markers(), say=said.append)
    assert not state.file(learnt.BACKGROUND_FILE).exists()
    assert any("dropped the background learnt" in line for line in said)


def test_absorb_s_is_a_checked_room_option_defaulting_to_the_upkeep_s() -> None:
    base = loads(ROOM_TOML, "room.toml", tempfile.gettempdir())
    assert read_room(base).camera.absorb_s == UpkeepConfig().absorb_s
    for bad in ("0.5", "7200.0", '"soon"'):
        text = ROOM_TOML.replace("absorb_s = 30.0", f"absorb_s = {bad}")
        with pytest.raises(ConfigError, match=r"camera\.absorb_s"):
            read_room(loads(text, "room.toml", tempfile.gettempdir()))


# -- the gateway process ---------------------------------------------------------------------------
def _scenario(tmp: Path) -> Path:
    """QUIET in the default room with its chair moved for good."""
    x, y, w, h = NEW_CHAIR
    room = default_room()
    lines = [QUIET, "[room]", f"width = {room.width}", f"height = {room.height}"]
    for f in room.furniture:
        r = f.rect
        cx, cy = (x, y) if f.name == "chair" else (r.cx, r.cy)
        lines += ["[[room.furniture]]", f'name = "{f.name}"', f'kind = "{f.kind}"',
                  f"x = {cx}", f"y = {cy}", f"w = {r.w}", f"h = {r.h}",
                  f"theta_deg = {math.degrees(r.theta)}", f"height_m = {f.height_m}"]  # fmt: skip
    for key, p in (("base", room.base), ("bedside", room.bedside)):
        deg = math.degrees(p.theta)
        lines += [f"[room.{key}]", f"x = {p.x}", f"y = {p.y}", f"theta_deg = {deg}"]
    path = tmp / "moved.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _cells(rect: Rect, shrink: float = 0.08) -> tuple[np.ndarray, np.ndarray]:
    gx, gy = grid().centres()
    inner = Rect(rect.cx, rect.cy, rect.w - 2 * shrink, rect.h - 2 * shrink, rect.theta)
    return np.nonzero(np.vectorize(inner.contains)(gx, gy))


def _first_map(rec: Path) -> np.ndarray | None:
    """The first obstacle map a recording holds (as the planner got it), None if none yet."""
    try:
        r = read(str(rec))
    except ReplayError:  # not written far enough yet
        return None
    for topic, _seq, _t, data in r.messages:
        if topic == "/map":
            doc = json.loads(data)
            cells = np.frombuffer(base64.b64decode(doc["data"]), np.uint8)
            return cells.reshape(-1, doc["column_count"]) > 0
    return None


class _Every:
    """A condition tried at most every `s` seconds (reading a recording is not free)."""

    def __init__(self, cond, s: float = 0.5) -> None:
        self.cond, self.s, self.at = cond, s, 0.0

    def __call__(self) -> bool:
        if time.monotonic() - self.at < self.s:
            return False
        self.at = time.monotonic()
        return bool(self.cond())


def _run_until(robot: RobotRadio, gw: Gateway, cond, timeout: float, what: str) -> None:
    def check() -> bool:
        if gw.proc.poll() is not None:
            raise AssertionError(f"the gateway exited: {gw.log_path.read_text()[-1500:]}")
        return cond()

    robot.run_until(check, timeout, what)


def test_a_restart_starts_from_the_learnt_background_not_the_ghost(tmp_path: Path) -> None:
    from sim_devices.home import Home

    old = default_room().furniture[[f.name for f in default_room().furniture].index("chair")].rect
    new = Rect(NEW_CHAIR[0], NEW_CHAIR[1], NEW_CHAIR[2], NEW_CHAIR[3], old.theta)
    t0 = time.monotonic()
    with Home(str(_scenario(tmp_path))) as home:
        assert home.scenario.room.clearance(*NEW_CHAIR[:2], 0.1) < 0  # the chair is there now
        cfg = make_config(home, tmp_path / "room", calibrated_room=default_room())
        text = cfg.read_text()
        assert "absorb_s = 30.0" in text
        cfg.write_text(text.replace("absorb_s = 30.0", f"absorb_s = {ABSORB_S}"))
        state = StateDir(tmp_path / "room" / "state")
        saved = state.file(learnt.BACKGROUND_FILE)
        robot = RobotRadio(home, tmp_path / "room" / "radio.key")
        runs: list[Gateway] = []

        def start(rec: str) -> Gateway:
            runs.append(Gateway(cfg, ("--record", str(tmp_path / rec))))
            return runs[-1]

        try:
            # -- the first run: the recorded reference has the chair at its old place
            gw = start("first.mcap")
            _run_until(robot, gw, lambda: gw.events("background_learnt") and saved.exists(), 40,
                       "the move learnt and kept")  # fmt: skip
            assert gw.events("background_recorded")  # it started from the empty room as recorded
            doc = state.read_json(learnt.BACKGROUND_FILE)
            assert doc["absorbed_m2"] > 0.2  # both places of a 0.5 m chair
            gw.kill()  # no goodbye: it was kept when it was learnt
            # -- restarted: from the learnt background
            gw = start("second.mcap")
            _run_until(robot, gw, lambda: gw.events("background_restored"), 20, "the restore")
            _run_until(robot, gw, _Every(lambda: _first_map(tmp_path / "second.mcap") is not None),
                       20, "a map after the restart")  # fmt: skip
            gw.stop()
            status = json.loads(state.file("status.json").read_text())
            assert status["sections"]["background"]["learnt"] == doc["learnt"]
            # -- restarted with the file damaged: refused with its reason, the ghost is back
            saved.write_bytes(saved.read_bytes()[:1000])
            gw = start("third.mcap")
            _run_until(robot, gw, lambda: gw.events("background_refused"), 20, "the refusal")
            _run_until(robot, gw, _Every(lambda: _first_map(tmp_path / "third.mcap") is not None),
                       20, "a map after the refused restore")  # fmt: skip
            gw.stop()
        finally:
            for g in runs:
                if g.proc.poll() is None:
                    g.stop()
            robot.close()
    refusal = runs[2].events("background_refused")[0]
    assert "damaged" in refusal["reason"] and refusal["using"].startswith("the recorded")
    restored = runs[1].events("background_restored")[0]
    assert restored["learnt"] == doc["learnt"]
    old_cells, new_cells = _cells(old), _cells(new)
    first, second, third = (_first_map(tmp_path / f) for f in ("first.mcap", "second.mcap",
                                                               "third.mcap"))  # fmt: skip
    ghost = [float(m[old_cells].mean()) for m in (first, second, third)]
    chair = [float(m[new_cells].mean()) for m in (first, second, third)]
    took = time.monotonic() - t0
    print(f"\nblocked share of the chair's old place in the first map: first start "
          f"{ghost[0]:.2f}, restart from the learnt background {ghost[1]:.2f}, restart refused "
          f"{ghost[2]:.2f}; its new place {chair[0]:.2f} / {chair[1]:.2f} / {chair[2]:.2f}; "
          f"{took:.0f} s")  # fmt: skip
    # without the learnt background (the first start, and a restart that refuses it) the old
    # place is a ghost; with it, it is floor, and the chair stands at its new place in both
    assert ghost[0] > 0.9 and ghost[2] > 0.9, ghost
    assert ghost[1] < 0.05, ghost
    assert min(chair) > 0.9, chair
