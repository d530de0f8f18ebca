"""Levels: the built-ins and a therapist's own (validated JSON, see game/data/level.schema.json)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, status
from fastapi import Path as FastPath
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from app.web.deps import Live, Records, User
from app.web.routes.compare import session_layout
from game.levels import BUILTIN_ORDER, Level, builtin_levels, mended, parse_level, recorded_level, under_current_rules
from game.profiles import NAME_PATTERN, Name  # levels' names follow the same rule
from game.validation import GameError, refuse_overrides, text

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
    refuse_overrides(level, "body")  # new text; a level kept before the rule reads as kept
    return _keep(records, parse_level(level, "body"))


def _keep(records: Records, level: Level) -> dict[str, Any]:
    if level.name in builtin_levels():
        raise GameError(f"body.name: {level.name!r} is a built-in level; choose another name")
    records.save_level(level)
    return level.to_json()


class KeepBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    session: Annotated[int, Field(ge=1, le=2**63 - 1, strict=True, description="one of your sessions")]
    name: Name
    title: text(80) = ""


@router.post("/keep", status_code=status.HTTP_201_CREATED)
async def keep_layout(body: KeepBody, user: User, records: Records, live_sessions: Live) -> dict[str, Any]:
    """One of your sessions' layout (a live one's as it is now, else as it ended) kept as one of
    your levels, under ``name`` (replacing a level of yours of that name) and the current rules."""
    refuse_overrides(body.title, "body.title")
    layout = await session_layout(body.session, user, records, live_sessions)
    level = parse_level({**layout.to_json(), "name": body.name, "title": body.title}, "body")
    return await run_in_threadpool(_keep, records, level)


@router.post("/{name}/mend")
def mend_level(name: StoredName, records: Records) -> dict[str, Any]:
    """One of your levels kept from before the current level rules, made under them by leaving
    out the pieces they refuse, and kept under its name; ``left_out``: what was left out and why."""
    if name in builtin_levels():
        raise GameError(f"path.name: {name!r} is a built-in level: it follows the current rules already")
    level, left_out = records.change_level(name, lambda kept: mended(kept, "level"))
    return {"level": level.to_json(), "left_out": left_out}


@router.get("/{name}")
def get_level(name: StoredName, records: Records) -> dict[str, Any]:
    levels = builtin_levels()
    if name in levels:
        return levels[name].to_json()
    return records.load_level(name).to_json()
