"""The arm in the shape the game's play session steps (``engine.simulation.Simulation``'s): a
table filled item by item, ``advance()`` one step, the engine's events (bumps, the field's first
output), ``target_reached()``, the pose to draw and the field's view.

The palm stands in for the e-puck: its position is the pose, the forearm's direction its
heading, its path the trail. The field's view for the pages is two profiles of the 2-D field
(its maximum over distance, per azimuth, and over azimuth, per distance), one per joint's sense
of the reach: the shoulder swings the azimuth, the elbow sets the distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from engine.arm.agent import ArmAgent
from engine.arm.body import ArmBody, ArmObservation
from engine.arm.config import ArmConfig
from engine.arm.geometry import FOREARM_RADIUS_M, HAND_RADIUS_M, START_DEG, UPPER_RADIUS_M
from engine.arm.table import MIN_CLEARANCE_M as GRASP_CLEARANCE_M
from engine.robot import Pose



@dataclass(frozen=True)
class AzimuthAxis:
    angles_deg: np.ndarray


@dataclass(frozen=True)
class ArmFieldView:
    u: np.ndarray  # the field's maximum over distance, per azimuth
    visual: np.ndarray
    proprio: np.ndarray
    decision_deg: float | None  # the goal's azimuth


class ArmSimulation:
    def __init__(self, config: ArmConfig, duration_s: float) -> None:
        self.config = replace(config, body=replace(config.body, duration_s=duration_s))
        self.body = ArmBody(None, self.config.senses, self.config.body, start_deg=START_DEG)
        self.agent = ArmAgent(self.config)
        self.space = AzimuthAxis(self.config.space.azimuths_deg())
        self.events: list[dict[str, Any]] = []

    def reset(self, seed: int | None = None) -> None:
        self._observation: ArmObservation
        self._observation, _ = self.body.reset(seed=seed)
        self.agent.reset()
        self.events = []
        self._bumps_seen = 0
        self._responded = False

    # ------------------------------------------------------------------ the table
    def add_target(self, x: float, y: float, radius: float) -> int:
        return self.body.add_target(x, y, radius)

    def add_box(self, x: float, y: float, width: float, height: float, angle_deg: float = 0.0) -> int:
        return self.body.add_block(x, y, width, height, angle_deg)

    def add_circle(self, x: float, y: float, radius: float) -> int:
        return self.body.add_circle(x, y, radius)

    def move_item(self, key: int, x: float, y: float, angle_deg: float | None = None) -> None:
        self.body.move(key, x, y, angle_deg)

    def remove_item(self, key: int) -> None:
        self.body.remove(key)

    # ------------------------------------------------------------------ stepping
    def advance(self) -> tuple[ArmObservation, float, bool]:
        """One step; returns (observation, reward, truncated)."""
        rates = self.agent.act(self._observation)
        self._observation, reward, _, truncated, _ = self.body.step(rates)
        for (t, key), (x, y) in zip(self.body.bumps[self._bumps_seen :], self.body.bump_points[self._bumps_seen :]):
            self.events.append({"type": "bump", "t": t, "item": key, "x": x, "y": y})  # where the arm touched
        self._bumps_seen = len(self.body.bumps)
        if not self._responded and self.agent.goal is not None:
            self._responded = True
            self.events.append({"type": "output", "t": self.body.t, "response_time_s": self.body.t})
        return self._observation, reward, truncated

    def target_reached(self) -> int | None:
        """The target grasped on this step, once (the next one can be grasped after it)."""
        if not self.body.grasped:
            return None
        key = self.body.grasped_id
        self.body.grasped, self.body.grasped_id = False, None
        return key

    # ------------------------------------------------------------------ live changes
    def set_delays(self, visual_s: float | None = None, proprio_s: float | None = None) -> None:
        """Change a sense's delay while running (the lines keep their history)."""
        if visual_s is not None:
            self.agent.visual.delay_s = visual_s
        if proprio_s is not None:
            self.agent.proprio.delay_s = proprio_s

    def set_window(self, window_s: float) -> None:
        self.agent.set_window(window_s)

    # ------------------------------------------------------------------ views
    @property
    def joints(self) -> tuple[float, float]:
        """The joint angles now (rad): the shoulder's, and the elbow's flexion from the upper arm."""
        return self.body.joints()

    @property
    def robot_pose(self) -> Pose:
        q1, q2 = self.body.joints()
        x, y = self.body.hand()
        return Pose(x, y, q1 + q2)

    @property
    def decision_deg(self) -> float | None:
        goal = self.agent.goal
        return None if goal is None else math.degrees(math.atan2(goal[1], goal[0]))

    def field_activation(self) -> np.ndarray:
        return self.agent.field.u.max(axis=1)

    def view(self) -> ArmFieldView:
        return ArmFieldView(
            u=self.agent.field.u.max(axis=1),
            visual=self.agent.visual_input.max(axis=1),
            proprio=np.zeros(self.config.space.azimuth_cells),  # proprioception steers the palm, not this field
            decision_deg=self.decision_deg,
        )

    def arm_view(self) -> dict[str, Any]:
        """The arm and its fields for one frame: joints, elbow, palm, goal, the reach field per
        joint and the palm's steering field (its axis is in ``describe_arm``)."""
        u = self.agent.field.u
        goal = self.agent.goal
        steering = self.agent.steering
        direction = steering.decision_deg
        return {
            **self.body.geometry.posture_json(*self.body.joints()),
            "goal": None if goal is None else [round(goal[0], 4), round(goal[1], 4)],
            "field_by_azimuth": np.round(u.max(axis=1), 2).tolist(),
            "field_by_distance": np.round(u.max(axis=0), 2).tolist(),
            "steering": {
                "u": np.round(steering.field.u, 2).tolist(),
                "input": np.round(steering.input, 2).tolist(),
                "decision_deg": None if direction is None else round(float(direction), 2),
            },
        }

    def describe_arm(self) -> dict[str, Any]:
        g, space = self.body.geometry, self.config.space
        return {
            "upper_m": g.upper_m,
            "forearm_m": g.forearm_m,
            # the parts' radii, as the engine's shapes have them: the pages draw and keep clear of these
            "upper_radius_m": UPPER_RADIUS_M,
            "forearm_radius_m": FOREARM_RADIUS_M,
            "palm_radius_m": HAND_RADIUS_M,
            "shoulder": [0.0, 0.0],
            # the joints' ranges and the room a grasp needs: the child's page keeps the level's rules with them
            "shoulder_deg": list(g.shoulder_deg),
            "elbow_deg": list(g.elbow_deg),
            "grasp_clearance_m": GRASP_CLEARANCE_M,
            "azimuths_deg": [float(a) for a in space.azimuths_deg()],
            "distances_m": [round(float(d), 4) for d in space.distances_m()],
            # the steering field's axis (the palm's directions on the table), sent once: frames carry only its values
            "steering_angles_deg": [float(a) for a in self.agent.steering.space.angles_deg],
        }
