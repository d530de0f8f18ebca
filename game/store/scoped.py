"""The records as one therapist sees them: ``Store.for_therapist(name)`` returns a
``TherapistStore`` whose every query is limited to that therapist's children, profiles, levels
and sessions. Anything of someone else's is reported exactly like something that does not exist
(``NotFound`` -> 404), so ids and codes reveal nothing.

The ownership rule lives here, with the queries, rather than in the web layer: a route cannot
forget it because it never sees an unscoped query. Reading never creates a row (a login whose
account was deleted gets ``NotFound``, not a fresh therapist).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from game.levels import Level
from game.profiles import Profile
from game.progress import child_progress
from game.store import repository
from game.store.models import Child, LevelRecord, PlaySessionRecord, ProfileRecord, Therapist
from game.store.repository import NotFound

if TYPE_CHECKING:
    from game.store import SessionRecorder, Store

T = TypeVar("T")


class Conflict(ValueError):
    """A record that cannot be made because one by that name exists; ``field`` names the input."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class TherapistStore:
    """One therapist's view of the store (see the module's docstring)."""

    def __init__(self, store: Store, username: str) -> None:
        self.store = store
        self.username = username

    # ------------------------------------------------------------------ scope
    def _therapist(self, db: Session) -> Therapist:
        therapist = repository.find_therapist(db, self.username)
        if therapist is None:  # a login outlived its account
            raise NotFound(f"no therapist {self.username!r}")
        return therapist

    def _own_child(self, db: Session, code: str) -> Child:
        child = db.scalar(select(Child).where(Child.code == code))
        if child is None or child.therapist_id != self._therapist(db).id:
            raise NotFound(f"no child with code {code!r}")
        return child

    def _own_session(self, db: Session, session_id: int) -> PlaySessionRecord:
        record = db.get(PlaySessionRecord, session_id)
        if record is None or record.therapist_id != self._therapist(db).id:
            raise NotFound(f"no session {session_id}")
        return record

    # ------------------------------------------------------------------ children
    def list_children(self) -> list[dict[str, Any]]:
        with self.store.transaction() as db:
            owner = self._therapist(db)
            rows = db.execute(
                select(Child, func.count(PlaySessionRecord.id))
                .outerjoin(PlaySessionRecord)
                .where(Child.therapist_id == owner.id)
                .group_by(Child.id)
                .order_by(Child.code)
            )
            return [{**repository.child_json(child), "sessions": count} for child, count in rows]

    def add_child(self, code: str, nickname: str) -> dict[str, Any]:
        with self.store.transaction() as db:
            owner = self._therapist(db)
            if db.scalar(select(Child).where(Child.code == code)) is not None:
                # codes are unique across the database; say so without saying whose it is
                raise Conflict(f"the code {code!r} is taken; choose another", field="code")
            child = Child(code=code, nickname=nickname, therapist=owner)
            db.add(child)
            db.flush()
            return {**repository.child_json(child), "sessions": 0}

    def get_child(self, code: str) -> dict[str, Any]:
        with self.store.transaction() as db:
            child = self._own_child(db, code)
            return {**repository.child_json(child), "sessions": len(child.sessions)}

    def rename_child(self, code: str, nickname: str) -> dict[str, Any]:
        with self.store.transaction() as db:
            child = self._own_child(db, code)
            child.nickname = nickname
            return {**repository.child_json(child), "sessions": len(child.sessions)}

    def check_child(self, code: str) -> None:
        """NotFound unless the child is this therapist's."""
        with self.store.transaction() as db:
            self._own_child(db, code)

    def delete_child(self, code: str) -> dict[str, int]:
        with self.store.transaction() as db:
            self._own_child(db, code)
            return repository.delete_child(db, code)

    def export_child(self, code: str) -> dict[str, Any]:
        with self.store.transaction() as db:
            self._own_child(db, code)
            return repository.export_child(db, code)

    def progress(self, code: str) -> dict[str, Any]:
        with self.store.transaction() as db:
            self._own_child(db, code)
            child, sessions = repository.child_sessions(db, code)
        return child_progress(child, sessions)

    # ------------------------------------------------------------------ sessions
    def list_sessions(self, child: str | None = None, limit: int = 200) -> list[dict[str, Any]]:
        with self.store.transaction() as db:
            owner = self._therapist(db)
            query = select(PlaySessionRecord).where(PlaySessionRecord.therapist_id == owner.id)
            if child is not None:
                query = query.where(PlaySessionRecord.child_id == self._own_child(db, child).id)
            query = query.order_by(PlaySessionRecord.id.desc()).limit(limit)
            return [repository.session_json(record) for record in db.scalars(query)]

    def check_session(self, session_id: int) -> None:
        with self.store.transaction() as db:
            self._own_session(db, session_id)

    def show_session(self, session_id: int) -> dict[str, Any]:
        with self.store.transaction() as db:
            self._own_session(db, session_id)
            return repository.show_session(db, session_id)

    def export_session(self, session_id: int) -> dict[str, Any]:
        with self.store.transaction() as db:
            self._own_session(db, session_id)
            return repository.export_session(db, session_id)

    def start_session(
        self,
        level: Level,
        profile: Profile,
        seed: int,
        *,
        child: str | None = None,
        source: str = "live",
        plan: tuple[str, int, list[dict[str, Any]]] | None = None,
    ) -> SessionRecorder:
        """The session's record, owned by this therapist (``child`` must be theirs); ``plan``
        is (plan id, step, the plan's steps) for a step of a session plan."""
        from game.store import SessionRecorder

        with self.store.transaction() as db:
            owner = self._therapist(db)
            child_record = self._own_child(db, child) if child is not None else None
            record = repository.create_session(
                db, level, profile, seed, child=child_record, therapist=owner, source=source, plan=plan
            )
            session_id = record.id
        return SessionRecorder(self.store, session_id)

    def stickers(self, child: str | None) -> int:
        """The stickers a child has collected: one per attempt that reached its goal, over the
        child's ended sessions (the records keep every attempt in the summary)."""
        if child is None:
            return 0
        with self.store.transaction() as db:
            record = self._own_child(db, child)
            summaries = db.scalars(
                select(PlaySessionRecord.summary).where(
                    PlaySessionRecord.child_id == record.id, PlaySessionRecord.summary.is_not(None)
                )
            )
            return sum(
                1 for summary in summaries for attempt in (summary or {}).get("attempts", []) if attempt.get("outcome") == "reached"
            )

    def plan(self, plan_id: str) -> dict[str, Any]:
        """A session plan's steps as played so far, with each step's outcome and stars."""
        with self.store.transaction() as db:
            owner = self._therapist(db)
            records = list(
                db.scalars(
                    select(PlaySessionRecord)
                    .where(PlaySessionRecord.plan_id == plan_id, PlaySessionRecord.therapist_id == owner.id)
                    .order_by(PlaySessionRecord.plan_step)
                )
            )
            if not records:
                raise NotFound(f"no plan {plan_id!r}")
            steps_planned = records[0].plan or []
            played = {record.plan_step: record for record in records}
            steps = []
            for number, planned in enumerate(steps_planned, start=1):
                record = played.get(number)
                steps.append(
                    {
                        "step": number,
                        "level": planned.get("level"),
                        "profile": planned.get("profile"),
                        "attempt_s": planned.get("attempt_s"),
                        "session_id": None if record is None else record.id,
                        "state": None if record is None else record.state,
                        "outcome": None if record is None else record.outcome,
                        "stars": None if record is None else record.stars,
                    }
                )
            done = all(step["state"] not in (None, "running") for step in steps)
            return {
                "id": plan_id,
                "child": records[0].child.code if records[0].child else None,
                "steps": steps,
                "stars": sum(step["stars"] or 0 for step in steps),
                "done": done,
            }

    # ------------------------------------------------------------------ profiles and levels
    def list_profiles(self) -> list[dict[str, Any]]:
        with self.store.transaction() as db:
            owner = self._therapist(db)
            records = db.scalars(select(ProfileRecord).where(ProfileRecord.therapist_id == owner.id).order_by(ProfileRecord.name))
            return [record.settings for record in records]

    def save_profile(self, profile: Profile) -> None:
        # replaces what has its name, also one another request made at the same moment
        self.store.retried(lambda db: repository.save_profile(db, profile, self._therapist(db)))

    def load_profile(self, name: str) -> Profile:
        with self.store.transaction() as db:
            return repository.load_profile(db, name, self._therapist(db))

    def list_levels(self) -> list[dict[str, Any]]:
        with self.store.transaction() as db:
            owner = self._therapist(db)
            records = db.scalars(select(LevelRecord).where(LevelRecord.therapist_id == owner.id).order_by(LevelRecord.name))
            # a row no bindbot wrote (not an object) is listed by its name, for needs_edit to name
            return [record.definition if isinstance(record.definition, dict) else {"name": record.name} for record in records]

    def save_level(self, level: Level) -> None:
        self.store.retried(lambda db: repository.save_level(db, level, self._therapist(db)))

    def load_level(self, name: str) -> Level:
        with self.store.transaction() as db:
            return repository.load_level(db, name, self._therapist(db))

    def change_level(self, name: str, change: Callable[[Level], tuple[Level, T]]) -> tuple[Level, T]:
        """One of this therapist's levels read, changed and kept under its name, unless a save of
        that name came meanwhile: that one is not overwritten by the change made to what was read
        before it (a Conflict: try again). ``change`` runs before the write lock is taken (on
        SQLite that lock is the whole file's, and a mend of a crowded level took longer than the
        live writer waits for it); under it the level is read again and must be as it was."""
        read = self.load_level(name)
        changed, said = change(read)
        with self.store.transaction(writing=True) as db:
            owner = self._therapist(db)
            if repository.load_level(db, name, owner, for_update=True).to_json() != read.to_json():
                raise Conflict(f"the level {name!r} was changed meanwhile (kept from another page?); nothing was changed: try again")
            repository.save_level(db, changed, owner)
        return changed, said
