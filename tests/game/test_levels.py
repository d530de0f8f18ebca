"""Levels: the built-ins, the published schema, and the rules every item keeps."""

import copy
import json

import pytest

from game import schemas
from game.levels import (
    BUILTIN_ORDER,
    LEVELS_DIR,
    MAX_OBSTACLES,
    MAX_TARGETS,
    Layout,
    LayoutError,
    builtin_levels,
    parse_level,
)
from game.validation import GameError

BLOCK = {
    "name": "my-level",
    "arena": {"xmin": -0.3, "ymin": -0.3, "xmax": 0.9, "ymax": 0.9},
    "start": {"x": 0, "y": 0, "heading_deg": 45},
    "items": [{"kind": "box", "x": 0.37, "y": 0.29}, {"kind": "target", "x": 0.6, "y": 0.6}],
}


def test_builtins_mirror_the_papers_figures():
    levels = builtin_levels()
    assert sorted(levels) == sorted(BUILTIN_ORDER)
    assert len(list(LEVELS_DIR.glob("*.json"))) == len(BUILTIN_ORDER)
    block = levels["around-the-block"]  # Fig. 8: one block between the start and a star up right
    kinds = [item.kind for item in block.items]
    assert kinds.count("box") == 1 and kinds.count("target") == 1
    target = next(i for i in block.items if i.kind == "target")
    assert target.x > block.start.x and target.y > block.start.y
    hidden = levels["hidden-treasure"]  # Fig. 6: several blocks, the star not in view from the start
    assert sum(i.kind == "box" for i in hidden.items) >= 3
    toys = levels["three-toys"]  # Fig. 3: three targets at different distances and bearings
    assert sum(i.kind == "target" for i in toys.items) == 3 and toys.goal == "all"
    assert (toys.start.x, toys.start.y, toys.start.heading_deg) == (0, 0, 0)
    assert levels["free-play"].items == []


def test_hidden_treasure_is_out_of_sight_at_the_start():
    from engine.world import World

    level = builtin_levels()["hidden-treasure"]
    scene = Layout(level).scene()
    world = World(bounds=scene.bounds)
    scene.build(world)
    target = next(i for i in level.items if i.kind == "target")
    assert not world.line_of_sight((level.start.x, level.start.y), (target.x, target.y))


def test_published_schemas_are_up_to_date():
    for name in schemas.SCHEMAS:
        assert schemas.path_of(name).read_text(encoding="utf-8") == schemas.render(name), (
            f"run python -m game.schemas ({name})"
        )
    level_schema = json.loads(schemas.path_of("level").read_text())
    assert level_schema["properties"]["time_limit_s"]["maximum"] == 600
    assert "$schema" in level_schema["properties"]


def test_a_custom_level_round_trips():
    level = parse_level(BLOCK)
    assert parse_level(json.loads(json.dumps(level.to_json()))) == level
    scene = Layout(level).scene()
    assert scene.bounds == (-0.3, -0.3, 0.9, 0.9) and len(scene.boxes) == 1 and len(scene.targets) == 1


def _with(change):
    data = copy.deepcopy(BLOCK)
    change(data)
    return data


@pytest.mark.parametrize(
    "data, message",
    [
        (
            _with(lambda d: d["items"].append({"kind": "box", "x": 0.88, "y": 0.5})),
            "level.items[2]: box at (0.88, 0.5), 0.06 x 0.06 m reaches outside the arena",
        ),
        (
            _with(lambda d: d["items"].append({"kind": "circle", "x": 1.5, "y": 0.5})),
            "level.items[2]: circle at (1.5, 0.5)",
        ),
        (
            _with(lambda d: d["items"].append({"kind": "box", "x": 0.03, "y": 0.03})),
            "level.items[2]: box at (0.03, 0.03), 0.06 x 0.06 m is on the robot's start",
        ),
        (
            _with(lambda d: d["items"].append({"kind": "target", "x": 0.0, "y": 0.0})),
            "is on the robot's start",
        ),
        (
            _with(lambda d: d["items"].append({"kind": "box", "x": 0.6, "y": 0.6})),
            "level.items[2]: box at (0.6, 0.6), 0.06 x 0.06 m would cover target 2",
        ),
        (
            _with(lambda d: d["items"].insert(0, {"kind": "target", "x": 0.37, "y": 0.29})),
            "level.items[1]: box at (0.37, 0.29), 0.06 x 0.06 m would cover target 1",
        ),
        (
            _with(lambda d: d["items"].append({"kind": "donut", "x": 0.5, "y": 0.5})),
            "level.items[2].kind: must be one of 'target', 'box', 'circle' (got 'donut')",
        ),
        (
            _with(lambda d: d["items"][0].update(width=2)),
            "level.items[0].width: must lie in 0.01..1 m (got 2)",
        ),
        (
            _with(
                lambda d: d["items"].extend(
                    {"kind": "target", "x": 0.1 * i - 0.2, "y": 0.7} for i in range(MAX_TARGETS)
                )
            ),
            f"at most {MAX_TARGETS} targets",
        ),
        (
            _with(
                lambda d: d["items"].extend(
                    {
                        "kind": "circle",
                        "x": -0.25 + 0.035 * (i % 30),
                        "y": -0.25 + 0.9 * (i // 30),
                        "radius": 0.01,
                    }
                    for i in range(MAX_OBSTACLES)
                )
            ),
            f"at most {MAX_OBSTACLES} obstacles",
        ),
        (
            _with(lambda d: d.update(arena={"xmin": 0, "ymin": 0, "xmax": 0.1, "ymax": 1})),
            "level.arena.xmax - xmin: the arena must be 0.3..5 m across",
        ),
        (
            _with(lambda d: d.update(start={"x": -0.28, "y": 0})),
            "level.start: the robot at (-0.28, 0) must lie wholly inside the arena",
        ),
        (_with(lambda d: d.update(time_limit_s=0)), "level.time_limit_s: must lie in 1..600 s (got 0)"),
        (
            _with(lambda d: d.update(star_time_s=45, time_limit_s=30)),
            "level.star_time_s: must not exceed time_limit_s (30 s)",
        ),
        (_with(lambda d: d.update(goal="most")), "level.goal"),
        (_with(lambda d: d.update(colour="red")), "level.colour: is not a known field"),
        (_with(lambda d: d.pop("arena")), "level.arena: is required"),
    ],
)
def test_bad_level_is_one_line_naming_the_item(data, message):
    with pytest.raises(GameError) as error:
        parse_level(data)
    assert message in str(error.value)
    assert str(error.value).startswith("level") and "\n" not in str(error.value)


def test_unknown_level_name_lists_the_builtins():
    with pytest.raises(
        GameError, match="unknown level 'castle' .built-ins: free-play, reach-the-star, around-the-block"
    ):
        parse_level("castle")


def test_layout_keeps_ids_and_rules_while_playing():
    layout = Layout(parse_level(BLOCK))
    assert list(layout.items) == [1, 2]
    from game.levels import BoxItem, TargetItem

    new = layout.place(TargetItem(kind="target", x=-0.1, y=0.5))
    assert new == 3
    layout.remove(3)
    assert layout.place(BoxItem(kind="box", x=0.7, y=0.0)) == 4  # ids are never reused
    with pytest.raises(LayoutError, match="is on the robot at"):
        layout.place(BoxItem(kind="box", x=0.5, y=0.5), robot_xy=(0.52, 0.5))
    with pytest.raises(LayoutError, match="no item 3 .items now: 1, 2, 4"):
        layout.move(3, 0.1, 0.1)
    with pytest.raises(LayoutError, match="only boxes turn"):
        layout.move(2, 0.5, 0.6, angle_deg=30)
    moved = layout.move(1, 0.3, 0.5, angle_deg=45)
    assert (moved.x, moved.y, moved.angle_deg) == (0.3, 0.5, 45)
    # a box turned by 45 degrees reaches further: its corners count, not its centre
    with pytest.raises(LayoutError, match="reaches outside"):
        layout.move(1, 0.86, 0.5, angle_deg=45)


def test_pieces_never_stack_but_walls_may_be_built_edge_to_edge():
    from game.levels import BoxItem, Layout, LayoutError, TargetItem

    layout = Layout(builtin_levels()["free-play"])
    layout.place(TargetItem(kind="target", x=0.5, y=0.5))
    with pytest.raises(LayoutError, match="stack on item 1"):
        layout.place(TargetItem(kind="target", x=0.52, y=0.5))
    layout.place(BoxItem(kind="box", x=0.0, y=0.7, width=0.1, height=0.1))
    with pytest.raises(LayoutError, match="stack on item 2"):
        layout.place(BoxItem(kind="box", x=0.0, y=0.7, width=0.08, height=0.08))
    layout.place(BoxItem(kind="box", x=0.1, y=0.7, width=0.1, height=0.1))  # edge to edge: a wall
    assert len(layout.items) == 3


def test_a_description_may_have_lines_but_no_control_characters():
    from game.levels import parse_level
    from game.validation import GameError

    base = builtin_levels()["reach-the-star"].to_json()
    assert parse_level({**base, "name": "mine", "description": "first line\r\nsecond\tline"}, "level").description.startswith("first")
    for bad in ("a\x00b", "a\x85b", "bell\x07"):
        with pytest.raises(GameError, match="level.description: must not contain control characters"):
            parse_level({**base, "name": "mine", "description": bad}, "level")


def _old_arm_level(items: list[dict]):
    """An arm level as a store kept it before the current rules (no ``rules`` key)."""
    from game.levels import builtin_level, recorded_level

    old = {key: value for key, value in builtin_level("grasp-the-toy").to_json().items() if key != "rules"}
    return recorded_level({**old, "name": "old", "items": items})


def test_mending_reads_which_item_the_rules_refuse_from_the_rule_not_from_its_message():
    """``mended`` leaves out the refused item the rule names by place (``LayoutError.index``), and
    for an arm's toy without grasping room the block it names (``crowding``); the message's form,
    its root's name included, does not matter."""
    from game.levels import RULES, Level, mended

    toy = {"kind": "target", "x": -0.05, "y": 0.57, "radius": 0.03}
    cup = {"kind": "circle", "x": 0.3, "y": 0.45, "radius": 0.04}
    block = {"kind": "box", "x": -0.05, "y": 0.51, "width": 0.04, "height": 0.04}
    old = _old_arm_level([block, toy, cup])
    with pytest.raises(LayoutError) as refused:
        Layout(Level.model_construct(**{**dict(old), "rules": RULES}))
    assert (refused.value.index, refused.value.crowding) == (1, 1) and not refused.value.reason.startswith("items[")
    for root in ("level", "levels/my [1].json"):
        level, left_out = mended(old, root)
        assert [item.kind for item in level.items] == ["target", "circle"] and level.rules == RULES
        assert len(left_out) == 1 and left_out[0].startswith("box at (-0.05, 0.51), 0.04 x 0.04 m, left out for the toy after it")
    level, left_out = mended(_old_arm_level([toy, block, cup]))
    assert [item.kind for item in level.items] == ["target", "circle"] and "too near item 1" in left_out[0]
    with pytest.raises(GameError, match="make it anew"):
        mended(_old_arm_level([{"kind": "target", "x": 0.45, "y": 0.1}]))
