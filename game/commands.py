"""What a player (or a script, or a replay) can tell a play session, as validated JSON.

A command is an object with exactly one key::

    {"place": {"kind": "target", "x": 0.5, "y": 0.2}}     a target, box or circle (level item)
    {"move": {"id": 2, "x": 0.4, "y": 0.3}}               optional "angle_deg" for a box
    {"remove": {"id": 2}}
    {"go": true}    {"stop": true}    {"reset": true}
    {"profile": "visual-delayed"}  or  {"profile": {... a whole profile ...}}
    {"tune": {"visual_delay_s": 0.5}}                     change some of the profile's settings

A script's timeline entry is a command with the simulated time it happens at: ``{"t": 0.5,
"go": true}``.
"""

from __future__ import annotations

from typing import Any

from pydantic import model_validator

from game.levels import Coordinate, Item
from game.profiles import ProfileRef, Tune, resolve_profile
from game.validation import Flag, GameError, Strict, bounded, bounded_int, validate

COMMAND_KEYS = ("place", "move", "remove", "go", "stop", "reset", "profile", "tune")
MAX_TIME_S = 24 * 3600.0

ItemId = bounded_int(1, 1_000_000)


class Move(Strict):
    id: ItemId
    x: Coordinate
    y: Coordinate
    angle_deg: bounded(-360.0, 360.0, "deg") | None = None


class Remove(Strict):
    id: ItemId


class Command(Strict):
    place: Item | None = None
    move: Move | None = None
    remove: Remove | None = None
    go: Flag | None = None
    stop: Flag | None = None
    reset: Flag | None = None
    profile: ProfileRef | None = None
    tune: Tune | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Command:
        given = [key for key in COMMAND_KEYS if getattr(self, key) is not None]
        if len(given) != 1:
            raise ValueError(
                f"needs exactly one of {', '.join(COMMAND_KEYS)}; got {', '.join(given) or 'none'}"
            )
        return self

    @property
    def key(self) -> str:
        return next(key for key in COMMAND_KEYS if getattr(self, key) is not None)

    def to_json(self) -> dict[str, Any]:
        return self.model_dump(mode="json", exclude_none=True, by_alias=True)

    def resolved(self) -> Command:
        """The same command with a profile name replaced by the profile itself, so a recorded
        timeline replays the same even if a built-in changes later."""
        if isinstance(self.profile, str):
            return self.model_copy(update={"profile": resolve_profile(self.profile)})
        return self


class TimedCommand(Command):
    t: bounded(0.0, MAX_TIME_S, "s")

    def command(self) -> Command:
        return Command.model_validate(self.model_dump(exclude={"t"}, exclude_none=True))


def parse_command(data: Any, root: str = "command") -> Command:
    """A command from JSON; a bad one is a one-line GameError naming the field."""
    if isinstance(data, Command):
        return data
    if isinstance(data, dict) and "t" in data:
        raise GameError(f"{root}.t: a live command takes effect now; only a script's timeline has times")
    return validate(Command, data, root)
