"""Levels: the built-ins and a therapist's own (validated JSON, see game/data/level.schema.json)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, status
from fastapi import Path as FastPath

from app.web.deps import Records
from game.levels import BUILTIN_ORDER, builtin_levels, parse_level, recorded_level, under_current_rules
from game.profiles import NAME_PATTERN  # levels' names follow the same rule
from game.validation import GameError

StoredName = Annotated[str, FastPath(pattern=NAME_PATTERN, description="a built-in's name or one of yours")]
router = APIRouter(prefix="/api/levels", tags=["levels"])


@router.get("")
def list_levels(records: Records) -> dict[str, Any]:
    """The built-ins and the therapist's own; ``needs_edit``: the own levels kept from before the
    current level rules that those rules refuse (name -> what), which no session can start."""
    levels = builtin_levels()
    custom = records.list_levels()
    return {
        "builtin": [levels[name].to_json() for name in BUILTIN_ORDER if name in levels],
        "custom": custom,
        "needs_edit": {name: why for name, why in ((d.get("name"), _refused(d)) for d in custom) if why},
    }


def _refused(definition: dict[str, Any]) -> str | None:
    """What today's rules refuse in a kept level, or None."""
    try:
        under_current_rules(recorded_level(definition), "level")
    except GameError as error:
        return str(error)
    return None


@router.post("", status_code=status.HTTP_201_CREATED)
def save_level(records: Records, level: Annotated[dict[str, Any], Body()]) -> dict[str, Any]:
    # game's own validation gives the one-line, field-naming message (-> 422)
    parsed = parse_level(level, "body")
    if parsed.name in builtin_levels():
        raise GameError(f"body.name: {parsed.name!r} is a built-in level; choose another name")
    records.save_level(parsed)
    return parsed.to_json()


@router.get("/{name}")
def get_level(name: StoredName, records: Records) -> dict[str, Any]:
    levels = builtin_levels()
    if name in levels:
        return levels[name].to_json()
    return records.load_level(name).to_json()
