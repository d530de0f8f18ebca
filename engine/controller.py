"""Heading dynamics (the dynamic approach of Schöner, Bicho et al.) turned into wheel speeds.

    dphi/dt = -lambda_tar sin(phi - psi_tar)                                   (attractor)
              + sum_i lambda_i (phi - psi_i) exp(-(phi - psi_i)^2 / (2 sigma_i^2))   (repellers)

psi_tar is the heading read out of the field at the last integration-window boundary; each
infrared sensor i that sees an obstacle at distance d_i adds a repeller at its direction psi_i
with strength lambda_i = beta1 exp(-d_i / beta2) and angular range
sigma_i = atan(tan(aperture / 2) + R / (R + d_i)) (Bicho 1999). The forward speed drops as the
nearest obstacle ahead comes within ``slow_distance_m`` and while the robot is turned away from
its attractor. While the search (engine/search.py) scans, the robot turns on the spot and the
decision is ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from engine.cues import ProprioSample
from engine.robot import EPuckParams


_AHEAD_RAD = math.radians(50.0)  # the front four IR sensors (+-18, +-45 degrees)
_DEADLOCK_TURN = 0.2  # rad/s


@dataclass(frozen=True)
class ControllerParams:
    attractor_gain: float = 4.0  # lambda_tar, 1/s
    obstacle_gain: float = 20.0  # beta1, 1/s
    obstacle_decay_m: float = 0.03  # beta2
    sensor_aperture_deg: float = 30.0
    obstacle_range_m: float = 0.08  # obstacles farther than this are ignored
    cruise_speed: float = 0.10  # m/s, below the e-puck's 0.128 top speed to leave room to turn
    slow_distance_m: float = 0.06
    stop_distance_m: float = 0.01


@dataclass(frozen=True)
class WheelCommand:
    left: float
    right: float
    forward: float
    turn_rate: float


class HeadingController:
    def __init__(self, params: ControllerParams = ControllerParams(), robot: EPuckParams = EPuckParams()) -> None:
        self.params = params
        self.robot = robot
        self._tan_half_aperture = math.tan(math.radians(params.sensor_aperture_deg) / 2)

    def command(
        self,
        heading_deg: float,
        attractor_deg: float | None,
        proprio: ProprioSample | None,
        *,
        scan_rate: float | None = None,
    ) -> WheelCommand:
        """Wheel speeds for the current heading estimate, the held decision and the (possibly
        delayed) proprioceptive sample; ``scan_rate`` (rad/s) turns on the spot instead."""
        p = self.params
        phi = math.radians(heading_deg)
        turn = 0.0
        forward = 0.0
        if scan_rate is not None:
            turn = scan_rate
        elif attractor_deg is not None:
            misalignment = phi - math.radians(attractor_deg)
            turn = -p.attractor_gain * math.sin(misalignment)
            forward = p.cruise_speed * max(0.0, math.cos(misalignment))

        if proprio is not None:
            # a handful of sensors: plain Python beats numpy's per-call overhead here
            repel = 0.0
            nearest_ahead = math.inf
            left_clear = right_clear = 0.0
            radius = self.robot.body_radius
            for direction, d in zip(proprio.obstacle_deg, proprio.obstacle_m):
                if d >= p.obstacle_range_m:
                    continue
                alpha = math.radians((direction - heading_deg + 180.0) % 360.0 - 180.0)
                strength = p.obstacle_gain * math.exp(-d / p.obstacle_decay_m)
                sigma = math.atan(self._tan_half_aperture + radius / (radius + d))
                repel -= strength * alpha * math.exp(-(alpha * alpha) / (2 * sigma * sigma))
                if abs(alpha) <= _AHEAD_RAD:
                    nearest_ahead = min(nearest_ahead, d)
                    if alpha > 0:
                        left_clear += p.obstacle_range_m - d
                    else:
                        right_clear += p.obstacle_range_m - d
            if nearest_ahead < math.inf:
                slow = (nearest_ahead - p.stop_distance_m) / (p.slow_distance_m - p.stop_distance_m)
                forward *= min(1.0, max(0.0, slow))
                if abs(repel + turn) < _DEADLOCK_TURN:
                    # head-on, the repellers and the attractor cancel: turn to the freer side
                    side = 1.0 if left_clear <= right_clear else -1.0
                    repel += side * p.obstacle_gain * math.exp(-nearest_ahead / p.obstacle_decay_m)
            turn += repel
        return self._wheels(forward, turn)

    def _wheels(self, forward: float, turn: float) -> WheelCommand:
        """Differential drive: v +- omega b / 2, scaled down together so the turn rate survives."""
        half_base = self.robot.wheel_base / 2
        left = forward - turn * half_base
        right = forward + turn * half_base
        top = self.robot.max_wheel_speed
        largest = max(abs(left), abs(right))
        if largest > top:
            # keep the turn, give up forward speed first
            turn = max(-top / half_base, min(top / half_base, turn))
            forward = math.copysign(max(0.0, top - abs(turn) * half_base), forward) if forward else 0.0
            left = forward - turn * half_base
            right = forward + turn * half_base
        return WheelCommand(left, right, forward, turn)

    @staticmethod
    def stop() -> WheelCommand:
        return WheelCommand(0.0, 0.0, 0.0, 0.0)
