"""What a play code opens: that one live session, and nothing else; and the declarations of the
settings a therapist sets for the child's page (for a logged-in therapist, like every route but
health, login and the play code's)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from app.web.deps import Live, User
from app.web.engine_worker import child_description
from game.play_settings import declarations
from game.store import NotFound

router = APIRouter(prefix="/api/play", tags=["play"])
settings_router = APIRouter(tags=["play"])


@settings_router.get("/api/play-settings")
def play_settings(user: User) -> list[dict[str, Any]]:
    """The child's page settings: name, label, kind (bool, number, choice), default, range."""
    return declarations()


@router.get("/{code}")
def play_info(code: str, live_sessions: Live, request: Request) -> dict[str, Any]:
    """The level and the field's axis for the child's page (the frames come over the socket):
    only what the page draws, no profile and no therapist's notes; the page's settings, the
    attempt's length, the child's stickers so far and where a plan stands."""
    live = live_sessions.by_code(code)
    if live is None or live.closed:
        raise NotFound("no game with this code")
    stickers = 0
    if live.child is not None and live.owner is not None:
        stickers = request.app.state.store.for_therapist(live.owner).stickers(live.child)
    return {"code": live.code, **child_description(live.described), **live.for_child(), "stickers": stickers}
