"""Seeded random nights for the end-to-end soak: `load("random:17")` is the demo's night in a room
furnished at random, with the base somewhere else, a person of another build lying another way,
a chair pushed into the robot's way at a random point of its trip, and a radio channel of its own
(latency body, spike tail, loss: the scenario's [radio] table).

Each draw is checked solvable before it is returned, by a search of its own (a 4-connected
breadth-first search on a 5 cm grid, the robot a disc of ROBOT_CLEARANCE_M, a service point
GOAL_CLEARANCE_M from everything): the base reaches
both bedside points with the chair in place, so a run that fails is the gateways' failure, not an
impossible room's.  The room keeps the emulated camera's 5 m x 4 m floor and the bed where the
camera and the bed board expect it; everything else moves.
"""

from __future__ import annotations

import math
import random
import tomllib
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from .geometry import Rect
from .room import Room

PREFIX = "random:"
TEMPLATE = Path(__file__).resolve().parent.parent / "scenarios" / "demo.toml"
ROBOT_RADIUS_M = 0.35  # the nightstand on its base, as a disc (the emulator's)
# What the room gateway's paths keep: the nightstand's radius (0.35) + its margin (0.05) + its
# tracking allowance (0.03) + slack for the camera (0.01); a goal needs no tracking allowance
# (radius + margin + 0.02).
ROBOT_CLEARANCE_M = 0.44
GOAL_CLEARANCE_M = 0.42
# The free floor between the robot's body and the chair when it is pushed in: stopping from
# 0.3 m/s at the base's 0.3 m/s^2 (0.15 m), a camera frame, a plan and a radio hop of reaction
# at that speed (0.1 m), the sweep of a turn onto a new way round (0.2 m), and the margin.
PUSH_GAP_M = 0.5
CELL_M = 0.05
MOVABLE = {  # name: (kind, w, h, height_m)
    "wardrobe": ("wardrobe", 0.6, 1.2, 2.0),
    "table": ("table", 1.0, 0.7, 0.75),
    "dresser": ("other", 1.0, 0.5, 1.0),
}
CHAIR = (0.5, 0.5)
BEDSIDE = {"x": 1.3, "y": 1.35, "theta_deg": 90}  # the default room's: beside the bed, facing it
ATTEMPTS = 500
RADIO_BODY_MS = (5.0, 10.0)  # the latency body's mean, spikes aside
RADIO_TAIL_MS = 300.0  # the longest spike an attempt may take
RADIO_LOSS = 0.05  # the worst night's share of attempts lost


class RandomScenarioError(ValueError):
    """No solvable draw was found for a seed (it names the seed)."""


def is_random(name: str) -> bool:
    return name.startswith(PREFIX)


def seed_of(name: str) -> int:
    try:
        seed = int(name[len(PREFIX) :])
    except ValueError:
        raise RandomScenarioError(
            f"{name!r}: a random scenario is random:N, N an integer"
        ) from None
    if seed < 0:
        raise RandomScenarioError(f"{name!r}: the seed must be >= 0")
    return seed


def scenario_dict(seed: int) -> dict[str, Any]:
    """The scenario as the TOML file's tables would be: `from_dict` reads it."""
    rng = random.Random(f"nightstand-random-night-{seed}")
    template = tomllib.loads(TEMPLATE.read_text())
    for _ in range(ATTEMPTS):
        d = _draw(rng, template, seed)
        if d is not None:
            # its own stream: the radio's draw never moves the furniture of a seed
            d["radio"] = radio_for(seed)
            return d
    raise RandomScenarioError(f"random:{seed}: no solvable room in {ATTEMPTS} draws")


def radio_for(seed: int) -> dict[str, Any]:
    """The [radio] table of random:`seed`, from its own stream (it moves no furniture)."""
    return radio_dict(random.Random(f"nightstand-random-radio-{seed}"))


def radio_dict(rng: random.Random) -> dict[str, Any]:
    """The night's RF channel (the scenario's [radio] table): a latency body about the paper's
    ~8 ms, a tail of rare long spikes (the paper's unexplained long delay, 50 ms up to RADIO_TAIL_MS
    here), and no loss on half the nights, up to RADIO_LOSS of attempts on the others (the radio
    retries each up to three times)."""
    body_ms, sigma = rng.uniform(*RADIO_BODY_MS), rng.uniform(0.3, 0.8)
    spike_p = rng.uniform(0.005, 0.03)
    spike_ms = [50.0, round(rng.uniform(150.0, RADIO_TAIL_MS), 1)]
    loss = 0.0 if rng.random() < 0.5 else rng.uniform(0.005, RADIO_LOSS)
    return {"latency_mean_ms": round(body_ms + spike_p * sum(spike_ms) / 2, 3),
            "latency_sigma": round(sigma, 3), "spike_p": round(spike_p, 4), "spike_ms": spike_ms,
            "loss": round(loss, 4)}  # fmt: skip


def _room(d: dict[str, Any]) -> Room:
    return Room.from_dict(d["room"])


def _draw(rng: random.Random, template: dict[str, Any], seed: int) -> dict[str, Any] | None:
    d = {k: v for k, v in template.items() if k not in ("room", "obstacles")}
    d["name"], d["seed"] = f"random-{seed}", seed
    d["person"] = dict(template["person"], weight_kg=round(rng.uniform(50, 95), 1),
                       height_m=round(rng.uniform(1.50, 1.90), 2))  # fmt: skip
    timeline = [dict(s) for s in template["person"]["timeline"]]
    timeline[0]["side"] = rng.choice(("back", "left", "right"))
    d["person"]["timeline"] = timeline
    width, height = 5.0, 4.0
    bed = {"name": "bed", "kind": "bed", "x": 1.0, "y": 2.6, "w": 2.0, "h": 1.6, "height_m": 0.55}
    furniture = [bed]
    placed = [Rect(1.0, 2.6, 2.0 + 1.0, 1.6 + 1.0)]  # the bed and the aisles round it stay clear
    for name, (kind, w, h, z) in MOVABLE.items():
        for _ in range(50):
            if rng.random() < 0.5:
                w, h = h, w
            wall = rng.choice(("top", "bottom", "right"))
            if wall == "top":
                x, y = rng.uniform(2.2 + w / 2, width - w / 2), height - h / 2
            elif wall == "bottom":
                x, y = rng.uniform(w / 2, width - w / 2), h / 2
            else:
                x, y = width - w / 2, rng.uniform(h / 2, height - h / 2)
            r = Rect(x, y, w + 0.2, h + 0.2)
            if not any(_overlap(r, p) for p in placed):
                placed.append(r)
                furniture.append({"name": name, "kind": kind, "x": round(x, 3), "y": round(y, 3),
                                  "w": w, "h": h, "height_m": z})  # fmt: skip
                break
        else:
            return None
    room_d: dict[str, Any] = {"width": width, "height": height, "furniture": furniture,
                              "bedside": BEDSIDE}  # fmt: skip
    trial = Room.from_dict(dict(room_d, base={"x": 1.3, "y": 1.35, "theta_deg": 0}))
    base = None
    for _ in range(200):
        x, y = rng.uniform(0.5, width - 0.5), rng.uniform(0.5, 1.4)
        far = math.hypot(x - trial.bedside.x, y - trial.bedside.y) > 1.2
        if far and trial.clearance(x, y, GOAL_CLEARANCE_M) > 0.05:
            base = {"x": round(x, 3), "y": round(y, 3),
                    "theta_deg": round(rng.uniform(-180, 180), 1)}  # fmt: skip
            break
    if base is None:
        return None
    room_d["base"] = base
    room = Room.from_dict(room_d)
    goals = _bedside_points(room)
    start = (room.base.x, room.base.y)
    path = _search(room, start, goals[0], [])
    if path is None or any(_search(room, start, g, []) is None for g in goals[1:]):
        return None
    # The chair: on the way to the bedside, far enough ahead of where the robot is when it is
    # pushed in that it never lands on it, and clear of the person at the bedside.
    after = round(rng.uniform(0.2, 0.5), 2)
    ahead = [p for i, p in enumerate(path) if _length(path[: i + 1]) > after + 0.9
             and math.dist(p, goals[0]) > 0.9]  # fmt: skip
    if not ahead:
        return None
    cx, cy = rng.choice(ahead)
    cx, cy = cx + rng.uniform(-0.15, 0.15), cy + rng.uniform(-0.15, 0.15)
    chair = Rect(cx, cy, *CHAIR)
    # Wherever the robot is when the chair comes (within `after` of its start, whichever way
    # the gateways send it), a robot at full speed can still stop or turn short of it.
    if chair.distance(*start) < after + ROBOT_RADIUS_M + PUSH_GAP_M:
        return None
    corners = chair.corners()
    if not all(0 < x < width and 0 < y < height for x, y in corners):
        return None
    if any(_search(room, start, g, [chair]) is None for g in goals):
        return None
    removal = next(a["at"] for a in template["nightstand"] if a["do"] == "tilt_left")
    d["room"] = room_d
    d["obstacles"] = [
        {"at": 0, "after_robot_m": after, "name": "pushed_chair", "x": round(cx, 3),
         "y": round(cy, 3), "w": CHAIR[0], "h": CHAIR[1]},
        {"at": removal, "name": "pushed_chair", "remove": True},
    ]  # fmt: skip
    return d


def _overlap(a: Rect, b: Rect) -> bool:
    return abs(a.cx - b.cx) * 2 < a.w + b.w and abs(a.cy - b.cy) * 2 < a.h + b.h


def _length(path: list[tuple[float, float]]) -> float:
    return sum(math.dist(p, q) for p, q in zip(path, path[1:], strict=False))


def _bedside_points(room: Room) -> list[tuple[float, float]]:
    """Where the robot may be sent: the bedside, and its mirror across the bed (or past the
    foot end when the mirror is against a wall), as the demo's survey places them."""
    bed, side = room.bed.rect, room.bedside
    nx, ny = -math.sin(bed.theta), math.cos(bed.theta)
    k = (side.x - bed.cx) * nx + (side.y - bed.cy) * ny
    left = (side.x - 2 * k * nx, side.y - 2 * k * ny)
    if room.clearance(left[0], left[1], 0.35) < 0.1:
        c, s = math.cos(bed.theta), math.sin(bed.theta)
        fx, fy = bed.w / 2 + 0.45, bed.h / 4
        left = (bed.cx + c * fx - s * fy, bed.cy + s * fx + c * fy)
    return [(side.x, side.y), left]


def _clearance_grid(room: Room, extra: list[Rect], radius: float) -> np.ndarray:
    """Clearance of a disc of `radius` at every cell centre (rows y, columns x), vectorised."""
    nx, ny = int(room.width / CELL_M), int(room.height / CELL_M)
    xs = (np.arange(nx) + 0.5) * CELL_M
    ys = (np.arange(ny) + 0.5) * CELL_M
    px, py = np.meshgrid(xs, ys)
    out = np.minimum.reduce([px, room.width - px, py, room.height - py]) - radius
    for r in room.obstacles() + list(extra):
        c, s = math.cos(r.theta), math.sin(r.theta)
        dx = (px - r.cx) * c + (py - r.cy) * s
        dy = -(px - r.cx) * s + (py - r.cy) * c
        qx = np.maximum(np.abs(dx) - r.w / 2, 0.0)
        qy = np.maximum(np.abs(dy) - r.h / 2, 0.0)
        out = np.minimum(out, np.hypot(qx, qy) - radius)
    return out


def _search(room: Room, start: tuple[float, float], goal: tuple[float, float],
            extra: list[Rect]) -> list[tuple[float, float]] | None:  # fmt: skip
    """Breadth-first on the grid of free cells (clearance of a ROBOT_CLEARANCE_M disc); the
    start only needs to be clear of the robot's body (0.35 m): the room gateway lets a start
    inside the margin escape.  A goal needs GOAL_CLEARANCE_M: the gateway refuses one inside its
    margin (random:13 put the left service point 0.40 m from the dresser, the camera saw 0.39 m,
    and the robot was never sent); the tracking allowance it may be inside."""
    if room.clearance(start[0], start[1], ROBOT_RADIUS_M, extra) <= 0:
        return None
    if room.clearance(goal[0], goal[1], GOAL_CLEARANCE_M, extra) <= 0:
        return None
    grid = _clearance_grid(room, extra, ROBOT_CLEARANCE_M) > 0
    ny, nx = grid.shape
    free = grid.tolist()  # rows of bools: indexing them is what the search does most

    def cell(p: tuple[float, float]) -> tuple[int, int]:
        return min(nx - 1, max(0, int(p[0] / CELL_M))), min(ny - 1, max(0, int(p[1] / CELL_M)))

    def centre(c: tuple[int, int]) -> tuple[float, float]:
        return ((c[0] + 0.5) * CELL_M, (c[1] + 0.5) * CELL_M)

    # the ends may sit inside the margin: they join the free space within 0.3 m
    seeds = [c for c in _disc(cell(start), 6, nx, ny) if free[c[1]][c[0]]]
    targets = {c for c in _disc(cell(goal), 6, nx, ny) if free[c[1]][c[0]]}
    if not seeds or not targets:
        return None
    prev: dict[tuple[int, int], tuple[int, int] | None] = {c: None for c in seeds}
    queue = deque(seeds)
    while queue:
        c = queue.popleft()
        if c in targets:
            out = []
            node: tuple[int, int] | None = c
            while node is not None:
                out.append(centre(node))
                node = prev[node]
            return [start, *reversed(out), goal]
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (c[0] + dx, c[1] + dy)
            if 0 <= n[0] < nx and 0 <= n[1] < ny and n not in prev and free[n[1]][n[0]]:
                prev[n] = c
                queue.append(n)
    return None


def _disc(c: tuple[int, int], r: int, nx: int, ny: int) -> list[tuple[int, int]]:
    return [(c[0] + i, c[1] + j) for i in range(-r, r + 1) for j in range(-r, r + 1)
            if i * i + j * j <= r * r and 0 <= c[0] + i < nx and 0 <= c[1] + j < ny]  # fmt: skip
