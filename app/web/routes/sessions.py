"""Play sessions: start one for a child (a level, a profile, a seed), get its play code, steer
it while it runs (commands, a ghost profile for comparison), end it, and review the history with
each session's summary picture.

The routes that touch a live session are ``async``: they route to its engine worker and await
the answer. The records are read in the thread pool, never on the event loop."""

from __future__ import annotations

from typing import Annotated, Any, Union

from fastapi import APIRouter, Body, Request, Response, status
from fastapi import Path as FastPath
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from app.web import jobs, plans
from app.web.deps import JobsDep, Live, Records, User
from app.web.live import LiveSession, LiveSessions
from game.levels import Level, builtin_levels, parse_level, under_current_rules
from game.play_settings import AttemptS, PlaySettings, SettingsChange, attempt_level
from game.profiles import BUILTIN_PROFILES, Profile, parse_profile
from game.store import NotFound, TherapistStore
from game.validation import GameError

router = APIRouter(prefix="/api/sessions", tags=["sessions"])
# a database id: bounded so a huge number is a 422 naming it, not an overflow in SQLite
SessionId = Annotated[int, FastPath(ge=1, le=2**63 - 1, description="the session's id")]
Ref = Union[Annotated[str, Field(max_length=40)], dict[str, Any]]


class PlanStep(BaseModel):
    model_config = ConfigDict(extra="forbid")
    level: Ref
    profile: Ref = "typical"
    attempt_s: AttemptS | None = None


class StartBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    child: Annotated[str | None, Field(max_length=32, description="the child's code (one of yours)")] = None
    level: Ref = Field("free-play", description="a level's name (built-in or yours) or a level object")
    profile: Ref = Field("typical", description="a profile's name (built-in or yours) or a profile object")
    seed: Annotated[int, Field(ge=0, le=2**31 - 1, strict=True)] = 0
    ghost: Ref | None = Field(None, description="a second profile to run beside it, for comparison")
    attempt_s: AttemptS | None = None
    settings: SettingsChange | None = Field(None, description="the child's page: speech, sound, volume, fan, idle time")
    plan: Annotated[list[PlanStep], Field(min_length=1, max_length=10)] | None = Field(
        None, description="levels to play one after another, each with a profile and an attempt length; "
        "the first is played now (then give no level, profile or attempt_s)",
    )


class GhostBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    profile: Ref | None


def resolve_level(records: TherapistStore, ref: str | dict[str, Any], where: str, attempt_s: float | None = None) -> Level:
    """A level as a live session plays it: with its attempt length (``attempt_level``)."""
    builtin = isinstance(ref, str) and ref in builtin_levels()
    return attempt_level(find_level(records, ref, where), attempt_s, builtin=builtin)


def find_level(records: TherapistStore, ref: str | dict[str, Any], where: str) -> Level:
    """A level by name or as an object, as it is defined."""
    if isinstance(ref, dict):
        return parse_level(ref, where)
    if ref in builtin_levels():
        return builtin_levels()[ref]
    try:
        return under_current_rules(records.load_level(ref), where)
    except NotFound:
        raise GameError(f"{where}: unknown level {ref!r} (built-ins: {', '.join(builtin_levels())}, or one of yours)") from None


def resolve_profile(records: TherapistStore, ref: str | dict[str, Any], where: str) -> Profile:
    if isinstance(ref, dict):
        return parse_profile(ref, where)
    if ref in BUILTIN_PROFILES:
        return BUILTIN_PROFILES[ref]
    try:
        return records.load_profile(ref)
    except NotFound:
        raise GameError(f"{where}: unknown profile {ref!r} (built-ins: {', '.join(BUILTIN_PROFILES)}, or one of yours)") from None


def live_json(request: Request, live: LiveSession) -> dict[str, Any]:
    console = request.app.state.console
    token = console.token_for(live.owner) if console is not None and live.owner else None
    return {**live.info(), "play_url": f"/play/{live.code}", "viser_url": request.app.state.viser_url, "viser_token": token}


def own_live(live_sessions: LiveSessions, user: str, session_id: int) -> LiveSession:
    live = live_sessions.get(session_id)
    if live is None or live.owner != user:
        raise NotFound(f"no live session {session_id}")
    return live


@router.post("", status_code=status.HTTP_201_CREATED)
async def start_session(body: StartBody, user: User, records: Records, live_sessions: Live, request: Request) -> dict[str, Any]:
    """A live session, or the first step of a session plan (``plan``)."""
    given = body.model_fields_set
    if body.plan is not None and given & {"level", "profile", "attempt_s"}:
        raise GameError("plan: a plan gives each step's level, profile and attempt_s; leave them out of the body")

    # everything is validated before anything is made: a bad body creates no record
    def check() -> tuple[Level, Profile, Profile | None, plans.LivePlan | None]:
        plan = None
        if body.plan is not None:
            levels = [resolve_level(records, step.level, f"plan[{i}].level", step.attempt_s) for i, step in enumerate(body.plan)]
            profiles = [resolve_profile(records, step.profile, f"plan[{i}].profile") for i, step in enumerate(body.plan)]
            plan = plans.new_plan(levels, profiles)
            level, profile = plan.level, plan.profile
        else:
            level = resolve_level(records, body.level, "body.level", body.attempt_s)
            profile = resolve_profile(records, body.profile, "body.profile")
        ghost = resolve_profile(records, body.ghost, "body.ghost") if body.ghost is not None else None
        if body.child is not None:
            records.check_child(body.child)
        return level, profile, ghost, plan

    level, profile, ghost, plan = await run_in_threadpool(check)
    settings = PlaySettings().updated(body.settings) if body.settings is not None else PlaySettings()
    live = await plans.start_step(
        live_sessions, records, plan, level, profile, body.seed, owner=user, child=body.child, settings=settings
    )
    if ghost is not None:
        await live_sessions.set_ghost(live, ghost)
    return live_json(request, live)


@router.get("")
def list_sessions(records: Records, live_sessions: Live, request: Request, child: str | None = None) -> list[dict[str, Any]]:
    """Your sessions, newest first; live ones carry their play code."""
    rows = records.list_sessions(child)
    for row in rows:
        live = live_sessions.get(row["id"])
        row["live"] = live_json(request, live) if live is not None and live.owner == records.username else None
    return rows


@router.get("/live")
def list_live(user: User, live_sessions: Live, request: Request) -> list[dict[str, Any]]:
    return [live_json(request, live) for live in live_sessions.all() if live.owner == user]


@router.get("/{session_id}")
def get_session(session_id: SessionId, records: Records, live_sessions: Live, request: Request) -> dict[str, Any]:
    data = records.show_session(session_id)
    live = live_sessions.get(session_id)
    data["live"] = live_json(request, live) if live is not None and live.owner == records.username else None
    return data


@router.get("/{session_id}/export")
def export_session(session_id: SessionId, records: Records) -> dict[str, Any]:
    return records.export_session(session_id)


@router.post("/{session_id}/commands")
async def command(session_id: SessionId, user: User, live_sessions: Live, body: Annotated[dict[str, Any], Body()]) -> dict[str, Any]:
    """One command, as on the WebSocket (``{"go": true}``, ``{"profile": "visual-delayed"}``,
    ``{"tune": {"visual_delay_s": 0.5}}`` ...). A bad one is 422 and changes nothing; one the
    store cannot record is 503 and changes nothing. REST and the sockets share the session's
    budget of commands (429 past it)."""
    live = own_live(live_sessions, user, session_id)
    try:
        events = await live_sessions.budgeted_command(live, body)
    except GameError as error:
        if type(error) is not GameError:
            raise
        raise GameError(f"body.{str(error).removeprefix('command.')}") from None
    return {"events": events}


@router.put("/{session_id}/ghost")
async def set_ghost(session_id: SessionId, body: GhostBody, user: User, records: Records, live_sessions: Live, request: Request) -> dict[str, Any]:
    """Run a ghost robot with another profile on the same layout and seed (null: remove it)."""
    live = own_live(live_sessions, user, session_id)
    profile = None if body.profile is None else await run_in_threadpool(resolve_profile, records, body.profile, "body.profile")
    await live_sessions.set_ghost(live, profile)
    return live_json(request, live)


@router.put("/{session_id}/settings")
async def change_settings(session_id: SessionId, body: SettingsChange, user: User, live_sessions: Live, request: Request) -> dict[str, Any]:
    """Change the child's page settings while it plays (speech, sound, volume, fan, idle time);
    every socket watching gets a "settings" message."""
    live = own_live(live_sessions, user, session_id)
    live_sessions.change_settings(live, body)
    return live_json(request, live)


@router.post("/{session_id}/next")
async def next_step(session_id: SessionId, user: User, records: Records, live_sessions: Live, request: Request) -> dict[str, Any]:
    """Move a session plan on to its next level (once this level's attempt has ended)."""
    live = own_live(live_sessions, user, session_id)
    return live_json(request, await plans.advance(live_sessions, records, live))


@router.post("/{session_id}/end")
async def end_session(session_id: SessionId, user: User, live_sessions: Live) -> dict[str, Any]:
    own_live(live_sessions, user, session_id)
    return {"ended": session_id, "summary": await live_sessions.end(session_id)}


@router.get("/{session_id}/summary.png", response_class=Response)
async def summary_picture(session_id: SessionId, user: User, records: Records, live_sessions: Live, pool: JobsDep) -> Response:
    """The session's path in the arena beside the field's activation over time."""
    await run_in_threadpool(records.check_session, session_id)
    live = live_sessions.get(session_id)
    if live is not None:
        picture = await pool.run(user, jobs.summary_png, await live_sessions.ask(live, "result"))
    else:
        record = await run_in_threadpool(records.export_session, session_id)
        picture = await pool.run(user, jobs.summary_png_of_record, record)
    return Response(picture, media_type="image/png")
