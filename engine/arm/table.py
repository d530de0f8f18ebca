"""What lies on the table: the object to grasp (a cup or a toy) and obstacles (blocks), in the
table frame of engine/arm/geometry.py. A layout is data: it can come from JSON and is checked."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from engine.arm.geometry import START_DEG, ArmGeometry, arm_gaps

# the table top the arm works on, in metres (the shoulder at the origin)
TABLE_X = (-0.6, 0.6)
TABLE_Y = (-0.1, 0.7)


MIN_CLEARANCE_M = 0.02  # between a block and the arm at its start and at its grasp posture


def arm_clearance(geometry: ArmGeometry, posture: tuple[float, float], block: Thing) -> float:
    """The gap (m) between a square block and the arm in a posture (negative: they overlap)."""
    half = 0.5 * block.size

    def to_block(x: float, y: float) -> float:
        return math.hypot(max(abs(x - block.x) - half, 0.0), max(abs(y - block.y) - half, 0.0))

    return min(gap for _, gap in arm_gaps(geometry, posture, to_block))


@dataclass(frozen=True)
class Thing:
    kind: str  # "cup" (to grasp) or "block" (an obstacle)
    x: float
    y: float
    size: float  # a cup's diameter, a block's side (m)

    def __post_init__(self) -> None:
        if self.kind not in ("cup", "block"):
            raise ValueError(f"kind: must be cup or block, got {self.kind!r}")
        for name, value in (("x", self.x), ("y", self.y), ("size", self.size)):
            if not math.isfinite(value):
                raise ValueError(f"{self.kind}.{name}: must be a finite number, got {value!r}")
        if not 0.02 <= self.size <= 0.2:
            raise ValueError(f"{self.kind}.size: must lie in 0.02..0.2 m, got {self.size}")
        if not (TABLE_X[0] <= self.x <= TABLE_X[1] and TABLE_Y[0] <= self.y <= TABLE_Y[1]):
            raise ValueError(f"{self.kind}: ({self.x}, {self.y}) is off the table {TABLE_X} x {TABLE_Y} m")


@dataclass(frozen=True)
class TableLayout:
    """The cup to grasp, the blocks, and the arm's starting joint angles (degrees)."""

    cup: Thing
    blocks: tuple[Thing, ...] = ()
    start_deg: tuple[float, float] = START_DEG
    name: str = "table"
    geometry: ArmGeometry = field(default_factory=ArmGeometry)

    def __post_init__(self) -> None:
        if self.cup.kind != "cup":
            raise ValueError("cup: must be a cup")
        near, far = self.geometry.distance_range()
        r = math.hypot(self.cup.x, self.cup.y)
        if not near <= r <= far:
            raise ValueError(f"cup: at {r:.2f} m from the shoulder, out of the arm's reach ({near:.2f}..{far:.2f} m)")
        gap = self.geometry.reach_gap(self.cup.x, self.cup.y)
        if gap > 1e-3:  # in front of the shoulder to its right: past the shoulder's range
            low, high = self.geometry.shoulder_deg
            raise ValueError(f"cup: out of the arm's reach: the shoulder turns {low:g}..{high:g} degrees, so the palm gets no nearer than {gap * 100:.1f} cm")
        grasp = self.geometry.inverse(self.cup.x, self.cup.y)
        start = tuple(math.radians(v) for v in self.start_deg)
        for i, block in enumerate(self.blocks):
            if block.kind != "block":
                raise ValueError("blocks: every one must be a block")
            if math.hypot(block.x - self.cup.x, block.y - self.cup.y) < 0.5 * (block.size + self.cup.size):
                raise ValueError("blocks: a block may not cover the cup")
            # a task the arm can do: the block clear of the arm where it starts and where it grasps
            for when, posture in (("start", start), ("grasp", grasp)):
                gap = arm_clearance(self.geometry, posture, block)
                if gap < MIN_CLEARANCE_M:
                    raise ValueError(f"blocks[{i}]: {gap * 100:.1f} cm from the arm at its {when} posture; it must leave {MIN_CLEARANCE_M * 100:g} cm")
        (l1, h1), (l2, h2) = self.geometry.shoulder_deg, self.geometry.elbow_deg
        q1, q2 = self.start_deg
        if not (l1 <= q1 <= h1 and l2 <= q2 <= h2):
            raise ValueError(f"start_deg: ({q1}, {q2}) outside the joint limits")

    def to_json(self) -> dict[str, Any]:
        def thing(t: Thing) -> dict[str, float]:
            return {"x": t.x, "y": t.y, "size": t.size}

        return {"name": self.name, "cup": thing(self.cup), "blocks": [thing(b) for b in self.blocks], "start_deg": list(self.start_deg)}

    @classmethod
    def from_json(cls, data: Any) -> TableLayout:
        """A layout from JSON; a ValueError naming what is wrong."""
        if not isinstance(data, dict):
            raise ValueError("layout: must be an object")
        unknown = set(data) - {"name", "cup", "blocks", "start_deg"}
        if unknown:
            raise ValueError(f"layout: {sorted(unknown)[0]} is not a known field")

        def thing(kind: str, item: Any, where: str) -> Thing:
            if not isinstance(item, dict) or set(item) - {"x", "y", "size"} or not {"x", "y"} <= set(item):
                raise ValueError(f"{where}: must be an object with x, y and an optional size")
            values = [item["x"], item["y"], item.get("size", 0.08 if kind == "cup" else 0.06)]
            if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
                raise ValueError(f"{where}: x, y and size must be numbers")
            return Thing(kind, *map(float, values))

        if "cup" not in data:
            raise ValueError("layout: cup is required")
        blocks = data.get("blocks", [])
        if not isinstance(blocks, list) or len(blocks) > 8:
            raise ValueError("blocks: must be a list of at most 8")
        start = data.get("start_deg", list(START_DEG))
        if not (isinstance(start, list) and len(start) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in start)):
            raise ValueError("start_deg: must be two numbers (shoulder, elbow)")
        return cls(
            cup=thing("cup", data["cup"], "cup"),
            blocks=tuple(thing("block", b, f"blocks[{i}]") for i, b in enumerate(blocks)),
            start_deg=(float(start[0]), float(start[1])),
            name=str(data.get("name", "table"))[:64],
        )


# The two layouts of the paper's prediction (reach-delays). The start posture puts the palm near
# the body at (0.08, 0.18) m; the cup is distal, 0.57 m from the shoulder, to its front right, so
# that the arm grasping it leaves room for a block on the palm's way there; the proximal block
# sits across that way, 0.32 m from the shoulder, 2 cm left of the palm's straight line, clear of
# the arm by 4 cm at the start and 7 cm at the grasp. The layout's history (docs/model.md section
# 13): a first one had the forearm overlap its block at the grasp posture (the clearance check
# above now refuses that); a second had the block dead on the palm's straight line, where the
# palm's nearest free side is the one the forearm cannot follow, so the arm with no delay
# swept its forearm into the block; this one was chosen with no delay on calibration seeds only.
DISTAL = TableLayout(cup=Thing("cup", 0.25, 0.51, 0.08), name="distal")
DISTAL_PAST_PROXIMAL_OBSTACLE = TableLayout(
    cup=Thing("cup", 0.25, 0.51, 0.08), blocks=(Thing("block", 0.12, 0.29, 0.06),), name="distal_past_proximal_obstacle"
)
LAYOUTS = {layout.name: layout for layout in (DISTAL, DISTAL_PAST_PROXIMAL_OBSTACLE)}
