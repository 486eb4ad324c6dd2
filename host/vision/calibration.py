"""Pixel <-> floor metres by a homography, and the camera itself, from surveyed floor markers or
configured points.

Floor markers are configuration, a list of {"id", "x", "y", "size"} (centre and side in metres,
optional "theta_deg": the direction the marker's top edge faces, 0 = +x).  Every detected corner
is one correspondence, so four markers give sixteen and one badly seen marker does not spoil the
fit.  Several frames can be given: each corner is averaged over them, which takes the sensor
noise out before anything is fitted.

The floor homography alone maps only what lies on the floor.  The nightstand's top is 0.7 m up,
and a camera 2.6 m up sees it displaced away from the nadir by h / (H - h) of its distance (tens
of centimetres at the room's edge), so the calibration also recovers the camera (`camera.py`:
focal length by Zhang plus a least-squares refinement, pose by solvePnP), and from it the
homography of any horizontal plane (`plane_H(z)`).  Configured intrinsics override the
estimate, but are not trusted blindly: a focal length 20 % off (or a datasheet value for another
resolution) puts the robot tens of centimetres out with good confidence, so every calibration is
checked, and refused with what to do rather than kept:
- configured `focal_px` vs the estimate from the floor's perspective, whenever the view is tilted
  enough to give one (`camera.MIN_TILT_DEG`): more than `FOCAL_TOLERANCE` (5 %) apart is refused;
  a view straighter down than that cannot check it (nor does a wrong f show in its fit: it only
  scales the camera's height), so there the configured value must be right;
- the camera model's reprojection rms vs the floor homography's own: a camera that explains the
  markers much worse than the homography does (more than max(1 px, 2 x the homography's rms)) has
  the wrong intrinsics, or a lens the pinhole model does not fit;
- the camera's floor plane vs H, when the calibration is made and on every load: more than
  `PLANE_TOLERANCE_PX` apart means they are not one calibration (edited by hand, mixed files).
  They are compared where the fit speaks for the floor: over the pixel box of the corners it
  came from (`fit_px`, saved with it; the whole image for a file without one).  Beyond the
  markers both are extrapolations of the same corners, an 8-parameter fit and a camera's 7,
  and they drift apart by more than a pixel at the image's corners with no error in either.

The calibration lives in the "floor" key of the room config's "camera" section; the rest of the
file is kept as it was.  Files from before the camera model (only "H") still load, with a
`CalibrationWarning`: the floor is as good as ever, but anything above it cannot be placed, so
the robot locator reports "not seen" with the reason rather than a pose off by the parallax.
Adding "image_size" (or "intrinsics") to such a section recovers the camera from H.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .camera import CameraError, CameraModel, Intrinsics
from .marker import detect_markers

SECTION = "camera"
KEY = "floor"


NO_CAMERA = (
    "the floor calibration has the floor homography only (saved before the camera model, or "
    "configured without 'image_size' or 'intrinsics'): what stands above the floor, like the "
    "nightstand's top, cannot be corrected for parallax; re-run the calibration from the floor "
    "markers, or add 'image_size': [w, h] or 'intrinsics': {'focal_px': ...} to camera.floor"
)


FOCAL_TOLERANCE = 0.05  # configured vs estimated f: 5 % is a few cm at the room's edge
PLANE_TOLERANCE_PX = 1.0  # the camera's floor vs H, anywhere over the markers' pixel box
MIN_RMS_LIMIT_PX = 1.0  # a camera rms below this is never refused (sensor noise on the corners)


class CalibrationError(ValueError):
    """Not enough to calibrate from, or a config that does not hold a calibration."""


class CalibrationWarning(UserWarning):
    """A calibration that loads but cannot do everything (no camera model: no parallax)."""


@dataclass(frozen=True)
class FloorMarkerSpec:
    id: int
    x: float
    y: float
    size: float
    theta_deg: float = 0.0

    def corners(self) -> np.ndarray:
        """Floor positions of the ArUco corners (TL, TR, BR, BL of the marker image)."""
        h = self.size / 2
        th = math.radians(self.theta_deg)
        c, s = math.cos(th), math.sin(th)
        # The marker's "up" faces theta: TL is front-left, TR front-right, and so on.
        local = [(h, h), (h, -h), (-h, -h), (-h, h)]
        return np.array([(self.x + c * a - s * b, self.y + s * a + c * b) for a, b in local])

    @classmethod
    def from_dict(cls, d: dict) -> FloorMarkerSpec:
        return cls(int(d["id"]), float(d["x"]), float(d["y"]), float(d["size"]),
                   float(d.get("theta_deg", 0.0)))  # fmt: skip


@dataclass(frozen=True, eq=False)
class FloorCalibration:
    H: np.ndarray  # floor metres -> pixels (3x3)
    rms_px: float = 0.0  # fit residual, for the installer: more than ~1 px means a bad survey
    camera: CameraModel | None = None  # None: an old, homography-only calibration
    # the pixel box (u0, v0, u1, v1) of the correspondences it was fitted to; None: unknown
    fit_px: tuple[float, float, float, float] | None = None
    _inv: dict[float, np.ndarray] = field(default_factory=dict, init=False, repr=False)

    @property
    def H_inv(self) -> np.ndarray:
        return self._plane_inv(0.0)

    @property
    def has_camera(self) -> bool:
        return self.camera is not None

    def plane_H(self, z: float = 0.0) -> np.ndarray:
        """(x, y) metres on the horizontal plane at height z -> pixels.

        The floor (z = 0) uses the fitted homography itself, so the floor is exactly what it was
        before the camera model; other heights need the camera.
        """
        if z == 0.0:
            return self.H
        if self.camera is None:
            raise CalibrationError(NO_CAMERA)
        return self.camera.plane_H(z)

    def _plane_inv(self, z: float) -> np.ndarray:
        if z not in self._inv:
            self._inv[z] = np.linalg.inv(self.plane_H(z))
        return self._inv[z]

    def to_px(self, xy: np.ndarray, z: float = 0.0) -> np.ndarray:
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, self.plane_H(z)).reshape(-1, 2)

    def to_floor(self, px: np.ndarray, z: float = 0.0) -> np.ndarray:
        """Pixels -> (x, y) metres of the point seen there on the plane at height z."""
        pts = np.asarray(px, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, self._plane_inv(z)).reshape(-1, 2)

    # -- building one ----------------------------------------------------------------------------
    @classmethod
    def from_points(
        cls,
        floor: np.ndarray,
        pixels: np.ndarray,
        image_size: tuple[int, int] | None = None,
        intrinsics: Intrinsics | dict | None = None,
    ) -> FloorCalibration:
        """The homography from >= 4 floor points, and the camera when the intrinsics are given
        or can be estimated (the principal point at the centre of `image_size`)."""
        floor, pixels = np.asarray(floor, np.float64), np.asarray(pixels, np.float64)
        if len(floor) < 4 or len(floor) != len(pixels):
            raise CalibrationError(f"need >= 4 point pairs, got {len(floor)} / {len(pixels)}")
        H, _ = cv2.findHomography(floor, pixels, 0)
        if H is None:
            raise CalibrationError("the points are degenerate (three or more on one line?)")
        err = cv2.perspectiveTransform(floor.reshape(-1, 1, 2), H).reshape(-1, 2) - pixels
        rms = float(np.sqrt((err**2).sum(1).mean()))
        intr = _intrinsics(intrinsics, image_size)
        try:
            if intr is not None:
                camera = CameraModel.from_floor(floor, pixels, intr)
                _check_focal(
                    intr, lambda: CameraModel.estimate(floor, pixels, H, (intr.cx, intr.cy))
                )
            elif image_size is not None:
                camera = CameraModel.estimate(floor, pixels, H, _centre(image_size))
            else:
                camera = None
        except CameraError as e:
            raise CalibrationError(str(e)) from None
        box = (*(float(v) for v in pixels.min(axis=0)), *(float(v) for v in pixels.max(axis=0)))
        if camera is not None:
            _check_rms(camera, rms)
            _check_plane(H, camera, box)  # what loading checks: refused now, not at the next start
        return cls(H, rms, camera, box)

    @classmethod
    def from_markers(
        cls,
        images: np.ndarray | Sequence[np.ndarray],
        markers: list[FloorMarkerSpec] | list[dict],
        intrinsics: Intrinsics | dict | None = None,
    ) -> FloorCalibration:
        """From one frame of the empty room, or several (each corner averaged over them)."""
        frames = [images] if isinstance(images, np.ndarray) else list(images)
        if not frames:
            raise CalibrationError("no frame to calibrate from")
        specs = [m if isinstance(m, FloorMarkerSpec) else FloorMarkerSpec.from_dict(m)
                 for m in markers]  # fmt: skip
        by_id = {m.id: m for m in specs}
        seen: dict[int, list[np.ndarray]] = {}
        for image in frames:
            for i, corners in detect_markers(image, ids=set(by_id)).items():
                seen.setdefault(i, []).append(corners)
        # A marker seen in only some frames (someone walked over it) is still a marker; its
        # corners are the mean of the frames it was seen in.
        found = {i: np.mean(c, axis=0) for i, c in seen.items()}
        if len(found) < 2:  # two markers = eight corners; fewer cannot fix a homography well
            raise CalibrationError(
                f"saw floor markers {sorted(found)} of {sorted(by_id)}; need at least two"
            )
        floor = np.concatenate([by_id[i].corners() for i in sorted(found)])
        pixels = np.concatenate([found[i] for i in sorted(found)])
        h, w = frames[0].shape[:2]
        return cls.from_points(floor, pixels, (w, h), intrinsics)

    # -- config ----------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d: dict = {"H": self.H.tolist(), "rms_px": self.rms_px}
        if self.fit_px is not None:
            d["fit_px"] = list(self.fit_px)
        if self.camera is not None:
            d["camera"] = self.camera.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> FloorCalibration:
        size = tuple(int(v) for v in d["image_size"]) if "image_size" in d else None
        intr = _intrinsics(d.get("intrinsics"), size)
        if "H" in d:
            H = np.array(d["H"], dtype=np.float64)
            try:
                if "camera" in d and intr is None:
                    camera = CameraModel.from_dict(d["camera"])
                elif intr is not None:  # configured intrinsics override the saved estimate
                    camera = CameraModel.from_homography(H, intr)
                    _check_focal(
                        intr, lambda: CameraModel.estimate_from_homography(H, (intr.cx, intr.cy))
                    )
                elif size is not None:
                    camera = CameraModel.estimate_from_homography(H, _centre(size))
                else:
                    camera = None
            except CameraError as e:
                raise CalibrationError(f"camera.floor: {e}") from None
            except CalibrationError as e:
                raise CalibrationError(f"camera.floor: {e}") from None
            box = _fit_box(d.get("fit_px"))
            if camera is not None:
                try:
                    _check_plane(H, camera, box)
                except CalibrationError as e:
                    raise CalibrationError(f"camera.floor: {e}") from None
            calib = cls(H, float(d.get("rms_px", 0.0)), camera, box)
        elif "points" in d:  # four (or more) configured points: {"floor": [x, y], "pixel": [u, v]}
            pts = d["points"]
            calib = cls.from_points([p["floor"] for p in pts], [p["pixel"] for p in pts], size,
                                    intr)  # fmt: skip
        else:
            raise CalibrationError("floor calibration needs 'H' or 'points'")
        if calib.camera is None:
            warnings.warn(NO_CAMERA, CalibrationWarning, stacklevel=2)
        return calib

    def save(self, path: str | Path) -> None:
        path = Path(path)
        doc = json.loads(path.read_text()) if path.exists() else {}
        doc.setdefault(SECTION, {})[KEY] = self.to_dict()
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2))
        os.replace(tmp, path)  # atomic: a crash never leaves half a config

    @classmethod
    def load(cls, path: str | Path) -> FloorCalibration:
        doc = json.loads(Path(path).read_text())
        try:
            section = doc[SECTION][KEY]
        except KeyError:
            raise CalibrationError(f"{path}: no '{SECTION}.{KEY}' section") from None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            calib = cls.from_dict(section)
        for w in caught:  # say which file it is
            warnings.warn(f"{path}: {w.message}", w.category, stacklevel=2)
        return calib


def _check_focal(configured: Intrinsics, estimate: Callable[[], CameraModel]) -> None:
    """Refuse a configured focal length the floor's own perspective contradicts.  `estimate` is
    called here, so a view too straight down to estimate f (CameraError) is simply not checked:
    there the configured value is all there is."""
    try:
        f_est = estimate().intrinsics.f
    except CameraError:
        return
    off = configured.f / f_est - 1.0
    if abs(off) > FOCAL_TOLERANCE:
        raise CalibrationError(
            f"configured focal_px {configured.f:.1f} is {off:+.0%} from the {f_est:.1f} px the "
            f"floor markers' perspective gives (tolerance {FOCAL_TOLERANCE:.0%}): with it the "
            "robot's pose would be off by tens of centimetres.  A datasheet focal length is for "
            "the sensor's full resolution: scale it by (stream width / sensor width), or remove "
            "'intrinsics' to use the estimate"
        )


def _check_rms(camera: CameraModel, h_rms: float) -> None:
    """Refuse a camera model that explains the floor markers much worse than the homography."""
    limit = max(MIN_RMS_LIMIT_PX, 2.0 * h_rms)
    if camera.rms_px > limit:
        src = "configured" if camera.intrinsics.configured else "estimated"
        raise CalibrationError(
            f"the camera model ({src} focal_px {camera.intrinsics.f:.1f}) reprojects the floor "
            f"markers with {camera.rms_px:.2f} px rms where the floor homography fits them to "
            f"{h_rms:.2f} px (limit {limit:.2f} px): the intrinsics are wrong (check focal_px and "
            "principal_point for this stream's resolution, or remove 'intrinsics' to estimate "
            "them) or the lens distorts more than a pinhole; the markers' survey may also be off"
        )


def _fit_box(v: object) -> tuple[float, float, float, float] | None:
    if v is None:
        return None
    ok = isinstance(v, list) and len(v) == 4 and all(isinstance(x, (int, float)) for x in v)
    if not ok or not (math.isfinite(sum(v)) and v[0] < v[2] and v[1] < v[3]):
        raise CalibrationError(
            f"camera.floor.fit_px = {v!r}: must be the markers' pixel box [u0, v0, u1, v1] with "
            "u0 < u1 and v0 < v1; re-run the calibration from the floor markers"
        )
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


def _check_plane(
    H: np.ndarray, camera: CameraModel, box: tuple[float, float, float, float] | None = None
) -> None:
    """The camera's floor plane must reproduce H where the fit speaks for the floor (`box`, the
    markers' pixel box; None: the whole image): they are one calibration."""
    i = camera.intrinsics
    u0, v0, u1, v1 = box if box is not None else (0.0, 0.0, 2 * i.cx, 2 * i.cy)
    uu, vv = np.meshgrid(np.linspace(u0, u1, 17), np.linspace(v0, v1, 13))
    px = np.column_stack([uu.ravel(), vv.ravel()])
    floor = cv2.perspectiveTransform(px.reshape(-1, 1, 2), np.linalg.inv(H)).reshape(-1, 2)
    back = cv2.perspectiveTransform(floor.reshape(-1, 1, 2), camera.plane_H(0.0)).reshape(-1, 2)
    err = float(np.hypot(*(back - px).T).max())
    where = "over the floor markers" if box is not None else "over the image"
    if not err <= PLANE_TOLERANCE_PX:
        raise CalibrationError(
            f"the camera model does not reproduce the floor homography H (up to {err:.1f} px "
            f"apart {where}, tolerance {PLANE_TOLERANCE_PX} px), so the two are not one "
            "calibration (edited by hand, or taken from different files) or the configured "
            "intrinsics do not fit this camera; re-run the calibration from the floor markers"
        )


def _centre(image_size: tuple[int, int]) -> tuple[float, float]:
    return image_size[0] / 2, image_size[1] / 2


def _intrinsics(
    given: Intrinsics | dict | None, image_size: tuple[int, int] | None
) -> Intrinsics | None:
    if given is None or isinstance(given, Intrinsics):
        return given
    try:
        return Intrinsics.from_dict(given, image_size)
    except CameraError as e:
        raise CalibrationError(f"intrinsics: {e}") from None
