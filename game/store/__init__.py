"""The records of play, in SQLite (default, ``./data/bindbot.db``) or PostgreSQL
(``BINDBOT_DATABASE_URL``), through SQLAlchemy. The only part of ``game`` that knows SQL.

    store = Store()                                    # migrates, then marks cut-off sessions
    recorder = store.start_session(level, profile, seed, child_code="C-0042", source="script")
    session = PlaySession(level, profile, seed, recorder=recorder)   # each event is committed
    ...
    session.close()                                    # the summary is committed
    store.list_sessions(); store.export_session(recorder.session_id)
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from sqlalchemy.exc import IntegrityError, OperationalError, SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from game.levels import Level
from game.profiles import Profile
from game.session import Event
from game.store import repository
from game.store.database import NewerSchema, database_url, describe_url, error_line, make_engine, upgrade
from game.store.models import PlaySessionRecord, Therapist
from game.store.repository import NotFound
from game.store.scoped import Conflict, TherapistStore
from game.validation import GameError

__all__ = ["Conflict", "NotFound", "SessionRecorder", "Store", "StoreUnavailable", "TherapistStore"]


log = logging.getLogger(__name__)
T = TypeVar("T")


class StoreUnavailable(GameError):
    """The database cannot be opened or reached."""


class SessionRecorder:
    """Keeps one play session's events: each is committed before ``record`` returns, so a killed
    process loses nothing it has reported."""

    def __init__(self, store: Store, session_id: int) -> None:
        self.store = store
        self.session_id = session_id
        self._db = store._sessionmaker()

    def record(self, event: Event) -> None:
        try:
            repository.add_event(self._db, self.session_id, event)
            self._db.commit()
        except Exception:
            self._db.rollback()  # a failed write leaves the session usable for the next one
            raise

    def finish(self, summary: dict[str, Any]) -> None:
        try:
            repository.finish_session(self._db, self.session_id, summary)
            self._db.commit()
        except Exception:
            self._db.rollback()
            raise
        finally:
            self._db.close()


class Store:
    """The database: opened (and migrated, and recovered) once per process."""

    def __init__(self, url: str | None = None, *, recover: bool = True, busy_timeout_s: float = 30.0) -> None:
        self.url = database_url(url)
        try:
            self.engine = make_engine(self.url, busy_timeout_s=busy_timeout_s)
            try:
                upgrade(self.engine)
            except OperationalError as error:
                if "already exists" not in str(error):
                    raise
                upgrade(self.engine)  # SQLite: another process made the schema at this very moment
        except NewerSchema as error:
            raise StoreUnavailable(f"cannot open the database {describe_url(self.url)}: {error}") from None
        except SQLAlchemyError as error:
            raise StoreUnavailable(f"cannot open the database {describe_url(self.url)}: {error_line(error)}") from None
        self._sessionmaker = sessionmaker(self.engine, expire_on_commit=False)
        self.interrupted: list[int] = []
        if recover:
            try:
                self.interrupted = self.recover()
            except SQLAlchemyError as error:  # a full disk, a read-only database: the records can still be read
                log.warning(
                    "bindbot: the records cannot be written now (%s); sessions left running by a stopped process "
                    "are marked interrupted at the next start that can write", error_line(error)
                )

    def close(self) -> None:
        self.engine.dispose()

    def for_therapist(self, username: str) -> TherapistStore:
        """This store as one therapist sees it (their records only; see ``game.store.scoped``)."""
        return TherapistStore(self, username)

    # -------------------------------------------------------------- accounts
    def password_hash(self, username: str) -> str | None:
        """The therapist's stored password hash (None: no such account, or none set)."""
        with self.transaction() as db:
            therapist = repository.find_therapist(db, username)
            return therapist.password_hash if therapist is not None else None

    def set_password_hash(self, username: str, digest: str, *, replace: bool = False) -> bool:
        """Create the account with this hash, or (``replace``) set it on an existing one.
        Returns False, changing nothing, when the account exists with a password and ``replace``
        is not set, or ``replace`` is set and there is no such account."""
        with self.transaction() as db:
            therapist = repository.find_therapist(db, username)
            if therapist is None:
                if replace:
                    return False
                db.add(Therapist(username=username, password_hash=digest))
            elif therapist.password_hash and not replace:
                return False
            else:
                therapist.password_hash = digest
        return True

    def interrupt_sessions(self, session_ids: list[int], reason: str) -> list[int]:
        """Mark these sessions ``interrupted`` if still running (their recording process is gone);
        returns the ones marked."""
        marked = []
        with self.transaction() as db:
            for session_id in session_ids:
                record = db.get(PlaySessionRecord, session_id)
                if record is not None and record.state == "running":
                    repository.interrupt(db, record, {"reason": reason})
                    marked.append(session_id)
        return marked

    @contextmanager
    def transaction(self, *, writing: bool = False) -> Iterator[Session]:
        """A unit of work: committed on success, rolled back on any error. A unique name taken by
        another process at the same moment is a Conflict, one line (the raw error's parameters
        could hold a password's hash). ``writing``: SQLite takes its write lock at the start
        (BEGIN IMMEDIATE), so what is read cannot change before the write (another writer waits,
        its busy timeout); on PostgreSQL the reads lock their rows (FOR UPDATE) for that."""
        try:
            with self._sessionmaker() as db, db.begin():
                if writing and self.engine.dialect.name == "sqlite":
                    db.connection().exec_driver_sql("BEGIN IMMEDIATE")
                yield db
        except IntegrityError:
            raise Conflict("that conflicts with a record made at the same moment (a name or code another program took just now); try again") from None

    def retried(self, work: Callable[[Session], T]) -> T:
        """``work`` in a transaction, tried once more on a Conflict: another program made the same
        name or code at that moment, and the second try finds (or replaces) what it made."""
        try:
            with self.transaction() as db:
                return work(db)
        except Conflict:
            with self.transaction() as db:
                return work(db)

    def recover(self) -> list[int]:
        """Mark sessions whose recording process died as ``interrupted``; returns their ids."""
        with self.transaction() as db:
            return repository.mark_interrupted(db)

    # -------------------------------------------------------------- sessions
    def start_session(
        self,
        level: Level,
        profile: Profile,
        seed: int,
        *,
        child_code: str | None = None,
        nickname: str | None = None,
        therapist: str | None = None,
        source: str = "live",
        comparison: str | None = None,
    ) -> SessionRecorder:
        """Create the session's record (committed) and a recorder for its events."""
        with self.transaction() as db:
            owner = repository.get_or_create_therapist(db, therapist) if therapist else None
            child = repository.get_or_create_child(db, child_code, nickname, owner) if child_code else None
            record = repository.create_session(
                db, level, profile, seed, child=child, therapist=owner, source=source, comparison=comparison
            )
            session_id = record.id
        return SessionRecorder(self, session_id)

    def list_sessions(
        self, child_code: str | None = None, state: str | None = None, limit: int | None = None
    ) -> list[dict[str, Any]]:
        with self.transaction() as db:
            return repository.list_sessions(db, child_code, state, limit)

    def show_session(self, session_id: int) -> dict[str, Any]:
        with self.transaction() as db:
            return repository.show_session(db, session_id)

    def export_session(self, session_id: int) -> dict[str, Any]:
        with self.transaction() as db:
            return repository.export_session(db, session_id)

    # -------------------------------------------------------------- children
    def add_child(
        self, code: str, nickname: str | None = None, therapist: str | None = None
    ) -> dict[str, Any]:
        def add(db: Session) -> dict[str, Any]:
            owner = repository.get_or_create_therapist(db, therapist) if therapist else None
            return repository.child_json(repository.get_or_create_child(db, code, nickname, owner))

        return self.retried(add)

    def list_children(self) -> list[dict[str, Any]]:
        with self.transaction() as db:
            return repository.list_children(db)

    def export_child(self, code: str) -> dict[str, Any]:
        with self.transaction() as db:
            return repository.export_child(db, code)

    def child_sessions(self, code: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        with self.transaction() as db:
            return repository.child_sessions(db, code)

    def delete_child(self, code: str) -> dict[str, int]:
        with self.transaction() as db:
            return repository.delete_child(db, code)

    # -------------------------------------------------------------- custom profiles and levels
    def save_profile(self, profile: Profile, therapist: str | None = None) -> int:
        with self.transaction() as db:
            owner = repository.get_or_create_therapist(db, therapist) if therapist else None
            return repository.save_profile(db, profile, owner)

    def load_profile(self, name: str, therapist: str | None = None) -> Profile:
        with self.transaction() as db:
            owner = repository.find_therapist(db, therapist) if therapist else None
            if therapist and owner is None:
                raise NotFound(f"no stored profile {name!r}")
            return repository.load_profile(db, name, owner)

    def save_level(self, level: Level, therapist: str | None = None) -> int:
        with self.transaction() as db:
            owner = repository.get_or_create_therapist(db, therapist) if therapist else None
            return repository.save_level(db, level, owner)

    def load_level(self, name: str, therapist: str | None = None) -> Level:
        with self.transaction() as db:
            owner = repository.find_therapist(db, therapist) if therapist else None
            if therapist and owner is None:
                raise NotFound(f"no stored level {name!r}")
            return repository.load_level(db, name, owner)
