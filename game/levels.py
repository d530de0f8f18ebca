"""Levels: an arena, the robot's start, targets and obstacles, a goal and a time limit.

A level is JSON (schema: ``game/data/level.schema.json``); the built-ins, in
``game/data/levels/``, mirror the paper's figures:

* ``free-play``: an empty arena, the child places everything;
* ``reach-the-star``: one star in plain view;
* ``around-the-block`` (Fig. 8): one block between the start and a star at the upper right;
* ``hidden-treasure`` (Fig. 6): a star hidden behind several blocks; the robot has to search;
* ``three-toys`` (Fig. 3): three toys at different distances and bearings, collected one by one.

Every item lies wholly inside the arena and off the robot's start; a target may not sit inside
an obstacle; counts are bounded. :class:`Layout` applies the same rules to items placed, moved
and removed during play.
"""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from engine.arm.geometry import START_DEG as ARM_START_DEG
from engine.arm.geometry import ArmGeometry, arm_gaps
from engine.arm.reach_field import ReachSpace
from engine.arm.table import MIN_CLEARANCE_M as GRASP_CLEARANCE_M
from engine.arm.table import TABLE_X, TABLE_Y
from engine.params import START_HEADING
from engine.robot import EPuckParams
from engine.scene import Box, Circle, Scene, Start, Target
from game.profiles import Name
from game.validation import GameError, Strict, bounded, declared, text, validate

DATA_DIR = Path(__file__).resolve().parent / "data"
LEVELS_DIR = DATA_DIR / "levels"

MAX_TARGETS = 5
# The level rules' version: 1 before the arm's reach and grasp-room rules (2026-12-16), 2 since.
# A level (and so every session's record) says which it was made and played under, so a record
# replays under its own rules; anything new is made under the current ones.
RULES = 2
ARM_RULES = 2  # the version from which the arm's reach and grasp-room rules hold
MAX_OBSTACLES = 30
ROBOT_RADIUS_M = EPuckParams().body_radius
# Space kept free around the robot when something is placed: a centimetre, so an item never
# starts in contact (a contact at t = 0 would count as a bump the child did not cause).
CLEARANCE_M = 0.01

Coordinate = bounded(-10.0, 10.0, "m")


class TargetItem(Strict):
    kind: Literal["target"]
    x: Coordinate
    y: Coordinate
    radius: bounded(0.01, 0.1, "m") = 0.03


class BoxItem(Strict):
    kind: Literal["box"]
    x: Coordinate
    y: Coordinate
    width: bounded(0.01, 1.0, "m") = 0.06
    height: bounded(0.01, 1.0, "m") = 0.06
    angle_deg: bounded(-360.0, 360.0, "deg") = 0.0


class CircleItem(Strict):
    kind: Literal["circle"]
    x: Coordinate
    y: Coordinate
    radius: bounded(0.01, 0.5, "m") = 0.04


Item = Annotated[Union[TargetItem, BoxItem, CircleItem], Field(discriminator="kind")]
AnyItem = TargetItem | BoxItem | CircleItem


class Arena(Strict):
    xmin: Coordinate
    ymin: Coordinate
    xmax: Coordinate
    ymax: Coordinate

    @model_validator(mode="after")
    def _check_size(self) -> Arena:
        for axis, lo, hi in (("x", self.xmin, self.xmax), ("y", self.ymin, self.ymax)):
            if not 0.3 <= hi - lo <= 5.0:
                raise ValueError(
                    f"{axis}max - {axis}min: the arena must be 0.3..5 m across, got {hi - lo:g} m"
                )
        return self

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (self.xmin, self.ymin, self.xmax, self.ymax)

    def describe(self) -> str:
        return f"x {self.xmin:g}..{self.xmax:g}, y {self.ymin:g}..{self.ymax:g}"


class StartPose(Strict):
    x: Coordinate = 0.0
    y: Coordinate = 0.0
    heading_deg: declared(START_HEADING) = 0.0  # bindbot run's and a sweep's range too


class Level(Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    schema_ref: str | None = Field(
        None, alias="$schema", description="optional, for editors: the schema's path"
    )
    name: Name
    title: text(80) = ""
    description: text(1000, lines=True) = ""
    body: Literal["epuck", "arm"] = Field(
        "epuck",
        description="who plays: the e-puck robot, or the arm at a table (its shoulder at (0, 0), +y forward; targets are toys to grasp, boxes and circles are blocks and cups)",
    )
    arena: Arena
    start: StartPose = StartPose()
    items: Annotated[list[Item], Field(max_length=MAX_TARGETS + MAX_OBSTACLES)] = []
    goal: Literal["any", "all"] = Field("any", description="reach any one target, or collect all of them")
    time_limit_s: bounded(1.0, 600.0, "s") = 60.0
    rules: int = Field(
        RULES, ge=1, le=RULES,
        description="the level rules' version it was made under (1: before the arm's reach and grasp-room rules); a new level takes the current one",
    )
    star_time_s: bounded(0.5, 600.0, "s") | None = Field(
        None, description="reach the goal within this for the 'quick' star; default half the time limit"
    )

    @model_validator(mode="before")
    @classmethod
    def _arm_start(cls, data: Any) -> Any:
        # an arm's start is its posture's palm: a level need not say it
        if isinstance(data, dict) and data.get("body") == "arm" and "start" not in data:
            x, y, heading = arm_start_pose()
            return {**data, "start": {"x": x, "y": y, "heading_deg": heading}}
        return data

    @model_validator(mode="after")
    def _check_layout(self) -> Level:
        if self.body == "arm":
            (tx0, tx1), (ty0, ty1) = TABLE_X, TABLE_Y
            a = self.arena
            if not (tx0 <= a.xmin and a.xmax <= tx1 and ty0 <= a.ymin and a.ymax <= ty1):
                raise ValueError(f"arena: an arm's arena must lie on the table, x {tx0:g}..{tx1:g}, y {ty0:g}..{ty1:g} m")
            x, y, heading = arm_start_pose()
            turned = abs((self.start.heading_deg - heading + 180.0) % 360.0 - 180.0)
            if math.hypot(self.start.x - x, self.start.y - y) > 1e-3 or (self.rules >= ARM_RULES and turned > 0.01):
                raise ValueError(
                    f"start: an arm starts with its palm at ({x:g}, {y:g}), its forearm at {heading:g} degrees (its start posture); leave start out"
                )
            if self.rules >= ARM_RULES:
                geometry = ArmGeometry()
                q1, q2 = (math.radians(v) for v in ARM_START_DEG)
                for part, (px, py) in (("shoulder", (0.0, 0.0)), ("elbow", geometry.elbow(q1)), ("palm", geometry.hand(q1, q2))):
                    if not (a.xmin <= px <= a.xmax and a.ymin <= py <= a.ymax):
                        raise ValueError(
                            f"arena: the arm's {part} at its start ({px:.3g}, {py:.3g}) must lie on it ({a.describe()}): the table is seen with the arm on it"
                        )
        Layout(self)  # raises ValueError naming the item
        if self.star_time_s is not None and self.star_time_s > self.time_limit_s:
            raise ValueError(
                f"star_time_s: must not exceed time_limit_s ({self.time_limit_s:g} s), got {self.star_time_s:g}"
            )
        return self

    @property
    def quick_time_s(self) -> float:
        return self.star_time_s if self.star_time_s is not None else self.time_limit_s / 2

    def to_json(self) -> dict[str, Any]:
        return self.model_dump(mode="json", by_alias=True, exclude={"schema_ref"})


class LayoutError(GameError):
    """An item that may not go where it was asked to. A level's own items checked in order also
    say which one (``index``, into ``level.items``) and the rule's words without that place
    (``reason``); ``crowding`` is the id of the block or cup an arm's toy has no grasping room
    beside (``_check_grasp_room``). ``mended`` reads these, not the message."""

    def __init__(self, message: str, *, index: int | None = None, reason: str | None = None, crowding: int | None = None) -> None:
        super().__init__(message)
        self.index = index
        self.reason = reason if reason is not None else message
        self.crowding = crowding


def _box_corners(item: BoxItem) -> list[tuple[float, float]]:
    c, s = math.cos(math.radians(item.angle_deg)), math.sin(math.radians(item.angle_deg))
    hw, hh = item.width / 2, item.height / 2
    return [
        (item.x + c * dx - s * dy, item.y + s * dx + c * dy)
        for dx, dy in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))
    ]


def distance_to(item: AnyItem, x: float, y: float) -> float:
    """Distance from (x, y) to the item's outline; <= 0 inside it."""
    if isinstance(item, BoxItem):
        a = math.radians(item.angle_deg)
        dx, dy = x - item.x, y - item.y
        # the point in the box's own frame
        lx, ly = dx * math.cos(a) + dy * math.sin(a), -dx * math.sin(a) + dy * math.cos(a)
        ox, oy = abs(lx) - item.width / 2, abs(ly) - item.height / 2
        if ox <= 0 and oy <= 0:
            return max(ox, oy)
        return math.hypot(max(ox, 0.0), max(oy, 0.0))
    return math.hypot(x - item.x, y - item.y) - item.radius


def describe_item(item: AnyItem) -> str:
    if isinstance(item, BoxItem):
        return f"box at ({item.x:g}, {item.y:g}), {item.width:g} x {item.height:g} m"
    return f"{item.kind} at ({item.x:g}, {item.y:g}), radius {item.radius:g} m"


def _inside_arena(item: AnyItem, arena: Arena) -> bool:
    if isinstance(item, BoxItem):
        points = _box_corners(item)
    else:
        r = item.radius
        points = [(item.x - r, item.y - r), (item.x + r, item.y + r)]
    return all(arena.xmin <= px <= arena.xmax and arena.ymin <= py <= arena.ymax for px, py in points)


def arm_start_pose() -> tuple[float, float, float]:
    """The arm's palm at its start posture, and the forearm's direction (degrees)."""
    q1, q2 = (math.radians(v) for v in ARM_START_DEG)
    x, y = ArmGeometry().hand(q1, q2)
    return (round(x, 4), round(y, 4), round(math.degrees(q1 + q2), 2))


def _check_off_the_arm(item: AnyItem, palm: tuple[float, float] | None, rules: int) -> None:
    """An arm level's rules: nothing on the arm (at its start, or where it is now), and a toy
    the palm can be put on (so that the child's toy is one the hand can grasp)."""
    geometry = ArmGeometry()
    postures = [("at its start", tuple(math.radians(v) for v in ARM_START_DEG))]
    if palm is not None:  # the elbow follows the palm: one posture per palm
        postures.append(("where it is now", geometry.inverse(*palm)))
    for when, posture in postures:
        for part, gap in arm_gaps(geometry, posture, lambda x, y: distance_to(item, x, y)):
            if gap < CLEARANCE_M:
                raise LayoutError(f"{describe_item(item)} is on the arm's {part} {when}; keep it {CLEARANCE_M:g} m clear of the arm")
    if item.kind == "target":
        near, far = geometry.distance_range()
        distance, azimuth = math.hypot(item.x, item.y), math.degrees(math.atan2(item.y, item.x))
        first, last = ReachSpace().azimuths_deg()[[0, -1]]  # a toy outside the reach field is never a goal
        where = f"{describe_item(item)} is out of the arm's reach"
        if not near <= distance <= far:
            raise LayoutError(f"{where}: {distance:.2f} m from the shoulder (0, 0); put it {near:.2f}..{far:.2f} m from it")
        if not first <= azimuth <= last:
            raise LayoutError(
                f"{where}: {azimuth:.0f} degrees round the shoulder (0, 0), 90 straight ahead; put it within {first:g}..{last:g} degrees"
            )
        gap = geometry.reach_gap(item.x, item.y) if rules >= ARM_RULES else 0.0
        if gap > 1e-3:
            low, high = geometry.shoulder_deg
            raise LayoutError(
                f"{where}: the shoulder turns {low:g}..{high:g} degrees, so the palm gets no nearer than {gap * 100:.1f} cm; put it more in front of the shoulder"
            )


def _check_grasp_room(item: AnyItem, other: AnyItem, other_id: int) -> None:
    """An arm level's toy and an obstacle (either of them ``item``): the arm grasping the toy
    keeps GRASP_CLEARANCE_M off the obstacle (the experiments' layouts' rule), else the hand
    could never close on it."""
    toy, obstacle = (item, other) if item.kind == "target" else (other, item)
    geometry = ArmGeometry()
    part, gap = min(arm_gaps(geometry, geometry.inverse(toy.x, toy.y), lambda x, y: distance_to(obstacle, x, y)), key=lambda pg: pg[1])
    if gap < GRASP_CLEARANCE_M:
        near = "would touch it" if gap <= 0 else f"would be {gap * 100:.1f} cm from it"
        raise LayoutError(
            f"{describe_item(item)} is too near item {other_id} ({other.kind}): the arm's {part} grasping the toy {near}; "
            f"keep {GRASP_CLEARANCE_M * 100:g} cm between the arm grasping a toy and a block or cup",
            crowding=other_id if item.kind == "target" else None,
        )


class Layout:
    """The items of a level as play changes them, with the level's rules.

    Items are numbered from 1 in the level's order; placed items continue the count (ids are
    never reused, so a script or a replay can name them).
    """

    def __init__(self, level: Level) -> None:
        self.arena = level.arena
        self.start = level.start
        self.body = level.body
        self.rules = level.rules
        self.items: dict[int, AnyItem] = {}
        self.next_id = 1
        start = level.start
        r = ROBOT_RADIUS_M
        if not (
            self.arena.xmin + r < start.x < self.arena.xmax - r
            and self.arena.ymin + r < start.y < self.arena.ymax - r
        ):
            raise LayoutError(
                f"start: the robot at ({start.x:g}, {start.y:g}) must lie wholly inside the arena ({self.arena.describe()})"
            )
        for index, item in enumerate(level.items):
            try:
                self.place(item)
            except LayoutError as error:
                raise LayoutError(f"items[{index}]: {error}", index=index, reason=str(error), crowding=error.crowding) from None

    @property
    def _who(self) -> str:
        return "the hand" if self.body == "arm" else "the robot"

    def counts(self) -> tuple[int, int]:
        targets = sum(1 for item in self.items.values() if item.kind == "target")
        return targets, len(self.items) - targets

    def check(
        self, item: AnyItem, robot_xy: tuple[float, float] | None = None, replacing: int | None = None
    ) -> None:
        """Raise LayoutError if ``item`` may not be where it is (``replacing``: the id it moves)."""
        if not _inside_arena(item, self.arena):
            raise LayoutError(f"{describe_item(item)} reaches outside the arena ({self.arena.describe()})")
        if self.body == "arm":
            _check_off_the_arm(item, robot_xy, self.rules)
        else:
            robots = [("the robot's start", self.start.x, self.start.y)]
            if robot_xy is not None:
                robots.append(("the robot", robot_xy[0], robot_xy[1]))
            for what, rx, ry in robots:
                if distance_to(item, rx, ry) < ROBOT_RADIUS_M + CLEARANCE_M:
                    raise LayoutError(
                        f"{describe_item(item)} is on {what} at ({rx:.3g}, {ry:.3g}); keep it {ROBOT_RADIUS_M + CLEARANCE_M:g} m away"
                    )
        others = [(i, other) for i, other in self.items.items() if i != replacing]
        for i, other in others:  # stacked pieces: one hides the other (walls may still be built edge to edge)
            both_targets = item.kind == "target" and other.kind == "target"
            if both_targets and math.hypot(item.x - other.x, item.y - other.y) < item.radius + other.radius or (
                item.kind != "target" and other.kind != "target"
                and (distance_to(other, item.x, item.y) <= 0 or distance_to(item, other.x, other.y) <= 0)
            ):
                raise LayoutError(f"{describe_item(item)} would stack on item {i} ({other.kind}); put it beside it")
        if item.kind == "target":
            for i, other in others:
                if other.kind != "target" and distance_to(other, item.x, item.y) <= 0:
                    raise LayoutError(
                        f"{describe_item(item)} lies inside item {i} ({other.kind}); {self._who} could never reach it"
                    )
        else:
            for i, other in others:
                if other.kind == "target" and distance_to(item, other.x, other.y) <= 0:
                    raise LayoutError(
                        f"{describe_item(item)} would cover target {i}; {self._who} could never reach it"
                    )
        if self.body == "arm" and self.rules >= ARM_RULES:
            for i, other in others:
                if (item.kind == "target") != (other.kind == "target"):
                    _check_grasp_room(item, other, i)
        targets, obstacles = self.counts()
        if replacing is None:
            if item.kind == "target" and targets >= MAX_TARGETS:
                raise LayoutError(f"at most {MAX_TARGETS} targets fit in a level")
            if item.kind != "target" and obstacles >= MAX_OBSTACLES:
                raise LayoutError(f"at most {MAX_OBSTACLES} obstacles fit in a level")

    def apply(self, action: Any) -> None:
        """Carry out an action's place, move or remove (a Command or TimedCommand; any other
        kind of action leaves the layout as it is). Raises LayoutError like those methods."""
        if action.place is not None:
            self.place(action.place)
        elif action.move is not None:
            self.move(action.move.id, action.move.x, action.move.y, action.move.angle_deg)
        elif action.remove is not None:
            self.remove(action.remove.id)

    def place(self, item: AnyItem, robot_xy: tuple[float, float] | None = None) -> int:
        self.check(item, robot_xy)
        item_id = self.next_id
        self.items[item_id] = item
        self.next_id += 1
        return item_id

    def get(self, item_id: int) -> AnyItem:
        try:
            return self.items[item_id]
        except KeyError:
            known = ", ".join(str(i) for i in self.items) or "none"
            raise LayoutError(f"no item {item_id} (items now: {known})") from None

    def moved(self, item_id: int, x: float, y: float, angle_deg: float | None = None) -> AnyItem:
        """The item as it would be after the move (validated, not yet applied)."""
        update: dict[str, Any] = {"x": x, "y": y}
        item = self.get(item_id)
        if angle_deg is not None:
            if not isinstance(item, BoxItem):
                raise LayoutError(f"item {item_id} is a {item.kind}; only boxes turn (angle_deg)")
            update["angle_deg"] = angle_deg
        return type(item).model_validate({**item.model_dump(), **update})

    def move(
        self,
        item_id: int,
        x: float,
        y: float,
        angle_deg: float | None = None,
        robot_xy: tuple[float, float] | None = None,
    ) -> AnyItem:
        item = self.moved(item_id, x, y, angle_deg)
        self.check(item, robot_xy, replacing=item_id)
        self.items[item_id] = item
        return item

    def remove(self, item_id: int) -> AnyItem:
        item = self.get(item_id)
        del self.items[item_id]
        return item

    def as_level(self, level: Level) -> Level:
        """``level`` with this layout's items, as they are now, in place of its own."""
        return Level.model_validate({**level.to_json(), "items": [item.model_dump(mode="json") for item in self.items.values()]})

    def scene(self, without: frozenset[int] = frozenset()) -> Scene:
        """The engine's description of this layout (for drawing), leaving out the items
        ``without`` names (toys collected in the end)."""
        items = [item for item_id, item in self.items.items() if item_id not in without]
        return Scene(
            bounds=self.arena.bounds,
            start=Start(self.start.x, self.start.y, self.start.heading_deg),
            targets=tuple(Target(i.x, i.y, i.radius) for i in items if isinstance(i, TargetItem)),
            boxes=tuple(
                Box(i.x, i.y, i.width, i.height, i.angle_deg) for i in items if isinstance(i, BoxItem)
            ),
            circles=tuple(Circle(i.x, i.y, i.radius) for i in items if isinstance(i, CircleItem)),
        )


def item_json(item_id: int, item: AnyItem) -> dict[str, Any]:
    return {"id": item_id, **item.model_dump(mode="json")}


# ---------------------------------------------------------------------------------- loading
@cache
def builtin_levels() -> dict[str, Level]:
    """The built-in levels by name (read once from game/data/levels/)."""
    levels = {}
    for path in sorted(LEVELS_DIR.glob("*.json")):
        level = parse_level(json.loads(path.read_text(encoding="utf-8")), root=path.name)
        levels[level.name] = level
    return levels


BUILTIN_ORDER = ("free-play", "reach-the-star", "around-the-block", "hidden-treasure", "three-toys", "grasp-the-toy")


def builtin_level(name: str) -> Level:
    levels = builtin_levels()
    try:
        return levels[name]
    except KeyError:
        raise GameError(f"level: unknown level {name!r} (built-ins: {', '.join(BUILTIN_ORDER)})") from None


def parse_level(data: Any, root: str = "level") -> Level:
    """A built-in level's name or a level as a JSON object, made under the current rules (a
    ``rules`` it gives is replaced: it cannot ask for older ones); errors are one-line GameErrors."""
    if isinstance(data, Level):
        return data
    if isinstance(data, str):
        try:
            return builtin_level(data)
        except GameError as error:
            raise GameError(str(error).replace("level:", f"{root}:", 1)) from None
    if isinstance(data, dict) and "rules" in data:  # a level fetched and sent back: made anew, under today's
        data = {**data, "rules": RULES}
    return validate(Level, data, root)


def recorded_level(data: Any, root: str = "level") -> Level:
    """A level as a record or the store kept it: under the rules it says, and one kept before
    levels said so under the first (so an old record replays as it was played)."""
    if isinstance(data, dict) and "rules" not in data:
        data = {**data, "rules": 1}
    rules = data.get("rules") if isinstance(data, dict) else None
    if isinstance(rules, int) and not isinstance(rules, bool) and rules > RULES:
        raise GameError(f"{root}.rules: the level was made by a newer bindbot (level rules {rules}; this one knows up to {RULES})")
    return validate(Level, data, root)


def under_current_rules(level: Level, root: str = "level") -> Level:
    """``level`` for a new session: the current rules, or a GameError naming what they refuse
    (a level kept from before them; it needs an edit)."""
    if level.rules == RULES:
        return level
    try:
        return validate(Level, {**level.to_json(), "rules": RULES}, root)
    except GameError as error:
        raise GameError(f"{error} (the level was made before the current level rules: edit it)") from None


def _refused_item(data: dict[str, Any]) -> LayoutError | None:
    """The item of the level ``data`` that the rules refuse, as the rule said it (None: what they
    refuse is not one of its items)."""
    try:
        Level.model_validate(data)
    except ValidationError as error:
        for detail in error.errors():
            cause = detail.get("ctx", {}).get("error")
            if isinstance(cause, LayoutError) and cause.index is not None:
                return cause
    return None


def mended(level: Level, root: str = "level") -> tuple[Level, list[str]]:
    """``level`` made under the current rules by leaving out the items they refuse, and what was
    left out (the rules' own words, one per item). Items are checked in the level's order, so a
    piece that crowds an earlier one is the one left out, except that a toy crowded by an earlier
    block or cup keeps its place and the block goes. A GameError when what the rules refuse is
    not an item (the arena, the start) or when the level would lose its last toy."""
    data = {**level.to_json(), "rules": RULES}
    left_out: list[str] = []
    while True:
        try:
            return validate(Level, data, root), left_out
        except GameError as error:
            refused = _refused_item(data)
            items = data["items"]
            index = refused.index if refused is not None else -1
            why = refused.reason if refused is not None else ""
            if refused is not None and refused.crowding is not None:  # the toy stays; the block before it goes
                index = refused.crowding - 1  # ids count the level's items from 1
                why = f"{describe_item(TypeAdapter(AnyItem).validate_python(items[index]))}, left out for the toy after it: {why}"
            rest = items[:index] + items[index + 1 :]
            last_toy = refused is not None and items[index]["kind"] == "target" and not any(item["kind"] == "target" for item in rest)
            if refused is None or last_toy:
                raise GameError(f"{error} (leaving out pieces cannot mend this level: make it anew)") from None
            left_out.append(why)
            data = {**data, "items": rest}
