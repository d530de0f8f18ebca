"""Session plans: levels played one after another under one play code, each with its profile
and attempt length. A plan's step is an ordinary live session with its own record (which keeps
the plan's id, the step and the whole plan); moving on ends the step's session ("next") and
starts the next step's under the same code, and every socket watching is told where to go."""

from __future__ import annotations

import uuid

from fastapi.concurrency import run_in_threadpool

from app.web.live import LivePlan, LiveSession, LiveSessions, Refused
from game.levels import Level
from game.play_settings import PlaySettings
from game.profiles import Profile
from game.store import TherapistStore


def new_plan(levels: list[Level], profiles: list[Profile]) -> LivePlan:
    return LivePlan(str(uuid.uuid4()), levels, profiles)


async def start_step(
    live_sessions: LiveSessions,
    records: TherapistStore,
    plan: LivePlan | None,
    level: Level,
    profile: Profile,
    seed: int,
    *,
    owner: str,
    child: str | None,
    settings: PlaySettings,
    code: str | None = None,
    replacing: int | None = None,
) -> LiveSession:
    """Record and start one session (a plan's current step, or a lone session); ``replacing``:
    the step it follows, which ends once it runs (so it takes no place of its own)."""
    live_sessions.check_room(owner, replacing)  # refused before anything is recorded
    live_sessions.check_store()
    plan_record = None if plan is None else (plan.id, plan.step, plan.steps)
    recorder = await run_in_threadpool(records.start_session, level, profile, seed, child=child, plan=plan_record)
    try:
        return await live_sessions.start(
            level, profile, seed, session_id=recorder.session_id, owner=owner, child=child,
            settings=settings, plan=plan, code=code, replacing=replacing,
        )
    except Exception:
        # refused after all (another request took the last place, no worker): the record is
        # ended as interrupted rather than left "running"
        await run_in_threadpool(records.store.interrupt_sessions, [recorder.session_id], "the live session could not be started")
        raise


async def advance(live_sessions: LiveSessions, records: TherapistStore, live: LiveSession) -> LiveSession:
    """Move a plan on: allowed once the step's attempt has ended and a next step exists. The next
    step starts under the same play code; then this one ends as "next"."""
    plan = live.plan
    if live.moving_on or live.closed:  # two presses of ▶▶ at once (two tabs, the child and the therapist): one moves on
        raise Refused("next: the plan is already moving on to its next level")
    if plan is None:
        raise Refused("next: this session is not part of a plan")
    if not plan.has_next:
        raise Refused("next: this is the plan's last level")
    live.moving_on = True  # set before the first await: the loop runs one coroutine at a time
    following = plan.following()
    try:
        # the worker's word on the state (the registry's copy follows the frames, a tick behind)
        state = (await live_sessions.ask(live, "snapshot"))["state"]
        if state not in ("reached", "timeout"):
            raise Refused("next: finish this level first (reach the star or let the time run out)")
        nxt = await start_step(
            live_sessions, records, following, following.level, following.profile,
            int(live.described.get("seed", 0)), owner=live.owner or "", child=live.child,
            settings=live.settings, code=live.code, replacing=live.id,
        )
    except Exception:
        live.moving_on = False  # not moved on (a limit, the store away): it may be tried again
        raise
    message = {"type": "next", **following.brief(), "level": following.level.name}
    live.tell({**message, "session": nxt.id}, {**message, "session": None})
    await live_sessions.end(live.id, why="next")
    return nxt
