"""The e-puck robot: its pose and its physical figures.

The numbers are those of the calibrated e-puck models in the Enki and Webots simulators (numbers
only, no code copied):

* body radius 3.7 cm (Enki: 3.7 cm; Webots: body diameter 7.4 cm);
* wheel base (axle length) 5.2 cm (Enki 5.1 cm, Webots 5.2 cm; we take Webots' value, the middle
  of the SPEC's 5.1-5.3 cm range);
* wheel radius 2.05 cm (Webots);
* top wheel speed 12.8 cm/s (Enki; Webots: 6.28 rad/s x 2.05 cm = 12.87 cm/s);
* mass about 0.15 kg (Enki 152 g);
* wheel encoders: 1000 steps per wheel revolution (the e-puck's stepper motors).

Units are SI throughout: metres, seconds, radians, kilograms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Pose", "EPuckParams", "wrap_angle"]


@dataclass(frozen=True, slots=True)
class Pose:
    """Planar pose: position in metres, heading in radians counter-clockwise from world +x.

    Headings produced by the world and the odometry are *continuous* (not wrapped), so that a
    robot that turned twice around reads 4*pi; use :func:`wrap_angle` to bring one to (-pi, pi].
    """

    x: float
    y: float
    heading: float


@dataclass(frozen=True, slots=True)
class EPuckParams:
    """Physical figures of the simulated e-puck (Enki / Webots calibration, see module doc)."""

    body_radius: float = 0.037  # m
    wheel_base: float = 0.052  # m, distance between the wheel contact points
    wheel_radius: float = 0.0205  # m
    max_wheel_speed: float = 0.128  # m/s, each wheel's speed is clipped to +-this
    mass: float = 0.15  # kg
    # Relative standard deviation of each wheel's actual speed, drawn afresh every world step:
    # actual = command * (1 + motor_noise * N(0, 1)).
    motor_noise: float = 0.0
    # Ground friction coefficient of the tyres. The pivot/gear joints that emulate ground
    # friction in the top-down world get max_force = mu*m*g and max torque = mu*m*g*wheel_base/2
    # (the two wheels' friction forces acting at +-wheel_base/2 from the centre).  With mu = 1
    # the robot reaches full speed within one 20 ms step and pushes on walls with ~1.5 N.
    ground_friction: float = 1.0
    # Sideways grip of the wheels (coefficient), added on top of ground_friction against
    # lateral slip, so a robot pushing into an obstacle stays put unless it meets the obstacle
    # at a glancing angle (it slides along a wall met more than ~45-50 degrees off its normal).
    lateral_friction: float = 1.0
    # Coulomb friction between the robot's body and walls/obstacles.  Low, so that a robot that
    # scrapes along a wall slides rather than sticks (the e-puck's plastic ring is smooth).
    contact_friction: float = 0.2
    encoder_steps_per_rev: int = 1000

    @property
    def max_angular_speed(self) -> float:
        """Turning rate (rad/s) when the wheels run at +-max_wheel_speed."""
        return 2.0 * self.max_wheel_speed / self.wheel_base

    @property
    def encoder_resolution(self) -> float:
        """Wheel travel (m) per encoder step."""
        return 2.0 * math.pi * self.wheel_radius / self.encoder_steps_per_rev


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi
