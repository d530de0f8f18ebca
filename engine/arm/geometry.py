"""The arm's geometry: segment lengths, joint limits, forward and inverse kinematics, and the
shoulder-centred polar frame (azimuth, distance) the reach field lives in.

Table frame: metres, the right shoulder at the origin, +x to the right, +y forward (away from the
body). The shoulder angle ``q1`` is the upper arm's direction, counter-clockwise from +x; the elbow
angle ``q2`` is the forearm's flexion relative to the upper arm (positive: towards the body's
midline). Azimuth is measured like ``q1`` (90 degrees = straight ahead of the shoulder).

Segment lengths from Winter's anthropometric fractions of body height H (Biomechanics and Motor
Control of Human Movement, table 4.1: upper arm 0.186 H, forearm 0.146 H, hand 0.108 H) for an
adult of H = 1.70 m: upper arm 0.32 m; forearm (0.25 m) plus 0.45 of the hand (0.08 m) to the
palm, where the grasp is, 0.33 m. Joint limits: the horizontal shoulder range of -20..160 degrees
and elbow flexion 0..145 degrees (the usual clinical ranges).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


# the arm's parts as capsules (its pymunk shapes' radii, m): upper arm, forearm, hand
UPPER_RADIUS_M, FOREARM_RADIUS_M, HAND_RADIUS_M = 0.045, 0.035, 0.04
# the posture every reach starts from: the palm near the body, in front of the right shoulder
START_DEG = (-10.0, 145.0)


@dataclass(frozen=True)
class ArmGeometry:
    upper_m: float = 0.32
    forearm_m: float = 0.33  # elbow to palm
    shoulder_deg: tuple[float, float] = (-20.0, 160.0)
    elbow_deg: tuple[float, float] = (0.0, 145.0)

    def __post_init__(self) -> None:
        if not (self.upper_m > 0 and self.forearm_m > 0):
            raise ValueError("upper_m, forearm_m: must be > 0")
        for name in ("shoulder_deg", "elbow_deg"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"{name}: low must be below high, got {low}..{high}")

    def elbow(self, q1: float) -> tuple[float, float]:
        return (self.upper_m * math.cos(q1), self.upper_m * math.sin(q1))

    def hand(self, q1: float, q2: float) -> tuple[float, float]:
        ex, ey = self.elbow(q1)
        return (ex + self.forearm_m * math.cos(q1 + q2), ey + self.forearm_m * math.sin(q1 + q2))

    def posture_json(self, q1: float, q2: float) -> dict[str, Any]:
        """A posture as the frames and the compare view send it (the one builder of it): the
        joints in degrees, the elbow and the palm on the table."""
        ex, ey = self.elbow(q1)
        hx, hy = self.hand(q1, q2)
        return {
            "shoulder_deg": round(math.degrees(q1), 2),
            "elbow_deg": round(math.degrees(q2), 2),
            "elbow": [round(ex, 4), round(ey, 4)],
            "hand": [round(hx, 4), round(hy, 4)],
        }

    def jacobian(self, q1: float, q2: float) -> np.ndarray:
        """d(hand x, y) / d(q1, q2)."""
        return self.point_jacobian(q1, q2, 1.0)

    def point_jacobian(self, q1: float, q2: float, fraction: float) -> np.ndarray:
        """d(x, y) / d(q1, q2) of the point ``fraction`` of the way from the elbow to the palm."""
        l1, a = self.upper_m, fraction * self.forearm_m
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        return np.array([[-l1 * s1 - a * s12, -a * s12], [l1 * c1 + a * c12, a * c12]])

    def reachable(self, x: float, y: float) -> tuple[float, float]:
        """The nearest point to (x, y) whose distance the arm can take (its elbow limits)."""
        r = math.hypot(x, y)
        low, high = self.distance_range()
        if r < 1e-9:
            return (0.0, low)
        clipped = min(max(r, low), high)
        return (x * clipped / r, y * clipped / r)

    def distance_range(self) -> tuple[float, float]:
        """Shoulder-hand distances the elbow's range allows."""
        l1, l2 = self.upper_m, self.forearm_m
        flexed = math.radians(self.elbow_deg[1])
        straight = math.radians(self.elbow_deg[0])
        near = math.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(flexed))
        far = math.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * math.cos(straight))
        return (near, far)

    def reach_gap(self, x: float, y: float) -> float:
        """How far (m) from (x, y) the palm stays at best within the joint limits: 0 for a point
        the palm can be put on; more where the elbow's or the shoulder's range stops it (in
        front of the shoulder to its right, the shoulder's -20 degrees)."""
        hx, hy = self.hand(*self.inverse(x, y))
        return math.hypot(hx - x, hy - y)

    def inverse(self, x: float, y: float) -> tuple[float, float]:
        """Joint angles (rad) that put the palm at (x, y), the elbow flexed towards the midline,
        within the joint limits (an unreachable point: the nearest reachable one on its ray)."""
        x, y = self.reachable(x, y)
        l1, l2 = self.upper_m, self.forearm_m
        r2 = x * x + y * y
        c2 = max(-1.0, min(1.0, (r2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)))
        q2 = math.acos(c2)
        q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        low, high = (math.radians(v) for v in self.shoulder_deg)
        return (min(max(q1, low), high), min(max(q2, math.radians(self.elbow_deg[0])), math.radians(self.elbow_deg[1])))


def polar(x: float, y: float) -> tuple[float, float]:
    """(azimuth in degrees, distance in m) of a table point from the shoulder."""
    return (math.degrees(math.atan2(y, x)), math.hypot(x, y))


def polar_axes(x: float, y: float) -> np.ndarray:
    """Rows: the unit vectors of azimuth (counter-clockwise tangent) and distance (radial) at a point."""
    a = math.atan2(y, x)
    return np.array([[-math.sin(a), math.cos(a)], [math.cos(a), math.sin(a)]])


def arm_parts(geometry: ArmGeometry, posture: tuple[float, float]) -> tuple[tuple[str, tuple[float, float], tuple[float, float], float], ...]:
    """The arm's parts in ``posture`` as capsules: (name, one end, the other end, radius)."""
    elbow, palm = geometry.elbow(posture[0]), geometry.hand(*posture)
    return (("upper arm", (0.0, 0.0), elbow, UPPER_RADIUS_M), ("forearm", elbow, palm, FOREARM_RADIUS_M), ("hand", palm, palm, HAND_RADIUS_M))


def arm_gaps(geometry: ArmGeometry, posture: tuple[float, float], distance_to: Callable[[float, float], float]) -> list[tuple[str, float]]:
    """For each part of the arm in ``posture`` (upper arm, forearm, hand, as capsules of this
    module's radii), the smallest gap between its surface and a thing whose distance from a
    point is ``distance_to(x, y)`` (<= 0 inside it), sampled at 41 points along the part."""
    return [
        (name, min(distance_to(a[0] + (b[0] - a[0]) * k / 40, a[1] + (b[1] - a[1]) * k / 40) for k in range(41)) - radius)
        for name, a, b, radius in arm_parts(geometry, posture)
    ]
