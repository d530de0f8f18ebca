"""The palm's steering field: the e-puck's heading field, over the direction the palm moves in.

The reach field (2-D, engine/arm/reach_field.py) decides *where* to reach; this field decides
*which way* the palm goes there, and it is where the obstacles near the arm come in, as they do
for the e-puck (Bicho, Mallet & Schoener 2000; docs/model.md section 13). It is the paper's field
over a full turn (72 cells of 5 degrees, circular: the palm may move any way on the table), with
the e-puck's tau, h, kernel, global inhibition, boost and cue shape (amplitude 4, 20 degrees wide).
Its inputs:

* the target direction: a bump at the direction from the felt palm to the reach goal;
* the arm's free space: each ray that sees a block pushes down every palm direction that would
  move the ray's point on the arm into what it sees (the part's collision cone, below). The hand
  moves with the palm; a forearm point moves as the palm's velocity mapped through the two
  points' Jacobians, so its blocked palm directions are that cone mapped back;
* the boost while no direction is above threshold.

The felt joints and the rays are the proprioceptive sample, so all but the goal come through the
proprioceptive delay line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from engine.arm.body import SENSOR_RAYS
from engine.arm.geometry import FOREARM_RADIUS_M, HAND_RADIUS_M, ArmGeometry
from engine.boost import Boost, BoostParams
from engine.cues import CUE_AMPLITUDE, CUE_WIDTH_DEG
from engine.field import Field
from engine.free_space import FreeSpaceParams
from engine.simulation import FIELD_PRESETS

FULL_TURN = FIELD_PRESETS["full-turn"]


@dataclass(frozen=True)
class SteeringParams:
    ray_aperture_deg: float = 22.5  # the hand's rays are 22.5 degrees apart: each ray stands for that cone
    hand_radius_m: float = HAND_RADIUS_M
    depth: float = FreeSpaceParams().depth  # the e-puck's free-space depth: no peak forms there
    edge_deg: float = FreeSpaceParams().edge_deg  # one cell
    boost: BoostParams = BoostParams()


def collision_half_width_deg(distance_m: float, radius_m: float, aperture_deg: float) -> float:
    """How far either side of a ray a part of the arm (a disc of ``radius_m`` round the ray's
    point) may not move: a hit ``distance_m`` beyond its surface, anywhere in the ray's cone of
    ``aperture_deg``, is touched by any motion within ``a/2 + asin(R / (R + d))`` of the ray,
    the part's collision cone. (The e-puck's Bicho range, ``atan(tan(a/2) + R / (R + d))``, is
    narrower at every distance, the more so the nearer the hit (for the hand's rays: 28 against
    31 degrees at d = 2R, 35 against 41 at d = R): with it the hand clipped the block's corners.)"""
    return 0.5 * aperture_deg + math.degrees(math.asin(radius_m / (radius_m + max(distance_m, 0.0))))


class PalmSteering:
    def __init__(self, dt: float, geometry: ArmGeometry, params: SteeringParams = SteeringParams()) -> None:
        self.dt = dt
        self.geometry = geometry
        self.params = params
        self.space = FULL_TURN.space
        self._weights = FULL_TURN.weights()
        angles = np.radians(self.space.angles_deg)
        self._unit = np.stack([np.cos(angles), np.sin(angles)])
        self.settled = settled_activation(dt, params)
        self.reset()

    def reset(self) -> None:
        self.field = self._new_field()
        self.boost = Boost(self.params.boost, self.dt)
        self.decision_deg: float | None = None
        self.input = np.zeros(self.space.size)

    def step(self, target_deg: float | None, joints: tuple[float, float] | None, ray_m: tuple[float, ...] | None) -> np.ndarray:
        """One Euler step on this step's inputs (the felt joints and rays, delayed)."""
        stimulus = np.zeros(self.space.size)
        if target_deg is not None:
            stimulus += self.space.bump(target_deg, CUE_WIDTH_DEG, CUE_AMPLITUDE)
        if joints is not None and ray_m is not None:
            stimulus += self.obstacle_input(joints, ray_m)
        self.input = stimulus
        u = self.field.step(stimulus + self.boost.level)
        self.boost.update(bool(u.max() > 0.0))
        return u

    def obstacle_input(self, joints: tuple[float, float], ray_m: tuple[float, ...]) -> np.ndarray:
        """The arm's free space over the palm's directions (<= 0): for each ray that sees a block,
        the palm directions that would move the ray's point on the arm into its collision cone."""
        q1, q2 = joints
        forearm = q1 + q2
        hand_inverse: np.ndarray | None = None
        outside: np.ndarray | None = None  # degrees from each palm direction to the nearest blocked range
        for (fraction, relative), distance in zip(SENSOR_RAYS, ray_m):
            if not math.isfinite(distance):
                continue
            ray_deg = math.degrees(forearm + relative)
            if fraction >= 1.0:  # the hand moves with the palm
                off = self.space.distances(ray_deg)
                radius = self.params.hand_radius_m
            else:  # a forearm point moves at J_point J_hand^-1 times the palm's velocity
                if hand_inverse is None:
                    hand_inverse = np.linalg.inv(self.geometry.jacobian(q1, q2) + 1e-9 * np.eye(2))
                moved = self.geometry.point_jacobian(q1, q2, fraction) @ hand_inverse @ self._unit
                off = np.abs((np.degrees(np.arctan2(moved[1], moved[0])) - ray_deg + 180.0) % 360.0 - 180.0)
                radius = FOREARM_RADIUS_M
            off -= collision_half_width_deg(distance, radius, self.params.ray_aperture_deg)
            outside = off if outside is None else np.minimum(outside, off, out=outside)
        if outside is None:
            return np.zeros(self.space.size)
        np.maximum(outside, 0.0, out=outside)
        return -self.params.depth * np.exp(-0.5 * (outside / self.params.edge_deg) ** 2)

    def decide(self) -> None:
        """The readout: the peak's direction, None without a peak."""
        self.decision_deg = self.space.peak_heading(self.field.u)

    def holds(self, direction_deg: float) -> bool:
        """Whether the field is still above threshold at a direction."""
        return (self.space.value_at(self.field.u, direction_deg) or 0.0) > 0.0

    def support(self, direction_deg: float) -> float:
        """The field's activation at a direction over a settled single-cue peak's: 0..1."""
        value = self.space.value_at(self.field.u, direction_deg)
        return float(np.clip((value or 0.0) / self.settled, 0.0, 1.0))

    def _new_field(self) -> Field:
        return _field(self._weights, self.dt)


def _field(weights: np.ndarray, dt: float) -> Field:
    return Field(weights, h=FULL_TURN.h, tau=FULL_TURN.tau_s, dt=dt, output=FULL_TURN.output)


@lru_cache(maxsize=8)
def settled_activation(dt: float, params: SteeringParams) -> float:
    """The peak a lone target cue holds once settled (the speed's full-scale reference), with the
    boost; computed once per step and parameters, not for every reach."""
    field, boost = _field(FULL_TURN.weights(), dt), Boost(params.boost, dt)
    stimulus = FULL_TURN.space.bump(180.0, CUE_WIDTH_DEG, CUE_AMPLITUDE)
    u = field.u
    for _ in range(int(round(4.0 / dt))):
        u = field.step(stimulus + boost.level)
        boost.update(bool(u.max() > 0))
    return float(max(u.max(), 1e-3))


def direction_deg(from_xy: tuple[float, float], to_xy: tuple[float, float]) -> float | None:
    """The direction (degrees, 0..360) from one table point to another; None if they coincide."""
    dx, dy = to_xy[0] - from_xy[0], to_xy[1] - from_xy[1]
    if math.hypot(dx, dy) < 1e-6:
        return None
    return math.degrees(math.atan2(dy, dx)) % 360.0
