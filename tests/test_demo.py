"""`make demo` (demo/run.py): the emulated home installed with the real installation commands,
then `nightstand room run` and `nightstand robot run` as processes of their own; and the
launcher's hold on its children (Ctrl-C, SIGTERM, its own SIGKILL leave no process behind).

Everything here runs the real launcher against the real emulated home."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARGIN_M = 0.05  # the room config's [planning] margin_m: the robot's body never closer than this


def launcher(out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "demo.run", "--out", str(out), *args], cwd=ROOT,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip


def rest_of(proc: subprocess.Popen, timeout_s: float) -> str:
    os.set_blocking(proc.stdout.fileno(), True)
    data, _ = proc.communicate(timeout=timeout_s)
    return (data or b"").decode(errors="replace")


def read_until(proc: subprocess.Popen, pattern: str, timeout_s: float) -> str:
    text, deadline = "", time.monotonic() + timeout_s
    os.set_blocking(proc.stdout.fileno(), False)
    while not re.search(pattern, text):
        assert time.monotonic() < deadline, f"{pattern!r} did not come; got:\n{text}"
        chunk = proc.stdout.read()
        text += chunk.decode(errors="replace") if chunk else ""
        if proc.poll() is not None and not chunk:
            assert re.search(pattern, text), f"exited {proc.returncode} before {pattern!r}:\n{text}"
        time.sleep(0.05)
    return text


def child_pids(text: str) -> list[int]:
    return [int(p) for p in re.findall(r"started .*? \(pid (\d+)\)", text)]


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[1][0] != "Z"
    except FileNotFoundError:
        return False


def others_using(out: Path) -> list[str]:
    """Processes whose command line names the demo's folder (the sim, the gateways)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if str(out) in cmd and alive(int(d.name)):
                found.append(f"{d.name}: {cmd}")
    return found


def wait_gone(pids: list[int], timeout_s: float) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


@pytest.mark.slow  # the paper run in make test plays the same installation first
@pytest.mark.timeout(120)
def test_installation_plays_through_on_the_emulated_home(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = launcher(out, "--install-only")
    text = rest_of(proc, 100)
    assert proc.returncode == 0, text
    # Each step said, and measured: the camera, the four cells, the person.
    for what in (r"floor fit \d\.\d\d px rms over 4 markers; camera 2\.\d\d m up",
                 r"the weight reads 20\.0\d kg", r"lying: 6\d\.\d kg on the bed"):  # fmt: skip
        assert re.search(what, text), text
    state = out / "room" / "state"
    for name in ("camera.json", "bed.json", "baseline.json", "reference-0.png"):
        assert (state / name).stat().st_size > 100, name
    assert wait_gone(child_pids(text), 5) == []
    assert others_using(out) == []


@pytest.mark.timeout(120)
@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM"])
def test_ctrl_c_ends_every_child(tmp_path: Path, how: str) -> None:
    out = tmp_path / "out"
    proc = launcher(out, "--install-only")
    try:
        text = read_until(proc, r"calibrate bed .*--step tare", 60)  # mid-installation
        pids = child_pids(text)
        assert pids and all(alive(p) for p in pids), text
        proc.send_signal(getattr(signal, how))
        rest = rest_of(proc, 20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, text + rest
    assert "interrupted" in rest and "ending every process" in rest
    assert wait_gone(pids, 5) == [], "children left running"
    assert others_using(out) == []


@pytest.mark.timeout(120)
def test_the_launcher_killed_takes_its_children(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = launcher(out, "--install-only")
    try:
        text = read_until(proc, r"emulated home up", 60)
        pids = child_pids(text)
        proc.kill()  # no handler runs: the children hear of it from the kernel (PDEATHSIG)
        proc.wait(5)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert wait_gone(pids, 10) == [], "the sim outlived a killed launcher"


def test_a_scenario_that_is_not_held_is_refused(tmp_path: Path) -> None:
    p = subprocess.run([sys.executable, "-m", "demo.run", "--out", str(tmp_path / "o"),
                        "--scenario", "paper", "--install-only"], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)  # fmt: skip
    assert p.returncode == 2 and "needs hold = true" in p.stdout, p.stdout + p.stderr


def _run_demo(tmp_path: Path, *args: str) -> tuple[dict, str]:
    out = tmp_path / "out"
    proc = launcher(out, *args)
    try:
        text = rest_of(proc, 280)
    finally:
        if proc.poll() is None:
            proc.kill()
    summary = json.loads((out / "summary.json").read_text())
    assert others_using(out) == []
    for name in ("room.log", "robot.log", "room.png", "room.mcap"):
        assert (out / name).stat().st_size > 1000, name
    scenario = args[args.index("--scenario") + 1] if "--scenario" in args else "demo"
    _holds_the_roadmap(out, summary, scenario)
    return summary, text


LEGEND_PX = 56  # room.png's legend: its bottom rows, written in the roadmaps' colours too


def _roadmap_pixels(png: Path) -> list[int]:
    """room.png's pixels of each roadmap's colour, above the legend."""
    import cv2
    import numpy as np

    from demo.run import ROADMAP_COLOURS

    img = cv2.imread(str(png))
    assert img is not None, png
    img = img[: img.shape[0] - LEGEND_PX]
    return [int((img == np.array(c, np.uint8)).all(axis=-1).sum()) for c in ROADMAP_COLOURS]


# Every recorded roadmap's points (vertices and along its segments) at least this far from the
# furniture, the walls and the chair once it is in (the truth): the robot's half-width, 0.26 m,
# and some; 0.41 m the least in three runs (the planner keeps the robot's margin and tracking
# allowance besides).  A roadmap in the wrong frame or units crosses the furniture.
ROADMAP_CLEAR_M = 0.30


def _holds_the_roadmap(out: Path, summary: dict, scenario: str) -> None:
    """The room gateway's own recording (`--record`), whole; room.png's roadmap read from it (the
    one the dispatched path was planned on) in its colour; every roadmap recorded in the free
    space of the room as it truly is."""
    import numpy as np

    from demo.run import recorded_roadmaps
    from host.room.replay import read
    from sim_devices.world import scenario as scenarios
    from sim_devices.world.geometry import wall_clearance

    rec = read(str(out / "room.mcap"))
    assert rec.complete and not rec.problem, rec.problem  # ended by SIGTERM: closed, indexed
    assert rec.decoded("/scene", "/map"), "no scene or map in the recording"
    rm = summary["roadmap"]
    assert rm["from"] == "room.mcap" and "error" not in rm, rm
    assert rm["when"] == "dispatch" and rm["segments"] > 0, rm
    assert _roadmap_pixels(out / "room.png")[0] > 100, rm
    sc = scenarios.load(scenario)
    room = sc.room
    w, h = room.width, room.height
    pushed = [o.rect for o in sc.obstacles if o.rect is not None]
    for _, plan, segs in recorded_roadmaps(out / "room.mcap")[0]:
        f = np.linspace(0, 1, 11)[:, None, None]
        pts = (segs[None, :, 0] * (1 - f) + segs[None, :, 1] * f).reshape(-1, 2)
        rects = [fu.rect for fu in room.furniture]
        if plan.get("kind") == "update":  # a replan on the way: the chair pushed in, in its map
            rects += pushed
        clear = min(
            min(min(r.distance(x, y) for r in rects), wall_clearance(x, y, 0.0, w, h))
            for x, y in pts
        )
        assert clear >= ROADMAP_CLEAR_M, (plan.get("kind"), plan.get("reason"), clear)


def test_a_missing_or_damaged_recording_is_said_not_fatal(tmp_path: Path) -> None:
    """room.png is drawn all the same, without a roadmap, and the summary says why."""
    from demo import run
    from sim_devices.world import scenario as scenarios

    night = run.Night(None, scenarios.load("chair"), [], print)
    night.truth = {"obstacles": {}}
    (tmp_path / "bad.mcap").write_bytes(b"not an MCAP file" * 100)
    for name, why in (("none.mcap", "cannot read it"), ("bad.mcap", "not an MCAP recording")):
        png = tmp_path / f"{name}.png"
        said = run.draw(night, png, tmp_path / name)
        assert said["segments"] == 0 and why in said["error"], said
        assert png.stat().st_size > 1000 and _roadmap_pixels(png) == [0, 0]


# How far from its goal the robot stops (truth), at the bedside and back home: the README's
# 1.3 cm and 3.2 cm (`make bench`, a paper run), and 1.1-3.5 cm and 2.9-3.6 cm in six runs of
# the paper and chair demos at a load of 7-14 on 2 cores, with room for a busier machine.
ARRIVED_M = 0.06
# The same on simavr: 1.1-10.3 cm over seven runs on a loaded machine before the boards kept
# real time (one beyond this bound), 0.9-2.0 cm and 2.1-3.1 cm in five since, at a load of 4-7;
# not held any closer than the 10 cm it was.
ARRIVED_AVR_M = 0.10


def _holds_the_papers_sequence(summary: dict, text: str, held, run: str,
                               arrived_m: float = ARRIVED_M) -> None:  # fmt: skip
    assert summary["success"], text[-4000:]
    seq = summary["mission_sequence"]
    # In this order (a held trip may stop and resume between them), and home at the end.
    at = 0
    for state in ("TO_BEDSIDE", "AT_BEDSIDE", "TO_BASE", "AT_BASE"):
        assert state in seq[at:], seq
        at = seq.index(state, at) + 1
    assert seq[-1] == "AT_BASE", seq
    assert summary["collisions"] == 0
    assert summary["min_clearance_m"] > 0.0
    held(f"{run}: arrival at the bedside from the goal (truth)", summary["arrival_error_m"], "<",
         arrived_m, "m")  # fmt: skip
    held(f"{run}: arrival home from the goal (truth)", summary["return_error_m"], "<", arrived_m,
         "m")  # fmt: skip
    assert 0 < summary["sat_up_onset_to_dispatch_s"] < 5.0
    assert summary["sat_up_onset_to_dispatch_s"] <= summary["sat_up_onset_to_driving_s"] < 6.0
    assert 0 < summary["dispatch_to_arrival_s"] < 30.0
    # The trip on the true track: it went, and never fast near the person (the robot's rule is
    # 0.3 m/s within 1 m; measured over 1 s windows of the polled truth, hence the 10 %).
    assert summary["trip_length_m"] > 1.0 and summary["trip_avg_speed_mps"] > 0.05
    assert summary["top_speed_near_person_mps"] <= 1.1 * summary["near_person_limit_mps"]
    names = {(e["source"], e["event"]) for e in summary["events"]}
    for want in (("room", "mission"), ("room", "plan"), ("robot", "path"), ("truth", "person")):
        assert want in names, (want, sorted(names))


def _firmware_images() -> None:
    images = ROOT / "firmware" / "build"
    if not any(images.rglob("*.elf")):
        pytest.fail("no firmware images: run `make -C firmware images` (the AVR toolchain)")


# The paper's run: in make test on both boards' real firmware (simavr), the Python emulators'
# run of the same in make soak (make test's chair run and random night are Python-backed).
@pytest.mark.timeout(300)
@pytest.mark.parametrize("backend", [pytest.param("python", marks=pytest.mark.slow), "avr"])
def test_demo_runs_the_papers_sequence(tmp_path: Path, held, backend: str) -> None:
    """On simavr the person's actions on the nightstand are held until the firmware has seen
    each for its scripted time (sim_devices/paced_actions.py), so a board that falls behind real
    time slows the night down rather than failing it; both must keep real time all the same
    (each firmware sleeps between passes and simavr skips the idle cycles: a harness takes a few
    % of a core)."""
    if backend == "avr":
        _firmware_images()
    summary, text = _run_demo(tmp_path, "--backend", backend)
    run = "paper run" if backend == "python" else "simavr run"
    _holds_the_papers_sequence(summary, text, held, run,
                               ARRIVED_M if backend == "python" else ARRIVED_AVR_M)  # fmt: skip
    # Dispatched on the onset with the path kept ready while the person lay: nothing planned
    # then, and the base moving soon after the bed's event (generous bounds: a loaded machine;
    # tests/test_e2e_runs.py holds the median of five runs to 1.5 s).
    first = next(e for e in summary["events"] if e["source"] == "room" and e["event"] == "plan")
    assert "ready path" in first["reason"] and first["took_s"] == 0.0, first
    steps = summary["dispatch_steps_s"]
    held(f"{run}: sit-up onset -> base moving", summary["sat_up_onset_to_dispatch_s"], "<=",
         2.5, "s")  # fmt: skip
    held(f"{run}: onset event -> base moving", steps["moving"] - steps["onset_event"], "<=",
         1.0, "s")  # fmt: skip
    held(f"{run}: closest to anything (m)", summary["min_clearance_m"], ">=", MARGIN_M, "m")
    # The nightstand's door and tray, relayed by the robot gateway.
    assert any(e["source"] == "robot" and e["event"] == "nightstand" for e in summary["events"])
    if backend != "avr":
        return
    for board in ("nightstand", "bedsense"):  # over the whole run, from the harness's start
        p = summary["board_pacing"][board]
        held(f"avr demo: the {board} board's AVR seconds per wall second", p["avr_s"] / p["wall_s"],
             ">=", 0.95)  # fmt: skip
        held(f"avr demo: the {board} board's harness, share of a core",
             100 * p["cpu_s"] / p["wall_s"], "<=", 20, "%")  # fmt: skip


@pytest.mark.timeout(300)
def test_demo_with_a_chair_pushed_into_the_way_replans(tmp_path: Path, held) -> None:
    """The chair pushed in once the robot has driven 0.3 m: seen, the path ahead found blocked,
    planned round; the robot's body never inside its margin on the way (the paths keep the
    tracking allowance beyond it for the corners the follower cuts)."""
    summary, text = _run_demo(tmp_path, "--scenario", "chair")
    _holds_the_papers_sequence(summary, text, held, "chair run")
    held("chair run: closest to anything (m)", summary["min_clearance_m"], ">=", MARGIN_M, "m")
    assert summary["replans"] >= 1, text[-4000:]
    pushed = [e for e in summary["events"] if e["event"] == "obstacle"]
    replans = [e for e in summary["events"] if e["event"] == "replan"]
    # the room's log and the emulator's truth are two processes' clocks, aligned to some 10 ms
    assert pushed and replans and replans[0]["t"] > pushed[0]["t"] - 0.1, (pushed, replans)
    # The roadmap the room gateway replanned on has the chair in it (a patch of the one the trip
    # set off on): drawn as well, from the recording.
    rm = summary["roadmap"]
    assert rm["replan"]["segments"] > 0 and rm["replan"]["t"] > pushed[0]["t"] - 0.1, rm
    assert _roadmap_pixels(tmp_path / "out" / "room.png")[1] > 100, rm
