"""Pressure maps (PhysioNet PMD, experiment ii) seen as the four corner loads of a bed.

A 64 x 27 map (row 0 = foot end, ~44 counts where nothing presses) is tared, its noise floor cut,
and reduced to total load P and centre of pressure; the statics of a rigid frame on four legs
then give each corner F = P/4 (1 +- 2u +- 2v) with u, v the CoP as fractions of the mat's width
and length.  The mat stands in for the bed frame, so the result is in map counts, not kg.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from host.pose.dataset import DataError, SubjectData

TARE = 44.0
NOISE_FLOOR = 10.0  # counts above the tare that are still sensor noise, not a body
SHAPE = (64, 27)
MATS = {"Air_Mat": "Air", "Sponge_Mat": "Sponge"}
X_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
Y_SIGN = np.array([1.0, 1.0, -1.0, -1.0])


@dataclass(frozen=True)
class MapLoads:
    subject: str  # "S1"
    mat: str  # "Air" / "Sponge"
    code: str  # "F1", "B3", ...
    loads: np.ndarray  # (4,) head_left, head_right, foot_left, foot_right


def read_map(path: Path) -> np.ndarray:
    a = np.loadtxt(path)
    if a.shape != SHAPE:
        raise DataError(f"{path}: pressure map of shape {a.shape}, expected {SHAPE}")
    return a


def corner_loads(m: np.ndarray, tare: float = TARE, floor: float = NOISE_FLOOR) -> np.ndarray:
    p = m - tare
    p[p < floor] = 0.0
    total = p.sum()
    if total <= 0:
        return np.zeros(4)
    rows, cols = np.indices(p.shape)
    v = ((rows * p).sum() / total - (SHAPE[0] - 1) / 2) / SHAPE[0]  # + towards the head end
    u = ((cols * p).sum() / total - (SHAPE[1] - 1) / 2) / SHAPE[1]
    return total / 4.0 * (1.0 + X_SIGN * 2 * u + Y_SIGN * 2 * v)


def load_pmd(root: Path, codes: tuple[str, ...] | None = None) -> list[MapLoads]:
    """Every map under root/S*/<mat>/Matrix_<mat>_<code>.txt (optionally only these codes)."""
    if not root.is_dir():
        raise DataError(f"{root}: PMD experiment-ii directory not found")
    out = []
    pat = re.compile(r"Matrix_(Air|Sponge)_([A-Z]\d+)\.txt$")
    for path in sorted(root.glob("S*/*_Mat/Matrix_*.txt")):
        m = pat.search(path.name)
        if not m or (codes and m.group(2) not in codes):
            continue
        subject = path.parts[-3]
        out.append(MapLoads(subject, m.group(1), m.group(2), corner_loads(read_map(path))))
    if not out:
        raise DataError(f"{root}: no pressure maps found")
    return out


# The dataset's posture codes (tests/data/README.md) as the two questions a bed can ask: which
# side the person lies on, and how far the head of the bed is raised.  G1-G3 appear in one
# session only and are not described by the dataset: left out.
def lying_side(code: str) -> str | None:
    """supine / left / right for a lying code, None for codes the dataset does not describe."""
    letter, n = code[0], int(code[1:])
    if letter in "BF":
        return "supine"
    if letter == "C" or (letter == "E" and n in (1, 2, 5)):
        return "right"
    if letter == "D" or (letter == "E" and n in (3, 4, 6)):
        return "left"
    return None


def head_angle_deg(code: str) -> float | None:
    """Head-of-bed angle: F1..F7 are 0, 10, ..., 60 deg; every other described code is flat."""
    if lying_side(code) is None:
        return None
    return 10.0 * (int(code[1:]) - 1) if code[0] == "F" else 0.0


RAISED_DEG = 30.0  # "head of bed raised": 30 deg or more, the usual clinical threshold


def head_raised(code: str) -> str | None:
    a = head_angle_deg(code)
    return None if a is None else ("raised" if a >= RAISED_DEG else "flat")


def as_subjects(
    maps: list[MapLoads], label_of: dict[str, str], seconds: int = 5
) -> list[SubjectData]:
    """One CSV-contract subject per (subject, mat) session: each map held for `seconds` at 1 Hz.

    The maps are averages of ~20 frames, so the held samples are constant: window spreads and
    energies are zero here, and only load and CoP features carry information.
    """
    sessions: dict[str, list[MapLoads]] = {}
    for m in maps:
        if m.code in label_of:
            sessions.setdefault(f"{m.subject}-{m.mat}", []).append(m)
    out = []
    for name, ms in sessions.items():
        ms.sort(key=lambda m: (m.code[0], int(m.code[1:])))  # the dataset's order: B1..B10, C1..
        t, labels, loads = [], [], []
        for k, m in enumerate(ms):
            for s in range(seconds):
                t.append(k * (seconds + 10) + s)  # a gap between maps: they are separate holds
                labels.append(label_of[m.code])
                loads.append(m.loads)
        out.append(
            SubjectData(name, np.array(t, float), np.array(labels, object), np.array(loads), 0)
        )
    return out


def side_ceiling(maps: list[MapLoads], steps: int = 161) -> float:
    """An upper bound on supine / left / right from the lateral CoP of four corner loads.

    Deliberately dishonest, to bound every honest method from above: each session's lateral CoP
    is measured from that session's own supine median (which needs the labels being scored), and
    the two thresholds (right below one, left above the other, supine between) are chosen on the
    scored maps themselves.  Balanced accuracy over the lying codes; a classifier that sees only
    the four corner loads of a static hold has the lateral CoP, the along-bed CoP and the total
    to go on, and the along-bed CoP does not tell the side.
    """
    sessions: dict[str, list[tuple[str, float]]] = {}
    for m in maps:
        side = lying_side(m.code)
        if side is not None:
            total = m.loads.sum()
            u = (m.loads[1] + m.loads[3] - m.loads[0] - m.loads[2]) / (2 * total)
            sessions.setdefault(f"{m.subject}-{m.mat}", []).append((side, float(u)))
    ys, xs = [], []
    for rows in sessions.values():
        supine = [u for s, u in rows if s == "supine"]
        if not supine:
            continue
        ref = float(np.median(supine))
        ys += [s for s, _ in rows]
        xs += [u - ref for _, u in rows]
    y, x = np.array(ys, dtype=object), np.array(xs)
    if not len(y):
        raise DataError("no lying maps with a supine reference in the session")
    # Recall of each class for every pair of cuts a <= b, from each class's sorted values.
    cuts = np.quantile(x, np.linspace(0.0, 1.0, steps))
    per = {c: np.sort(x[y == c]) for c in ("right", "supine", "left")}  # the order along u
    n_of = {c: max(len(v), 1) for c, v in per.items()}
    below = {c: np.searchsorted(v, cuts, side="left") / n_of[c] for c, v in per.items()}
    above = {c: 1.0 - np.searchsorted(v, cuts, side="right") / n_of[c] for c, v in per.items()}
    right = below["right"][:, None]  # a: rows
    left = above["left"][None, :]  # b: columns
    supine = 1.0 - below["supine"][:, None] - above["supine"][None, :]
    n = sum(1 for v in per.values() if len(v))
    bal = (right * (len(per["right"]) > 0) + supine + left * (len(per["left"]) > 0)) / n
    ok = np.triu(np.ones((steps, steps), bool))  # a <= b
    return float(bal[ok].max())
