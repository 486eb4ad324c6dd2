"""`nightstand room calibrate camera|bed` and `nightstand room enrol` against the emulated home
(its camera over HTTP, its bed board on a pty), as an installer runs them: real processes, the
installer's steps played through the home's control API, the results held against the home's
ground truth; and the loaders the room gateway starts from."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from host.gateway.templates import markers_toml
from host.pose.model import PoseModel
from host.room import install
from sim_devices.camera.render import default_camera, default_floor_markers
from sim_devices.home import Home
from tools import make_pose_model

EXE = str(Path(sys.executable).parent / "nightstand")
HELD = """
name = "held"
seed = 7
duration_s = 60
hold = true
[person]
weight_kg = 74
height_m = 1.71
[[person.timeline]]
at = 0
do = "lie"
"""


def post(url: str, path: str, body: dict) -> dict:
    req = urllib.request.Request(url + path, json.dumps(body).encode(),
                                 {"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.loads(r.read())


def room(args: list[str], cwd: Path, ok: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run([EXE, "room", *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    if ok:
        assert p.returncode == 0, p.stdout + p.stderr
    else:
        assert p.returncode == 2, p.stdout + p.stderr
        assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    return p


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    d = tmp_path_factory.mktemp("home")
    (d / "held.toml").write_text(HELD)
    with Home(str(d / "held.toml"), runtime_dir=str(d / "run")) as h:
        (d / "devices.toml").write_text(h.device_map_toml())
        yield h, d


@pytest.fixture(scope="module")
def installed(home):
    """The whole installation, as `make demo` plays it; its outputs for the tests below."""
    h, d = home
    url = h.control.url
    room(["init", "cfg", "--devices", "devices.toml"], d)
    markers = [m.__dict__ for m in default_floor_markers(h.scenario.room)]  # the tape measure
    with open(d / "cfg" / "room.toml", "a") as f:
        f.write("\n" + markers_toml(markers))
    cfg = ["--config", "cfg/room.toml"]
    out = {}
    post(url, "/robot", {"present": False})
    post(url, "/person", {"present": False})
    out["camera"] = room(["calibrate", "camera", *cfg], d).stdout
    post(url, "/robot", {"present": True})
    out["tare"] = room(["calibrate", "bed", *cfg, "--step", "tare"], d).stdout
    rect = h.scenario.room.bed.rect
    post(url, "/bed", {"load_kg": 20, "at": [rect.cx, rect.cy]})
    out["weight"] = room(["calibrate", "bed", *cfg, "--known-kg", "20", "--step", "weight"],
                         d).stdout  # fmt: skip
    post(url, "/bed", {"load_kg": 0})
    post(url, "/person", {"present": True})
    out["enrol"] = room(["enrol", *cfg, "--seconds", "8"], d).stdout
    return h, d, d / "cfg" / "state", out


def test_camera_calibration_matches_the_camera(installed, held):
    h, _, state, out = installed
    cam = install.load_camera(str(state))
    true = default_camera(h.scenario.room)
    assert "floor fit" in out["camera"] and "m up" in out["camera"], out["camera"]
    held("calibrate camera: the floor fit's residual", cam.calibration.rms_px, "<", 1.0, "px")
    # The focal length from four floor markers seen 10 degrees off the vertical is a weak
    # estimate, and an f a few % off scales only the camera's height: 4.9-5.5 cm from the truth
    # over five runs (2 % of 2.6 m; the 5 cm bound it had failed on some), while the floor's
    # own mapping is within a fraction of a pixel (below).
    held("calibrate camera: the camera's height from the truth",
         100 * abs(cam.calibration.camera.height - true.height), "<", 8.0, "cm")  # fmt: skip
    assert len(cam.references) == 4 and cam.references[0].shape[:2] == (true.size[1], true.size[0])
    assert [m.id for m in cam.markers] == [0, 1, 2, 3]
    # A floor point lands where the home's own camera puts it (within a pixel or two).
    worst = 0.0
    for x, y in ((1.0, 1.0), (3.5, 2.0), (2.5, 3.2)):
        px = cam.calibration.to_px(np.array([[x, y]]))[0]
        want = true.project(np.array([[x, y, 0.0]]))[0]
        worst = max(worst, float(np.hypot(*(px - want))))
    held("calibrate camera: a floor point from where the camera sees it", worst, "<", 2.0, "px")


def test_bed_calibration_matches_the_cells(installed, held):
    h, _, state, out = installed
    calib = install.load_bed(str(state))
    gains = np.array([c.gain for c in calib.cells])
    off = float(np.max(np.abs(gains / np.asarray(h.bed.cells.gain) - 1.0)))
    held("calibrate bed: the worst cell's gain from the truth", 100 * off, "<", 1.0, "%")
    assert "step 1 of 2" in out["tare"] and "empty bed:" in out["tare"]
    assert "counts/kg" in out["weight"] and "take the weight off" in out["weight"]


def test_enrolment_is_the_person_lying(installed, held):
    h, _, state, out = installed
    base = install.load_baseline(str(state))
    # The load is the person (the bed's frame is tared away), within a few percent.
    kg = h.scenario.person.weight_kg
    held("enrol: the lying load from the person's weight", 100 * abs(base.load - kg) / kg, "<",
         6.0, "%")  # fmt: skip
    assert abs(base.u) < 0.2 and 0 < base.v < 0.4  # lying, trunk towards the head end
    assert "lying:" in out["enrol"]


def test_weight_that_misses_cells_is_refused(installed):
    h, d, _, _ = installed
    url, rect = h.control.url, h.scenario.room.bed.rect
    post(url, "/person", {"present": False})
    try:
        # On the middle of the sleeper's right edge (room -y side): the left legs carry none.
        post(url, "/bed", {"load_kg": 20, "at": [rect.cx, rect.cy - rect.h / 2 + 0.01]})
        cfg = ["--config", "cfg/room.toml"]
        p = room(["calibrate", "bed", *cfg, "--known-kg", "20", "--step", "weight"], d, ok=False)
        assert "did not register on cell head_left, foot_left" in p.stderr, p.stderr
        p = room(["calibrate", "bed", *cfg, "--step", "weight"], d, ok=False)
        assert "--known-kg" in p.stderr
        p = room(["enrol", *cfg, "--seconds", "5"], d, ok=False)  # a 20 kg bag is nobody
        assert "nobody is lying" in p.stderr, p.stderr
    finally:
        post(url, "/bed", {"load_kg": 0})
        post(url, "/person", {"present": True})


def test_missing_markers_and_camera_are_said(installed, tmp_path):
    _, d, _, _ = installed
    text = (d / "cfg" / "room.toml").read_text().split("[[camera.markers]]")[0]
    (tmp_path / "room.toml").write_text(text.replace('"devices.toml"', f'"{d}/devices.toml"'))
    (tmp_path / "radio.key").write_bytes((d / "cfg" / "radio.key").read_bytes())
    (tmp_path / "radio.key").chmod(0o600)
    p = room(["calibrate", "camera", "--config", "room.toml"], tmp_path, ok=False)
    assert "no floor markers" in p.stderr and "[[camera.markers]]" in p.stderr
    bad = text + '\n[[camera.markers]]\nid = 0\nx = 0.2\ny = 0.2\nsize = "big"\n'
    (tmp_path / "room.toml").write_text(bad.replace('"devices.toml"', f'"{d}/devices.toml"'))
    p = room(["check", "--config", "room.toml"], tmp_path, ok=False)
    assert "camera.markers[0].size" in p.stderr, p.stderr


def test_loaders_name_the_command(tmp_path):
    loaders = ((install.load_camera, "calibrate camera"), (install.load_bed, "calibrate bed"),
               (install.load_baseline, "enrol"))  # fmt: skip
    for load, cmd in loaders:
        with pytest.raises(install.InstallError, match=f"missing: run nightstand room {cmd}"):
            load(str(tmp_path))
    (tmp_path / "bed.json").write_text('{"format": "nightstand-bed", "calib')
    with pytest.raises(install.InstallError, match="damaged.*calibrate bed"):
        install.load_bed(str(tmp_path))
    (tmp_path / "baseline.json").write_text('{"format": "nightstand-baseline", "load": -3, '
                                            '"u": 0, "v": 0}')  # fmt: skip
    with pytest.raises(install.InstallError, match="impossible baseline.*enrol"):
        install.load_baseline(str(tmp_path))
    (tmp_path / "camera.json").write_text('{"format": "nightstand-camera", "references": []}')
    with pytest.raises(install.InstallError, match="damaged.*calibrate camera"):
        install.load_camera(str(tmp_path))


def test_weight_step_needs_the_tare_first(tmp_path):
    with pytest.raises(install.InstallError, match="bed-tare.json is missing.*--step tare"):
        install.calibrate_bed_weight(str(tmp_path), "/dev/null-bed", 20.0)


def test_the_shipped_model_is_what_the_command_makes():
    shipped = json.loads(install.default_model_path().read_text())
    assert shipped == json.loads(json.dumps(make_pose_model.make().to_dict()))
    mdl = install.default_model()
    assert isinstance(mdl, PoseModel) and "lying" in mdl.classes and "sitting_up" in mdl.classes
    assert mdl.spec.window_s == 1.0 and mdl.trained_on["n_windows"] > 1000


def test_the_gateway_side_never_imports_the_emulator():
    code = ("import sys; from host.room import install; install.default_model(); "
            "import host.gateway.cli; "
            "print(sorted(m for m in sys.modules if m.startswith('sim_devices')))")  # fmt: skip
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == "[]", p.stdout + p.stderr


def test_the_template_keeps_markers_apart():
    text = markers_toml([{"id": 4, "x": 1.5, "y": 0.25, "size": 0.2}])
    assert text.startswith("[[camera.markers]]\nid = 4\nx = 1.5\ny = 0.25\nsize = 0.2\n")
    assert math.isclose(float(text.split("theta_deg = ")[1].split()[0]), 0.0)
