"""What is in the arena: its bounds, the robot's start, targets and obstacles (metres, degrees)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from engine.robot import EPuckParams
from engine.world import World


@dataclass(frozen=True)
class Start:
    x: float = 0.0
    y: float = 0.0
    heading_deg: float = 0.0

    @property
    def heading(self) -> float:
        return math.radians(self.heading_deg)


@dataclass(frozen=True)
class Box:
    x: float
    y: float
    width: float
    height: float
    angle_deg: float = 0.0


@dataclass(frozen=True)
class Circle:
    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class Target:
    x: float
    y: float
    radius: float = 0.03


@dataclass(frozen=True)
class Scene:
    bounds: tuple[float, float, float, float] = (-0.3, -0.5, 1.2, 1.0)
    start: Start = Start()
    targets: tuple[Target, ...] = ()
    boxes: tuple[Box, ...] = ()
    circles: tuple[Circle, ...] = ()

    def __post_init__(self) -> None:
        xmin, ymin, xmax, ymax = self.bounds
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"bounds: need xmin < xmax and ymin < ymax, got {self.bounds}")
        points = [("start", self.start.x, self.start.y)]
        points += [(f"targets[{i}]", t.x, t.y) for i, t in enumerate(self.targets)]
        points += [(f"boxes[{i}]", b.x, b.y) for i, b in enumerate(self.boxes)]
        points += [(f"circles[{i}]", c.x, c.y) for i, c in enumerate(self.circles)]
        for name, x, y in points:
            if not (xmin < x < xmax and ymin < y < ymax):
                raise ValueError(f"{name}: ({x}, {y}) lies outside the arena {self.bounds}")
        for i, b in enumerate(self.boxes):
            if not (b.width > 0 and b.height > 0):
                raise ValueError(f"boxes[{i}]: width and height must be > 0")
        for i, c in enumerate(self.circles):
            if not c.radius > 0:
                raise ValueError(f"circles[{i}]: radius must be > 0")

    def build(self, world: World) -> None:
        for box in self.boxes:
            world.add_box(box.x, box.y, box.width, box.height, math.radians(box.angle_deg))
        for circle in self.circles:
            world.add_circle(circle.x, circle.y, circle.radius)
        for target in self.targets:
            world.add_target(target.x, target.y, target.radius)


ARENA_MARGIN_M = 0.3  # free floor around the start, target and obstacles of a scene built around them
ROBOT_RADIUS_M = EPuckParams().body_radius  # a scene built around a start keeps it clear of obstacles
SCENE_REACH_M = 5.0  # the game's largest arena is 5 m across
MAX_SCENE_OBSTACLES = 30  # as a game level


def scene_around(start: Start, target: Target, boxes: tuple[Box, ...] = ()) -> Scene:
    """A scene whose arena is the bounding box of the start, the target and the obstacles plus
    ``ARENA_MARGIN_M``; ValueError (naming the obstacle) if the robot would start inside an
    obstacle or the target sit in one. What ``bindbot run`` and a sweep's ``scene`` build.

    The game's level rules, for a scene no level file describes: everything within
    ``SCENE_REACH_M`` of the origin, the target off the robot's start, at most
    ``MAX_SCENE_OBSTACLES`` obstacles."""
    for name, x, y in (("start", start.x, start.y), ("target", target.x, target.y), *((f"obstacle #{i + 1}", b.x, b.y) for i, b in enumerate(boxes))):
        if not math.hypot(x, y) <= SCENE_REACH_M:  # (a NaN fails too)
            raise ValueError(f"{name}: ({x:g}, {y:g}) is more than {SCENE_REACH_M:g} m from the origin")
    if math.hypot(target.x - start.x, target.y - start.y) <= ROBOT_RADIUS_M + target.radius:
        raise ValueError(f"target: ({target.x:g}, {target.y:g}) is on the robot's start ({start.x:g}, {start.y:g})")
    if len(boxes) > MAX_SCENE_OBSTACLES:
        raise ValueError(f"obstacle: at most {MAX_SCENE_OBSTACLES}, got {len(boxes)}")
    xs = [start.x, target.x, *(b.x - b.width / 2 for b in boxes), *(b.x + b.width / 2 for b in boxes)]
    ys = [start.y, target.y, *(b.y - b.height / 2 for b in boxes), *(b.y + b.height / 2 for b in boxes)]
    bounds = (min(xs) - ARENA_MARGIN_M, min(ys) - ARENA_MARGIN_M, max(xs) + ARENA_MARGIN_M, max(ys) + ARENA_MARGIN_M)
    for i, box in enumerate(boxes):
        for name, x, y, clearance in (("start", start.x, start.y, ROBOT_RADIUS_M), ("target", target.x, target.y, 0.0)):
            dx = max(abs(x - box.x) - box.width / 2, 0.0)
            dy = max(abs(y - box.y) - box.height / 2, 0.0)
            if math.hypot(dx, dy) <= clearance:
                raise ValueError(f"obstacle #{i + 1}: overlaps the {name} position ({x}, {y})")
    return Scene(bounds=bounds, start=start, targets=(target,), boxes=boxes)
