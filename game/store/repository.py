"""Reading and writing the records. Functions take a SQLAlchemy ``Session`` and return plain
JSON-able dicts, so nothing above ``game.store`` sees SQLAlchemy."""

from __future__ import annotations

import os
import socket
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import ColumnElement, func, select
from sqlalchemy.orm import Session

from game.levels import Level, recorded_level
from game.profiles import Profile
from game.session import Event
from game.store.models import (
    Child,
    EventRecord,
    LevelRecord,
    PlaySessionRecord,
    ProfileRecord,
    Therapist,
    utc_now,
)
from game.validation import GameError, validate


class NotFound(GameError):
    """No record by that id or code."""


# ---------------------------------------------------------------------------------- processes
def _start_ticks(pid: int) -> str | None:
    """When process ``pid`` started (Linux clock ticks since boot), to tell a live process from
    a later one that reuses its pid."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
            return stat.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def process_token(pid: int | None = None) -> str:
    """``host:pid:start`` of the process recording a session."""
    pid = os.getpid() if pid is None else pid
    return f"{socket.gethostname()}:{pid}:{_start_ticks(pid) or ''}"


def owner_alive(token: str) -> bool | None:
    """Whether the process a token names still runs: None when it ran on another host."""
    try:
        host, pid_text, start = token.rsplit(":", 2)
        pid = int(pid_text)
    except ValueError:
        return False
    if host != socket.gethostname():
        return None
    if start:
        return _start_ticks(pid) == start
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# ---------------------------------------------------------------------------------- people
def find_therapist(db: Session, username: str) -> Therapist | None:
    return db.scalar(select(Therapist).where(Therapist.username == username))


def get_or_create_therapist(db: Session, username: str, display_name: str = "") -> Therapist:
    therapist = find_therapist(db, username)
    if therapist is None:
        therapist = Therapist(username=username, display_name=display_name)
        db.add(therapist)
        db.flush()
    return therapist


def find_child(db: Session, code: str) -> Child:
    child = db.scalar(select(Child).where(Child.code == code))
    if child is None:
        raise NotFound(f"no child with code {code!r}")
    return child


def get_or_create_child(
    db: Session, code: str, nickname: str | None = None, therapist: Therapist | None = None
) -> Child:
    child = db.scalar(select(Child).where(Child.code == code))
    if child is None:
        child = Child(code=code, nickname=nickname or "", therapist=therapist)
        db.add(child)
        db.flush()
    elif nickname and child.nickname != nickname:
        child.nickname = nickname
    return child


def child_json(child: Child) -> dict[str, Any]:
    return {"code": child.code, "nickname": child.nickname, "created_at": _iso(child.created_at)}


def list_children(db: Session) -> list[dict[str, Any]]:
    rows = db.execute(
        select(Child, func.count(PlaySessionRecord.id))
        .outerjoin(PlaySessionRecord)
        .group_by(Child.id)
        .order_by(Child.code)
    )
    return [{**child_json(child), "sessions": count} for child, count in rows]


# ---------------------------------------------------------------------------------- custom profiles and levels
def save_profile(db: Session, profile: Profile, therapist: Therapist | None = None) -> int:
    """Store (or replace) a custom profile under its name."""
    record = db.scalar(
        select(ProfileRecord).where(ProfileRecord.name == profile.name, _owned_by(ProfileRecord, therapist))
    )
    if record is None:
        record = ProfileRecord(
            name=profile.name, therapist_id=therapist.id if therapist else None, settings={}
        )
        db.add(record)
    record.settings = profile.model_dump(mode="json")
    db.flush()
    return record.id


def load_profile(db: Session, name: str, therapist: Therapist | None = None) -> Profile:
    record = db.scalar(
        select(ProfileRecord).where(ProfileRecord.name == name, _owned_by(ProfileRecord, therapist))
    )
    if record is None:
        raise NotFound(f"no stored profile {name!r}")
    try:
        return validate(Profile, record.settings, f"profile {name!r}")
    except GameError as error:  # the first version's cue fields (near_amplitude, ...)
        raise GameError(f"{error} (the profile was kept by an older bindbot in a form this one does not read: save it anew)") from None


def save_level(db: Session, level: Level, therapist: Therapist | None = None) -> int:
    record = db.scalar(
        select(LevelRecord).where(LevelRecord.name == level.name, _owned_by(LevelRecord, therapist))
    )
    if record is None:
        record = LevelRecord(name=level.name, therapist_id=therapist.id if therapist else None, definition={})
        db.add(record)
    record.definition = level.to_json()
    db.flush()
    return record.id


def load_level(db: Session, name: str, therapist: Therapist | None = None, *, for_update: bool = False) -> Level:
    """``for_update``: the row stays locked to this transaction (PostgreSQL; SQLite fails a write
    made on a read another program's write has overtaken)."""
    query = select(LevelRecord).where(LevelRecord.name == name, _owned_by(LevelRecord, therapist))
    record = db.scalar(query.with_for_update() if for_update else query)
    if record is None:
        raise NotFound(f"no stored level {name!r}")
    return recorded_level(record.definition, f"level {record.name!r}")


def _owned_by(
    model: type[ProfileRecord] | type[LevelRecord], therapist: Therapist | None
) -> ColumnElement[bool]:
    return model.therapist_id.is_(None) if therapist is None else model.therapist_id == therapist.id


# ---------------------------------------------------------------------------------- sessions
def create_session(
    db: Session,
    level: Level,
    profile: Profile,
    seed: int,
    *,
    child: Child | None = None,
    therapist: Therapist | None = None,
    source: str = "live",
    comparison: str | None = None,
    plan: tuple[str, int, list[dict[str, Any]]] | None = None,
) -> PlaySessionRecord:
    plan_id, plan_step, plan_steps = plan if plan is not None else (None, None, None)
    record = PlaySessionRecord(
        plan_id=plan_id,
        plan_step=plan_step,
        plan=plan_steps,
        child=child,
        therapist_id=therapist.id if therapist else (child.therapist_id if child else None),
        level_name=level.name,
        level=level.to_json(),
        profile_name=profile.name,
        profile=profile.model_dump(mode="json"),
        seed=seed,
        source=source,
        comparison=comparison,
        owner=process_token(),
    )
    db.add(record)
    db.flush()
    return record


def add_event(db: Session, session_id: int, event: Event) -> None:
    db.add(
        EventRecord(
            session_id=session_id, seq=event.seq, step=event.step, t=event.t, type=event.type, data=event.data
        )
    )


def finish_session(db: Session, session_id: int, summary: dict[str, Any]) -> None:
    record = db.get(PlaySessionRecord, session_id)
    record.state = "abandoned" if summary.get("ended_because") == "abandoned" else "finished"
    record.outcome = summary["outcome"]
    record.stars = summary["stars"]
    record.collisions = summary["collisions"]
    record.steps = summary["steps"]
    record.summary = summary
    record.ended_at = utc_now()


def mark_interrupted(db: Session, alive: Callable[[str], bool | None] = owner_alive) -> list[int]:
    """Sessions left ``running`` by a process that is gone become ``interrupted`` (with an
    "interrupted" event after their last one). Sessions of live processes, and of other hosts,
    are left alone."""
    marked = []
    for record in db.scalars(select(PlaySessionRecord).where(PlaySessionRecord.state == "running")):
        if alive(record.owner) is not False:
            continue
        interrupt(db, record, {"owner": record.owner})
        marked.append(record.id)
    return marked


def interrupt(db: Session, record: PlaySessionRecord, data: dict[str, Any]) -> None:
    """End a running session's record as ``interrupted``: an "interrupted" event after its last
    durable one (so no sequence number is skipped or reused)."""
    last = db.scalars(
        select(EventRecord).where(EventRecord.session_id == record.id).order_by(EventRecord.seq.desc()).limit(1)
    ).first()
    seq, step, t = (last.seq + 1, last.step, last.t) if last else (0, 0, 0.0)
    db.add(EventRecord(session_id=record.id, seq=seq, step=step, t=t, type="interrupted", data=data))
    record.state = "interrupted"
    record.steps = step
    record.ended_at = utc_now()


def _iso(moment: datetime | None) -> str | None:
    if moment is None:
        return None
    # SQLite hands back naive datetimes; they were written in UTC
    return (moment if moment.tzinfo else moment.replace(tzinfo=UTC)).isoformat()


def session_json(record: PlaySessionRecord) -> dict[str, Any]:
    return {
        "id": record.id,
        "child": record.child.code if record.child else None,
        "level": record.level_name,
        "profile": (record.summary or {}).get("profile_at_end") or record.profile_name,
        "seed": record.seed,
        "source": record.source,
        "comparison": record.comparison,
        "state": record.state,
        "outcome": record.outcome,
        "stars": record.stars,
        "collisions": record.collisions,
        "steps": record.steps,
        "started_at": _iso(record.started_at),
        "ended_at": _iso(record.ended_at),
        "plan": None if record.plan_id is None else {"id": record.plan_id, "step": record.plan_step, "of": len(record.plan or [])},
    }


def event_json(record: EventRecord) -> dict[str, Any]:
    return {"seq": record.seq, "t": record.t, "type": record.type, **record.data}


def get_session(db: Session, session_id: int) -> PlaySessionRecord:
    record = db.get(PlaySessionRecord, session_id)
    if record is None:
        raise NotFound(f"no session {session_id}")
    return record


def list_sessions(
    db: Session, child_code: str | None = None, state: str | None = None, limit: int | None = None
) -> list[dict[str, Any]]:
    query = select(PlaySessionRecord).order_by(PlaySessionRecord.id)
    if child_code is not None:
        query = query.where(PlaySessionRecord.child_id == find_child(db, child_code).id)
    if state is not None:
        query = query.where(PlaySessionRecord.state == state)
    if limit is not None:
        query = query.order_by(None).order_by(PlaySessionRecord.id.desc()).limit(limit)
    rows = [session_json(record) for record in db.scalars(query)]
    return sorted(rows, key=lambda row: row["id"])


def show_session(db: Session, session_id: int) -> dict[str, Any]:
    record = get_session(db, session_id)
    return {
        **session_json(record),
        "summary": record.summary,
        "events": [event_json(e) for e in record.events],
    }


def export_session(db: Session, session_id: int) -> dict[str, Any]:
    """Everything kept about a session, with what a replay needs (``replay``)."""
    record = get_session(db, session_id)
    events = [event_json(e) for e in record.events]
    steps = record.steps if record.steps is not None else (record.events[-1].step if record.events else 0)
    return {
        "session": session_json(record),
        "summary": record.summary,
        "events": events,
        "replay": {
            "level": record.level,
            "profile": record.profile,
            "seed": record.seed,
            "timeline": [{"t": e["t"], **e["command"]} for e in events if "command" in e],
            "steps": steps,
        },
    }


# ---------------------------------------------------------------------------------- a child's data
def export_child(db: Session, code: str) -> dict[str, Any]:
    child = find_child(db, code)
    return {
        "child": child_json(child),
        "sessions": [export_session(db, record.id) for record in child.sessions],
    }


def child_sessions(db: Session, code: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The child and their sessions with summaries, oldest first (for progress)."""
    child = find_child(db, code)
    rows = db.scalars(
        select(PlaySessionRecord).where(PlaySessionRecord.child_id == child.id).order_by(PlaySessionRecord.id)
    )
    return child_json(child), [{**session_json(r), "summary": r.summary} for r in rows]


def delete_child(db: Session, code: str) -> dict[str, int]:
    """Delete a child with every session and event of theirs."""
    child = find_child(db, code)
    session_ids = [record.id for record in child.sessions]
    events = (
        db.scalar(select(func.count(EventRecord.id)).where(EventRecord.session_id.in_(session_ids)))
        if session_ids
        else 0
    )
    db.delete(child)  # the ORM cascade and ON DELETE CASCADE both take sessions and events
    db.flush()
    return {"sessions": len(session_ids), "events": int(events or 0)}
