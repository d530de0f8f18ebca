"""The records, as SQLAlchemy 2 models: therapists, children, profiles, levels, play sessions
and their events.

Children are pseudonymous: a code chosen by the therapist and a nickname, nothing that names
the child. Deleting a child deletes their sessions and events (a family may ask for that).
The schema itself is made by the Alembic migrations in ``migrations/``; these classes and those
migrations are kept equal by a test.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, BigInteger, DateTime, Float, ForeignKey, Index, Integer, String, UniqueConstraint
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utc_now() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}


class Therapist(Base):
    __tablename__ = "therapists"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    display_name: Mapped[str] = mapped_column(String(120), default="")
    # set by the web front end's login (issue 5); None: cannot log in
    password_hash: Mapped[str | None] = mapped_column(String(255), default=None)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)

    children: Mapped[list[Child]] = relationship(back_populates="therapist")


class Child(Base):
    __tablename__ = "children"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    code: Mapped[str] = mapped_column(String(32), unique=True)
    nickname: Mapped[str] = mapped_column(String(40), default="")
    therapist_id: Mapped[int | None] = mapped_column(
        ForeignKey("therapists.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)

    therapist: Mapped[Therapist | None] = relationship(back_populates="children")
    sessions: Mapped[list[PlaySessionRecord]] = relationship(
        back_populates="child", cascade="all, delete-orphan", passive_deletes=True
    )


class ProfileRecord(Base):
    """A therapist's custom profile (the built-ins live in code)."""

    __tablename__ = "profiles"
    __table_args__ = (UniqueConstraint("therapist_id", "name", name="uq_profiles_therapist_name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(40))
    therapist_id: Mapped[int | None] = mapped_column(
        ForeignKey("therapists.id", ondelete="CASCADE"), default=None
    )
    settings: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)


class LevelRecord(Base):
    """A therapist's custom level (the built-ins live in code)."""

    __tablename__ = "levels"
    __table_args__ = (UniqueConstraint("therapist_id", "name", name="uq_levels_therapist_name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(40))
    therapist_id: Mapped[int | None] = mapped_column(
        ForeignKey("therapists.id", ondelete="CASCADE"), default=None
    )
    definition: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)


class PlaySessionRecord(Base):
    """One play session. ``level`` and ``profile`` hold the full definitions as played, so the
    session replays exactly even if a level or profile is edited later."""

    __tablename__ = "sessions"
    __table_args__ = (
        Index("ix_sessions_state", "state"),
        Index("ix_sessions_child_id", "child_id"),
        Index("ix_sessions_plan_id", "plan_id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    child_id: Mapped[int | None] = mapped_column(ForeignKey("children.id", ondelete="CASCADE"), default=None)
    therapist_id: Mapped[int | None] = mapped_column(
        ForeignKey("therapists.id", ondelete="SET NULL"), default=None
    )
    level_id: Mapped[int | None] = mapped_column(ForeignKey("levels.id", ondelete="SET NULL"), default=None)
    profile_id: Mapped[int | None] = mapped_column(
        ForeignKey("profiles.id", ondelete="SET NULL"), default=None
    )
    level_name: Mapped[str] = mapped_column(String(40))
    level: Mapped[dict[str, Any]] = mapped_column(JSON)
    profile_name: Mapped[str] = mapped_column(String(40))
    profile: Mapped[dict[str, Any]] = mapped_column(JSON)
    seed: Mapped[int] = mapped_column(BigInteger)
    source: Mapped[str] = mapped_column(String(16), default="live")  # live | script | compare | replay
    comparison: Mapped[str | None] = mapped_column(String(36), default=None)  # pairs a comparison's two runs
    # a step of a session plan: the plan's id, this step (1-based) and the whole plan's steps
    plan_id: Mapped[str | None] = mapped_column(String(36), default=None)
    plan_step: Mapped[int | None] = mapped_column(Integer, default=None)
    plan: Mapped[list[dict[str, Any]] | None] = mapped_column(JSON, default=None)
    # one of game.progress.SESSION_STATES: running -> finished, abandoned (nobody played for the idle time), or
    # interrupted when the process recording it died
    state: Mapped[str] = mapped_column(String(16), default="running")
    outcome: Mapped[str | None] = mapped_column(String(16), default=None)
    stars: Mapped[int | None] = mapped_column(Integer, default=None)
    collisions: Mapped[int | None] = mapped_column(Integer, default=None)
    steps: Mapped[int | None] = mapped_column(Integer, default=None)
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSON, default=None)
    owner: Mapped[str] = mapped_column(String(200), default="")  # host:pid:start of the recording process
    started_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)
    ended_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), default=None)

    child: Mapped[Child | None] = relationship(back_populates="sessions")
    events: Mapped[list[EventRecord]] = relationship(
        back_populates="session",
        cascade="all, delete-orphan",
        passive_deletes=True,
        order_by="EventRecord.seq",
    )


class EventRecord(Base):
    """One event of a session, committed when it happens."""

    __tablename__ = "events"
    __table_args__ = (UniqueConstraint("session_id", "seq", name="uq_events_session_seq"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    step: Mapped[int] = mapped_column(Integer)
    t: Mapped[float] = mapped_column(Float)
    type: Mapped[str] = mapped_column(String(32))
    data: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)

    session: Mapped[PlaySessionRecord] = relationship(back_populates="events")


class Heartbeat(Base):
    """One row, rewritten by the live writer's probe (see game/store/writer.py)."""

    __tablename__ = "heartbeat"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utc_now)
