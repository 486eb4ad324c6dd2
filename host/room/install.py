"""Installation: what an installer does once before the room gateway runs, and its loaders.

- `calibrate_camera`: frames of the empty room (robot out, nobody in) from the configured
  camera; the floor markers surveyed into `[camera] markers` give the floor homography and the
  camera; saved as `camera.json` (the calibration as host/vision/calibration.py lays it out)
  beside the frames themselves, `reference-N.png` (the empty room the perception subtracts).
  A background the room gateway learnt since the last calibration (`background.json`,
  host/room/learnt.py) belongs to that one: it is deleted.
- `calibrate_bed_tare` / `calibrate_bed_weight`: the bed board's LOAD_SAMPLE frames with the bed
  empty (the tare, kept in `bed-tare.json`), then with a known weight on its middle (the gains):
  `bed.json`, a host/pose/calibration.py Calibration.
- `enrol`: the person lying still for some seconds, through `bed.json`: their lying load and
  centre of pressure, `baseline.json`, which the relative pose features measure against.

The loaders (`load_camera`, `load_bed`, `load_baseline`) are what the room gateway starts from:
a missing or damaged file is one InstallError naming the command that makes it.  `default_model`
is the pose model that ships with the package (host/pose/models/default.json, made by
`python -m tools.make_pose_model`).

Every step reports what it measured through `say` (the CLI prints it) and refuses, with what
to do, a measurement that would make a wrong calibration: a marker not seen, a cell that did not
see the weight, a person who moved while enrolled.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from host.boards.serial_io import BoardSerial
from host.boards.session import READY, REFUSED, NoHello, StateChanged, Telemetry
from host.pose import features as F
from host.pose.calibration import CELLS, Calibration, CalibrationError
from host.pose.model import ModelError, PoseModel
from host.room import learnt
from host.statedir import StateDir, StateError, atomic_write
from host.vision import calibration as VC
from host.vision.background import Reference
from host.vision.calibration import FloorCalibration, FloorMarkerSpec
from host.vision.source import CameraSource
from protocol.wire import messages as M

CAMERA_FILE = "camera.json"
BED_FILE = "bed.json"
BED_TARE_FILE = "bed-tare.json"
BASELINE_FILE = "baseline.json"
CAMERA_FORMAT, BED_FORMAT, BASELINE_FORMAT = (
    "nightstand-camera",
    "nightstand-bed",
    "nightstand-baseline",
)

CAMERA_CMD = "nightstand room calibrate camera --config room.toml"
BED_CMD = "nightstand room calibrate bed --config room.toml --known-kg KG"
ENROL_CMD = "nightstand room enrol --config room.toml"

FRAME_TIMEOUT_S = 5.0  # the camera gave nothing for this long: say so
BOARD_TIMEOUT_S = 8.0  # no HELLO from the bed board within this
TARE_S = 3.0  # seconds of samples for the tare and for the known weight
STILL_KG = 0.5  # per-cell spread (kg) above which something was moving during a step
REGISTER_SIGMAS = 8.0  # a cell "saw" the weight if it moved this many tare noise widths ...
REGISTER_SHARE = 0.05  # ... and by at least this share of the weight (a rigid frame: ~1/4 each)
IN_BED_KG = 30.0  # less than this on the bed: nobody to enrol (a person weighs more)
STILL_COP = 0.02  # centre-of-pressure spread (bed-normalised) above which they moved

Say = Callable[[str], None]


class InstallError(StateError):
    """An installation step that cannot be done, or its file cannot be used; `reason` says why
    and what to do (a StateError: what the gateway starts from is state)."""


# -- the camera -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class CameraInstall:
    calibration: FloorCalibration
    references: list[np.ndarray]  # the empty room, as it was calibrated
    markers: list[FloorMarkerSpec]

    @property
    def reference(self) -> Reference:
        """The empty room as the perception subtracts it (host/vision/background.py)."""
        return Reference(self.references)


def grab_frames(url: str, n: int, timeout_s: float = FRAME_TIMEOUT_S) -> list[np.ndarray]:
    """`n` successive frames from the camera at `url` (anything cv2.VideoCapture opens)."""
    frames: list[np.ndarray] = []
    with CameraSource(url) as cam:
        seq = 0
        while len(frames) < n:
            f = cam.latest(after=seq, timeout=timeout_s)
            if f is None:
                why = cam.last_error or "no frame"
                raise InstallError(
                    f"camera {url}: {why} within {timeout_s:g} s (got "
                    f"{len(frames)} of {n} frames); check [devices] camera"
                )
            seq = f.seq
            frames.append(f.image)
    return frames


def calibrate_camera(
    state_dir: str, url: str, markers: list[FloorMarkerSpec], n_frames: int = 4, say: Say = print
) -> CameraInstall:
    if not markers:
        raise InstallError(
            "no floor markers in the config: lay at least two ArUco markers on the floor, "
            "measure their centres and sides, and list them as [[camera.markers]] "
            "(id, x, y, size, theta_deg) in room.toml"
        )
    say(f"grabbing {n_frames} frames of the empty room from {url} "
        "(the robot out, nobody in the room, the lights as at night)")  # fmt: skip
    frames = grab_frames(url, n_frames)
    return save_camera(state_dir, frames, markers, say)


def save_camera(
    state_dir: str, frames: list[np.ndarray], markers: list[FloorMarkerSpec], say: Say = print
) -> CameraInstall:
    """Calibrate from frames of the empty room and save camera.json and its reference frames
    (what `calibrate camera` does once it has the frames)."""
    try:
        calib = FloorCalibration.from_markers(frames, markers)
    except (VC.CalibrationError, ValueError) as e:
        raise InstallError(
            f"camera calibration failed: {e}; check the markers are in view, "
            "uncovered, and surveyed as [[camera.markers]] says"
        ) from None
    cam = calib.camera
    if cam is None:
        raise InstallError("the markers fixed the floor but not the camera: lay them wider "
                           "apart (towards the room's corners) and calibrate again")  # fmt: skip
    sd = StateDir(state_dir)
    # What the gateway learnt was learnt over the old reference: forget it first (a crash
    # before the new camera.json is on disk leaves the old calibration and no learnt picture).
    if learnt.drop(sd):
        say(f"dropped the background learnt since the last calibration ({learnt.BACKGROUND_FILE})")
    names = []
    for i, image in enumerate(frames):
        ok, png = cv2.imencode(".png", image)
        if not ok:
            raise InstallError(f"could not encode reference frame {i} as PNG")
        names.append(f"reference-{i}.png")
        atomic_write(sd.file(names[-1]), png.tobytes())
    h, w = frames[0].shape[:2]
    sd.write_json(CAMERA_FILE, {
        "format": CAMERA_FORMAT, VC.SECTION: {VC.KEY: calib.to_dict()}, "image_size": [w, h],
        "references": names, "markers": [m.__dict__ for m in markers],
        "made": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })  # fmt: skip
    say(f"floor fit {calib.rms_px:.2f} px rms over {len(markers)} markers; camera "
        f"{cam.height:.2f} m up, tilted {cam.tilt_deg:.1f} deg")  # fmt: skip
    say(f"saved {sd.file(CAMERA_FILE)} and {len(names)} reference frames: bring the robot back")
    return CameraInstall(calib, frames, list(markers))


def load_camera(state_dir: str) -> CameraInstall:
    doc = _load(state_dir, CAMERA_FILE, CAMERA_FORMAT, CAMERA_CMD)
    sd = StateDir(state_dir)
    try:
        calib = FloorCalibration.from_dict(doc[VC.SECTION][VC.KEY])
        markers = [FloorMarkerSpec(**m) for m in doc["markers"]]
        refs = []
        for name in doc["references"]:
            image = cv2.imread(str(sd.file(name)), cv2.IMREAD_COLOR)
            if image is None:
                raise InstallError(f"{sd.file(name)} is missing or not an image: run {CAMERA_CMD}")
            refs.append(image)
    except (KeyError, TypeError, ValueError, VC.CalibrationError) as e:
        raise InstallError(f"{sd.file(CAMERA_FILE)} is damaged ({e}): run {CAMERA_CMD}") from None
    if calib.camera is None or not refs:
        raise InstallError(f"{sd.file(CAMERA_FILE)} has no camera model or no reference "
                           f"frame: run {CAMERA_CMD}")  # fmt: skip
    return CameraInstall(calib, refs, markers)


# -- the bed --------------------------------------------------------------------------------------
def read_load_samples(url: str, seconds: float, timeout_s: float = BOARD_TIMEOUT_S) -> np.ndarray:
    """LOAD_SAMPLE loads (n, 4, raw counts) for `seconds` from the bed board at `url`, through
    the board session (handshake and schema check first).  A sample with a cell flagged not
    ready is refused with the cell named: a calibration of a missing cell is no calibration."""
    board = BoardSerial(url, M.BOARD_KIND_BEDSENSE)
    rows: list[list[int]] = []
    try:
        deadline = time.monotonic() + timeout_s
        end = None
        why = ""
        while True:
            now = time.monotonic()
            if end is None and now > deadline:
                raise InstallError(f"bed board {url}: not ready within {timeout_s:g} s: "
                                   f"{why or board.last_error or 'no HELLO'}")  # fmt: skip
            if end is not None and now >= end:
                break
            for ev in board.step():
                if isinstance(ev, StateChanged) and ev.new == READY and end is None:
                    end = time.monotonic() + seconds
                elif isinstance(ev, StateChanged) and ev.new == REFUSED:
                    raise InstallError(f"bed board {url}: {ev.reason}")
                elif isinstance(ev, NoHello):
                    why = ev.reason
                elif isinstance(ev, Telemetry) and ev.name == "LOAD_SAMPLE" and end is not None:
                    status = ev.fields["status"]
                    if status:
                        bad = [CELLS[i] for i in range(4) if status & (1 << i)]
                        raise InstallError(f"bed board: load cell {', '.join(bad)} not ready "
                                           "(unplugged or broken): check its wiring")  # fmt: skip
                    rows.append(list(ev.fields["loads"]))
    finally:
        board.close()
    if len(rows) < 5:
        raise InstallError(f"bed board {url}: only {len(rows)} load samples in {seconds:g} s "
                           "(it should send about 10 a second)")  # fmt: skip
    return np.array(rows, float)


def calibrate_bed_tare(state_dir: str, url: str, say: Say = print) -> np.ndarray:
    say("step 1 of 2: the bed empty (nobody on it, nothing on it), made as at night; "
        f"reading {TARE_S:g} s of load samples")  # fmt: skip
    counts = read_load_samples(url, TARE_S)
    tare, noise = counts.mean(axis=0), counts.std(axis=0)
    StateDir(state_dir).write_json(BED_TARE_FILE, {
        "format": BED_FORMAT, "counts": tare.tolist(), "noise": noise.tolist(),
        "samples": len(counts), "made": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })  # fmt: skip
    say("empty bed: " + ", ".join(f"{c} {t:.0f} counts (noise {n:.1f})"
                                  for c, t, n in zip(CELLS, tare, noise, strict=True)))  # fmt: skip
    return tare


def calibrate_bed_weight(
    state_dir: str, url: str, known_kg: float, say: Say = print
) -> Calibration:
    if not 1.0 <= known_kg <= 200.0:
        raise InstallError(f"--known-kg {known_kg:g}: the weight in kilograms, 1 to 200 "
                           "(a bag of 20 kg of sand, say)")  # fmt: skip
    sd = StateDir(state_dir)
    tare_doc = _load(state_dir, BED_TARE_FILE, BED_FORMAT,
                     BED_CMD.replace("--known-kg KG", "--step tare"))  # fmt: skip
    tare, noise = np.array(tare_doc["counts"], float), np.array(tare_doc["noise"], float)
    say(f"step 2 of 2: {known_kg:g} kg in the middle of the bed, nothing else on it; "
        f"reading {TARE_S:g} s of load samples")  # fmt: skip
    counts = read_load_samples(url, TARE_S)
    loaded = counts.mean(axis=0)
    delta = loaded - tare
    # Which way a cell's counts grow is its wiring: the size of the step is what registers.
    need = REGISTER_SIGMAS * np.maximum(noise, 1.0)  # counts: a step this big is no noise
    gain_guess = np.abs(delta).sum() / known_kg  # counts per kg over the whole frame
    silent = [
        CELLS[i]
        for i in range(4)
        if abs(delta[i]) < need[i] or abs(delta[i]) < REGISTER_SHARE * known_kg * gain_guess / 4
    ]
    if silent:
        raise InstallError(
            f"the {known_kg:g} kg did not register on cell {', '.join(silent)} (change "
            f"{', '.join(f'{d:+.0f}' for d in delta)} counts): check that cell's wiring and "
            "that the weight lies in the middle of the bed, then run --step weight again"
        )
    spread_kg = counts.std(axis=0) / (np.abs(delta) / (known_kg / 4))
    if np.any(spread_kg > STILL_KG):
        raise InstallError("the loads moved while the weight was read: let it settle and run "
                           "--step weight again")  # fmt: skip
    try:
        calib = Calibration.two_point(tare, loaded, known_kg)
    except CalibrationError as e:
        raise InstallError(f"bed calibration: {e}") from None
    save_bed(state_dir, calib, known_kg)
    kg = calib.to_kg(counts, 0.0).mean(axis=0)
    say("gains: " + ", ".join(f"{c} {cc.gain:.1f} counts/kg" for c, cc in
                              zip(CELLS, calib.cells, strict=True)))  # fmt: skip
    say(f"the weight reads {kg.sum():.2f} kg ({', '.join(f'{v:.2f}' for v in kg)} per leg); "
        f"saved {sd.file(BED_FILE)}: take the weight off the bed")  # fmt: skip
    return calib


def save_bed(state_dir: str, calib: Calibration, known_kg: float) -> None:
    """bed.json: the four cells' offsets and gains, and the weight they were found with."""
    StateDir(state_dir).write_json(BED_FILE, {
        "format": BED_FORMAT, "known_kg": known_kg, "calibration": calib.to_dict(),
        "made": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })  # fmt: skip


def load_bed(state_dir: str) -> Calibration:
    doc = _load(state_dir, BED_FILE, BED_FORMAT, BED_CMD)
    try:
        return Calibration.from_dict(doc["calibration"])
    except (KeyError, TypeError, CalibrationError) as e:
        raise InstallError(f"{StateDir(state_dir).file(BED_FILE)} is damaged ({e}): run "
                           f"{BED_CMD}") from None  # fmt: skip


# -- the person's lying baseline ------------------------------------------------------------------
def enrol(state_dir: str, url: str, seconds: float = 20.0, say: Say = print) -> F.Baseline:
    if not 5.0 <= seconds <= 600.0:
        raise InstallError(f"--seconds {seconds:g}: 5 to 600 seconds of lying still")
    calib = load_bed(state_dir)
    say(f"the person lies in bed as they sleep, still, for {seconds:g} s; reading the bed")
    kg = calib.to_kg(read_load_samples(url, seconds, BOARD_TIMEOUT_S), 0.0)
    total = kg.sum(axis=1)
    if total.mean() < IN_BED_KG:
        raise InstallError(f"the bed carries {total.mean():.1f} kg: nobody is lying on it "
                           f"(or the bed calibration is wrong: {BED_CMD})")  # fmt: skip
    _, u, v = F.cop(kg)
    if u.std() > STILL_COP or v.std() > STILL_COP:
        raise InstallError("the person moved while they were enrolled (centre of pressure "
                           f"spread {max(u.std(), v.std()):.3f}): ask them to lie still and run "
                           "it again")  # fmt: skip
    base = F.Baseline.from_loads(kg)
    save_baseline(state_dir, base, seconds, len(kg))
    side = "right" if base.u > 0 else "left"
    say(f"lying: {base.load:.1f} kg on the bed, centre of pressure {abs(base.u) * 100:.0f} % of "
        f"the width to the {side}, {base.v * 100:+.0f} % of the length towards the head; saved "
        f"{StateDir(state_dir).file(BASELINE_FILE)}")  # fmt: skip
    return base


def save_baseline(state_dir: str, base: F.Baseline, seconds: float, samples: int) -> None:
    StateDir(state_dir).write_json(BASELINE_FILE, {
        "format": BASELINE_FORMAT, "load": base.load, "u": base.u, "v": base.v,
        "seconds": seconds, "samples": samples,
        "made": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    })  # fmt: skip


def enrolled(state_dir: str) -> bool:
    """Whether `room enrol` has been run (a damaged file still counts: loading says so)."""
    return StateDir(state_dir).file(BASELINE_FILE).exists()


def load_baseline(state_dir: str) -> F.Baseline:
    doc = _load(state_dir, BASELINE_FILE, BASELINE_FORMAT, ENROL_CMD)
    try:
        base = F.Baseline(float(doc["load"]), float(doc["u"]), float(doc["v"]))
    except (KeyError, TypeError, ValueError) as e:
        raise InstallError(f"{StateDir(state_dir).file(BASELINE_FILE)} is damaged ({e}): run "
                           f"{ENROL_CMD}") from None  # fmt: skip
    if not (base.load > 0 and abs(base.u) <= 0.5 and abs(base.v) <= 0.5):
        raise InstallError(f"{StateDir(state_dir).file(BASELINE_FILE)} holds an impossible "
                           f"baseline {base}: run {ENROL_CMD}")  # fmt: skip
    return base


# -- the pose model -------------------------------------------------------------------------------
DEFAULT_MODEL = "default.json"


def default_model_path() -> Path:
    return Path(str(resources.files("host.pose") / "models" / DEFAULT_MODEL))


def default_model() -> PoseModel:
    """The pose model shipped with the package (see tools/make_pose_model.py)."""
    path = default_model_path()
    try:
        return PoseModel.load(path)
    except ModelError as e:
        raise InstallError(
            f"{e.args[0]}: the package is incomplete; reinstall it, or make the "
            "model again with `python -m tools.make_pose_model`"
        ) from None


# -- shared ---------------------------------------------------------------------------------------
def _load(state_dir: str, name: str, fmt: str, command: str) -> dict:
    sd = StateDir(state_dir)
    try:
        doc = sd.read_json(name)
    except StateError as e:
        raise InstallError(f"{e.reason}; or make it again: {command}") from None
    if doc is None:
        raise InstallError(f"{sd.file(name)} is missing: run {command}")
    if doc.get("format") != fmt:
        raise InstallError(f"{sd.file(name)} is not a {fmt} file (format {doc.get('format')!r}): "
                           f"run {command}")  # fmt: skip
    return doc
