"""Compare two profiles on the same layout, side by side: one level (or the layout of one of your
sessions, as it is now or as it ended), one seed, the script "go at t = 0, until reached or the
time limit", played headless under each profile (``game.compare``).

Nothing is recorded: a comparison is a what-if for the therapist, not a child's play, so it adds
no session to the records (``bindbot play --compare`` records its pair only because a script run
from the command line is someone's play; here nobody played).
"""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from app.web import jobs
from app.web.deps import JobsDep, Live, Records, User
from app.web.routes.sessions import Ref, find_level, resolve_profile
from engine.arm.geometry import ArmGeometry
from game.commands import TimedCommand
from game.levels import Layout, Level, item_json, parse_level, recorded_level
from game.profiles import Profile
from game.session import PlayResult, collected_on_the_way
from game.store import TherapistStore
from game.validation import GameError, validate

router = APIRouter(prefix="/api", tags=["compare"])
MAX_POINTS = 400  # a trajectory is decimated to at most this many points (plus its last)


class CompareBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    level: Ref | None = Field(None, description="a level's name (built-in or yours) or a level object; not with session")
    session: Annotated[int | None, Field(ge=1, le=2**63 - 1, strict=True, description="one of your sessions: its current (live) or last layout")] = None
    profile_a: Ref = Field(description="a profile's name (built-in or yours) or a profile object")
    profile_b: Ref = Field(description="the other profile")
    seed: Annotated[int, Field(ge=0, le=2**31 - 1, strict=True)] = 0
    picture: StrictBool = Field(True, description="include the comparison figure as a base64 PNG")


def recorded_layout(records: TherapistStore, session_id: int) -> Level:
    """The level with a finished session's layout as it ended: the recorded place/move/remove,
    in order. Only your own session (anyone else's is 404, like one that does not exist)."""
    spec = records.export_session(session_id)["replay"]
    level = recorded_level(spec["level"], "session.level")
    layout = Layout(level)
    for index, entry in enumerate(spec["timeline"]):
        layout.apply(validate(TimedCommand, entry, f"session.timeline[{index}]"))
    return layout.as_level(level)


async def session_layout(session_id: int, user: str, records: TherapistStore, live_sessions: Any) -> Level:
    """One of your sessions' layout: a live one's as it is now, else as it ended (404 for anyone
    else's session, like one that does not exist)."""
    await run_in_threadpool(records.check_session, session_id)
    live = live_sessions.get(session_id)
    if live is not None and live.owner == user:
        return parse_level(await live_sessions.ask(live, "layout"), "session.layout")
    return await run_in_threadpool(recorded_layout, records, session_id)


def kept_rows(n: int, limit: int = MAX_POINTS) -> list[int]:
    """The rows a decimated trajectory of ``n`` rows keeps: every k-th, and always the last."""
    rows = list(range(0, n, max(1, -(-n // limit))))
    if rows[-1] != n - 1:
        rows.append(n - 1)
    return rows


def decimate(trajectory: np.ndarray, limit: int = MAX_POINTS) -> list[list[float]]:
    """[[t, x, y, heading_deg], ...]: every k-th row, and always the last."""
    out = trajectory[kept_rows(len(trajectory), limit)].astype(float)
    out[:, 3] = np.degrees(out[:, 3])
    return np.round(out, 4).tolist()


def arm_json(joints: np.ndarray, arm: dict[str, Any], limit: int = MAX_POINTS) -> dict[str, Any]:
    """An arm level's side, from its recorded ``joints`` (rad, one row per trajectory row) and its
    geometry ``arm`` (``describe_arm``): the engine's joint angles at the trajectory's kept rows
    ([[shoulder_deg, elbow_deg], ...], one per point) and its posture at the last row, where the
    path ends ({shoulder_deg, elbow_deg, elbow, hand}, as a live frame's ``arm`` has them)."""
    geometry = ArmGeometry(upper_m=arm["upper_m"], forearm_m=arm["forearm_m"])
    q1, q2 = (float(q) for q in joints[-1])
    return {
        "joints_deg": np.round(np.degrees(joints[kept_rows(len(joints), limit)]), 2).tolist(),
        "end": geometry.posture_json(q1, q2),
    }


def result_json(result: PlayResult) -> dict[str, Any]:
    last = len(result.trajectory) - 1
    bumps = []
    for event in result.events:
        if event["type"] == "bump":
            row = min(round(event["t"] / result.dt), last)
            bumps.append([round(float(result.trajectory[row, 1]), 4), round(float(result.trajectory[row, 2]), 4)])
    return {
        "profile": result.profile.model_dump(mode="json"),
        "outcome": result.outcome,
        "reached": result.outcome == "reached",
        "stars": result.score.stars,
        "collisions": result.collisions,
        "time_to_target_s": result.time_to_target_s,
        "path_length_m": round(result.path_length_m(), 4),
        "duration_s": round(result.steps * result.dt, 4),
        "bumps": bumps,
        "collected": collected_on_the_way(result.events),  # toys picked up on the way: not drawn
        "trajectory": decimate(result.trajectory),
        # an arm level: the engine's joints, so the page draws the arm where the path ends
        **({"arm": arm_json(result.joints, result.arm)} if result.joints is not None and result.arm is not None else {}),
    }


@router.post("/compare")
async def compare_profiles(body: CompareBody, user: User, records: Records, live_sessions: Live, pool: JobsDep) -> dict[str, Any]:
    """Play one layout and seed under two profiles (go at t = 0, until reached or the time
    limit) and return both outcomes and paths side by side. Records nothing. Runs in the job
    pool (at most a few at once per therapist)."""
    if body.session is not None and body.level is not None:
        raise GameError("body.level: give a level or a session, not both")

    def resolve() -> tuple[Profile, Profile, Level | None]:
        a = resolve_profile(records, body.profile_a, "body.profile_a")
        b = resolve_profile(records, body.profile_b, "body.profile_b")
        if body.session is not None:
            return a, b, None
        if body.level is None:
            raise GameError("body.level: give a level (a name or a level object) or a session")
        return a, b, find_level(records, body.level, "body.level")

    profile_a, profile_b, level = await run_in_threadpool(resolve)
    if level is None:
        level = await session_layout(body.session, user, records, live_sessions)
    played = await pool.run(user, jobs.comparison, level.to_json(), profile_a.model_dump(mode="json"), profile_b.model_dump(mode="json"), body.seed, body.picture)
    return {
        "level": level.to_json(),
        "layout": "session" if body.session is not None else "level",
        "session": body.session,
        "seed": body.seed,
        "items": [item_json(i + 1, item) for i, item in enumerate(level.items)],
        **played,
    }
