"""Where a person's mass is on the bed, per pose: segment points and the centre of pressure.

Bed coordinates: origin at the bed centre, x across the bed (+ = right side, lying supine), y along
it (+ = head end), metres.  A posture is a handful of joint parameters (hip position, body axis,
trunk elevation, leg angles, how much weight goes to the floor); every pose is one setting of them
and every movement is a path between two settings, so one body model gives both the static poses
and the transients between them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

from sim_devices.bed import anthropometry as A
from sim_devices.bed.anthropometry import Person
from sim_devices.bed.bed import Bed


@dataclass(frozen=True)
class Posture:
    hip_x: float  # m
    hip_y: float  # m
    axis_deg: float = 0.0  # feet direction: 0 = towards the foot end, +90 = towards the right edge
    trunk_deg: float = 0.0  # trunk elevation: 0 lying, 90 upright
    hip_flex_deg: float = 0.0  # in-plane hip flexion of both legs (side lying), signed by side
    knee_flex_deg: float = 0.0  # in-plane knee flexion (side lying)
    knee_up_deg: float = 0.0  # one thigh raised out of the bed plane (sitting with one leg up)
    leg_up_side: float = 1.0  # which leg is raised: +1 right, -1 left
    floor_share: float = 0.0  # 0..1: feet and half the shanks carried by the floor
    floor_push: float = 0.0  # fraction of body weight pushed into the floor through the feet
    bed_share: float = 1.0  # fraction of the person on the bed at all (0 = out of bed)

    def lerp(self, other: Posture, s: float) -> Posture:
        """The posture a fraction s of the way to `other` (joint angles move together)."""
        vals = {}
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            vals[f.name] = a + (b - a) * s
        vals["leg_up_side"] = other.leg_up_side if other.knee_up_deg else self.leg_up_side
        return Posture(**vals)


def _rot(v: tuple[float, float], deg: float) -> tuple[float, float]:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return (v[0] * c - v[1] * s, v[0] * s + v[1] * c)


def body_points(person: Person, p: Posture) -> list[tuple[float, float, float, str]]:
    """(mass kg on the bed, x, y, segment) for every segment that rests on the bed."""
    H, M = person.height_m, person.weight_kg * p.bed_share
    u = _rot((0.0, -1.0), p.axis_deg)  # towards the feet
    v = (-u[1], u[0])  # the right-hand side of a person facing up, lying feet-first
    hx, hy = p.hip_x, p.hip_y
    up = math.cos(math.radians(p.trunk_deg))  # in-plane share of the upper body's lever arm
    pts: list[tuple[float, float, float, str]] = []

    def at(d: float, lat: float) -> tuple[float, float]:
        return (hx + u[0] * d + v[0] * lat, hy + u[1] * d + v[1] * lat)

    # Pushing on the feet unloads the seat, not the head: take it from the trunk.
    trunk_mass = A.TRUNK - p.floor_push
    pts.append((M * A.HEAD_NECK, *at(-A.HEAD_FROM_HIP * H * up, 0.0), "head"))
    pts.append((M * trunk_mass, *at(-A.TRUNK_FROM_HIP * H * up, 0.0), "trunk"))
    for side in (-1.0, 1.0):
        pts.append((M * A.ARM, *at(-A.ARM_FROM_HIP * H * up, side * A.ARM_LATERAL * H), "arm"))
    feet_on_bed = 1.0 - p.floor_share
    shanks_on_bed = 1.0 - 0.5 * p.floor_share
    for side in (-1.0, 1.0):
        base = at(0.0, side * A.LEG_LATERAL * H)
        if p.knee_up_deg > 0 and side == np.sign(p.leg_up_side):
            e = math.radians(p.knee_up_deg)
            knee_d = A.THIGH_LEN * H * math.cos(e)
            drop = A.THIGH_LEN * H * math.sin(e)
            shank_d = math.sqrt(max((A.SHANK_LEN * H) ** 2 - drop**2, 0.0))
            # A raised knee falls a little outwards.
            out = side * 0.04 * p.knee_up_deg / 70.0
            thigh = at(A.SEGMENT_COM * knee_d, side * A.LEG_LATERAL * H + out)
            shank = at(knee_d + A.SEGMENT_COM * shank_d, side * A.LEG_LATERAL * H + out)
            foot = at(knee_d + shank_d + A.FOOT_COM_FROM_ANKLE * H, side * A.LEG_LATERAL * H)
        else:
            d1 = _rot(u, p.hip_flex_deg)
            d2 = _rot(d1, -math.copysign(p.knee_flex_deg, p.hip_flex_deg or 1.0))
            tl, sl = A.THIGH_LEN * H, A.SHANK_LEN * H
            knee = (base[0] + d1[0] * tl, base[1] + d1[1] * tl)
            ankle = (knee[0] + d2[0] * sl, knee[1] + d2[1] * sl)
            c = A.SEGMENT_COM
            thigh = (base[0] + d1[0] * tl * c, base[1] + d1[1] * tl * c)
            shank = (knee[0] + d2[0] * sl * c, knee[1] + d2[1] * sl * c)
            fc = A.FOOT_COM_FROM_ANKLE * H
            foot = (ankle[0] + d2[0] * fc, ankle[1] + d2[1] * fc)
        pts.append((M * A.THIGH, *thigh, "thigh"))
        pts.append((M * A.SHANK * shanks_on_bed, *shank, "shank"))
        pts.append((M * A.FOOT * feet_on_bed, *foot, "foot"))
    return pts


def cop_of(person: Person, p: Posture, bed: Bed) -> tuple[float, float, float]:
    """(load kg on the bed, x, y) of the person; points beyond the frame rest on its rail."""
    pts = body_points(person, p)
    m = np.array([q[0] for q in pts])
    x = np.clip([q[1] for q in pts], -bed.width_m / 2, bed.width_m / 2)
    y = np.clip([q[2] for q in pts], -bed.length_m / 2, bed.length_m / 2)
    total = float(m.sum())
    if total <= 1e-9:
        return 0.0, 0.0, 0.0
    return total, float(m @ x / total), float(m @ y / total)


def chest_point(person: Person, p: Posture) -> tuple[float, float]:
    """Where breathing moves mass: the trunk's centre of mass."""
    for _m, x, y, name in body_points(person, p):
        if name == "trunk":
            return x, y
    raise AssertionError("a body has a trunk")


# ---- the poses -------------------------------------------------------------------------------


def _lying_hip_y(person: Person, bed: Bed) -> float:
    return bed.length_m / 2 - person.pillow_gap_m - (1.0 - A.HIP_H) * person.height_m


def lying_supine(person: Person, bed: Bed, rng: np.random.Generator) -> Posture:
    return Posture(
        hip_x=person.lateral_m + rng.normal(0, 0.01),
        hip_y=_lying_hip_y(person, bed) + rng.normal(0, 0.004),
    )


def lying_side(person: Person, bed: Bed, rng: np.random.Generator, side: float = 0.0) -> Posture:
    """On one side, knees drawn up a little; the body's mass moves towards the side faced."""
    side = side or float(rng.choice([-1.0, 1.0]))
    return Posture(
        hip_x=person.lateral_m + side * rng.uniform(0.03, 0.07),
        hip_y=_lying_hip_y(person, bed) + rng.normal(0, 0.01),
        hip_flex_deg=side * rng.uniform(20.0, 45.0),
        knee_flex_deg=rng.uniform(20.0, 50.0),
    )


def reclining(
    person: Person, bed: Bed, rng: np.random.Generator, angle_deg: float = 0.0
) -> Posture:
    """Head end of the bed raised; the trunk follows the back section and the hips slide down."""
    angle = angle_deg or float(rng.uniform(45.0, 60.0))
    return Posture(
        hip_x=person.lateral_m + rng.normal(0, 0.01),
        hip_y=_lying_hip_y(person, bed) - person.recline_slide_m * angle / 60.0,
        trunk_deg=angle,
    )


def sitting_up(person: Person, bed: Bed, rng: np.random.Generator) -> Posture:
    """Sitting upright in bed, legs stretched out (long sitting); the hips stay where they lay."""
    return Posture(
        hip_x=person.lateral_m + rng.normal(0, 0.005),
        hip_y=_lying_hip_y(person, bed) + rng.normal(0, 0.003),
        trunk_deg=person.sit_trunk_deg + rng.normal(0, 0.5),
    )


def sitting_leg_up(person: Person, bed: Bed, rng: np.random.Generator) -> Posture:
    """Sitting upright in bed with one knee drawn up, its foot flat on the mattress.

    The thigh's elevation is 45-65 deg: a typical knee flexion for "one leg up" while sitting
    (decided for realism; 70-85 deg, as before, is a knee drawn up tight).
    """
    return replace(
        sitting_up(person, bed, rng),
        knee_up_deg=float(rng.uniform(45.0, 65.0)),
        leg_up_side=float(rng.choice([-1.0, 1.0])),
    )


def sitting_edge(person: Person, bed: Bed, rng: np.random.Generator, side: float = 0.0) -> Posture:
    """Sitting on the side edge, feet on the floor: the pre-exit pose (the paper's "sitting")."""
    side = side or float(rng.choice([-1.0, 1.0]))
    depth = float(rng.uniform(0.18, 0.28))  # hip joint to the mattress edge
    return Posture(
        hip_x=side * (bed.width_m / 2 - depth),
        hip_y=_lying_hip_y(person, bed) + rng.uniform(-0.05, 0.10),
        axis_deg=side * 90.0,
        trunk_deg=90.0,
        floor_share=1.0,
        floor_push=float(rng.uniform(0.0, 0.08)),
    )


def out_of_bed(person: Person, bed: Bed, rng: np.random.Generator, side: float = 0.0) -> Posture:
    """Stood up from the edge: nothing of the person left on the bed."""
    return replace(sitting_edge(person, bed, rng, side), bed_share=0.0, floor_push=0.0)


PoseFactory = Callable[..., Posture]

# Label -> factory.  The five poses of the paper plus out of bed (see host/pose/__init__.py for
# how they map onto the paper's words); lying covers supine and both sides.
POSES: dict[str, PoseFactory] = {
    "lying": lambda person, bed, rng: (
        lying_supine(person, bed, rng) if rng.random() < 0.5 else lying_side(person, bed, rng)
    ),
    "reclining": reclining,
    "sitting_up": sitting_up,
    "sitting_leg_up": sitting_leg_up,
    "sitting": sitting_edge,
    "out_of_bed": out_of_bed,
}
