"""The one writer of live records: every live session's events and summaries go through a
bounded queue to one thread, which commits them in order. Nothing that waits on the database
runs on the web server's event loop, and no session is held while a write waits.

A write comes in one of two kinds:

* a **command's** events (``deadline_s`` set): the command is applied only once they are
  durable. If they cannot be written by the deadline the future fails with ``NotRecorded`` and
  the caller takes the command back; they are never written later.
* **stepping's** events and a session's summary (no deadline): they must all be kept, in order,
  so a failed write is retried until the store takes it.

While writes fail, ``condition`` says why, as one of a few kinds a page can show ("locked",
"full", "read-only", "unavailable"); once nothing is waiting the writer probes the store (a real
write to the heartbeat row) until it recovers. ``on_change`` is called (from the writer's thread)
whenever the condition changes.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from sqlalchemy import false, insert, update
from sqlalchemy.exc import IntegrityError, SQLAlchemyError
from sqlalchemy.orm import sessionmaker

from game.session import Event
from game.store import repository
from game.store.database import error_line, make_engine
from game.store.models import EventRecord, Heartbeat, PlaySessionRecord, utc_now
from game.validation import GameError

if TYPE_CHECKING:
    from game.store import Store

Kind = Literal["ok", "locked", "full", "read-only", "unavailable", "busy"]
CAPACITY = 10_000  # writes waiting at most; past it new work is refused ("busy") rather than queued
RETRY_S = 0.25  # between two tries of a failing write, and between probes
BUSY_TIMEOUT_S = 0.25  # SQLite: how long one try waits for another process's lock
COMMAND_DEADLINE_S = 1.0  # how long a command may wait for its events to be durable
STALL_S = 1.0  # a write or probe unanswered this long: the store is "busy" (see _watch)


@dataclass(frozen=True)
class StoreCondition:
    """Whether live records can be written now, and if not, why."""

    kind: Kind = "ok"
    message: str = ""
    since: float | None = None  # time.time() when it stopped being ok

    @property
    def ok(self) -> bool:
        return self.kind == "ok"

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "kind": self.kind, "message": self.message, "since": self.since}


OK = StoreCondition()


class NotRecorded(GameError):
    """The records could not be written, so the command was not carried out (-> 503)."""

    def __init__(self, condition: StoreCondition) -> None:
        super().__init__(f"store unavailable ({condition.kind}): {condition.message}; nothing was changed")
        self.condition = condition


def classify(error: BaseException) -> StoreCondition:
    """A database error as one of the kinds the pages show."""
    text = error_line(error)
    lowered = text.lower()
    code = getattr(getattr(error, "orig", None), "sqlstate", None)
    if code == "57014":  # PostgreSQL's statement_timeout (database.py): it did not answer in time
        kind: Kind = "busy"
        message = f"the database did not answer in time ({text})"
    elif "locked" in lowered or code == "55P03":
        kind = "locked"
        message = f"the database is locked by another program ({text})"
    elif "full" in lowered or "no space" in lowered or code == "53100":
        kind, message = "full", f"the disk is full ({text})"
    elif "readonly" in lowered or "read-only" in lowered or code == "25006":
        kind, message = "read-only", f"the database is read-only ({text})"
    else:
        kind, message = "unavailable", f"the database cannot be used now ({text})"  # a read's failure too
    return StoreCondition(kind, message, time.time())


@dataclass
class EventWrite:
    session_id: int
    event: Event


@dataclass
class FinishWrite:
    session_id: int
    summary: dict[str, Any]


@dataclass
class InterruptWrite:
    session_id: int
    reason: str


Write = EventWrite | FinishWrite | InterruptWrite


@dataclass
class _Batch:
    writes: list[Write]
    deadline: float | None  # time.monotonic(); None: keep trying
    future: Future = field(default_factory=Future)


class StoreBusy(NotRecorded):
    """The writer's queue is full: the store is far behind."""


class RecordWriter:
    """See the module's docstring."""

    def __init__(self, store: Store, *, capacity: int = CAPACITY, on_change: Callable[[StoreCondition], None] | None = None) -> None:
        self.capacity = capacity
        self.on_change = on_change
        # its own connection, with a short lock wait, so one try never blocks for long
        self._engine = make_engine(store.url, busy_timeout_s=BUSY_TIMEOUT_S, pool_size=1)
        self._sessionmaker = sessionmaker(self._engine, expire_on_commit=False)
        self._queue: queue.Queue[_Batch | None] = queue.Queue()
        self._waiting = 0  # writes submitted and not yet done
        self._lock = threading.Lock()
        self.condition: StoreCondition = OK
        self.written = 0
        # the condition and when the write (or probe) under way began: changed together, so the
        # watchdog never marks a write that has just ended
        self._state = threading.RLock()
        self._writing_since: float | None = None
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bindbot-record-writer", daemon=True)
        self._thread.start()
        self._watchdog = threading.Thread(target=self._watch, name="bindbot-record-watchdog", daemon=True)
        self._watchdog.start()

    # ------------------------------------------------------------------ submitting
    def submit(self, writes: list[Write], *, deadline_s: float | None = None) -> Future:
        """Queue ``writes`` (one transaction, in order after everything queued before). The
        future is done when they are durable; with ``deadline_s`` it fails with NotRecorded if
        that has not happened in time (and they are then never written)."""
        with self._lock:
            over = self._waiting + len(writes) > self.capacity
            if over and deadline_s is not None:  # a command can be refused: it is not applied
                raise StoreBusy(self.condition if not self.condition.ok else self._busy())
            self._waiting += len(writes)
        if over:  # stepping's records are kept whatever happens; the condition pauses stepping
            self._set(self._busy())
        batch = _Batch(writes, None if deadline_s is None else time.monotonic() + deadline_s)
        self._queue.put(batch)
        return batch.future

    @property
    def waiting(self) -> int:
        return self._waiting

    def close(self, timeout_s: float = 5.0) -> bool:
        """Write what is queued (for up to ``timeout_s``), then stop. True when all was written."""
        self._queue.put(None)
        self._thread.join(timeout_s)
        self._stopped.set()
        done = not self._thread.is_alive() and self._waiting == 0
        self._engine.dispose()
        return done

    def _watch(self) -> None:
        """A write the database does not answer at all (its server frozen, its host gone: no
        timeout of the database's own can fire) left the condition "ok", and the game stepped on
        with nothing being recorded. Past STALL_S the condition says so ("busy"), and stepping and
        commands wait as for any failure; the write's end, or its error, sets it again."""
        while not self._stopped.wait(RETRY_S):
            with self._state:
                since = self._writing_since
                if since is not None and self.condition.ok and time.monotonic() - since > STALL_S:
                    self._set(StoreCondition("busy", f"the database has not answered for {STALL_S:g} s", time.time()))

    def _timed(self, work: Callable[[], None]) -> None:
        """``work`` (a write or a probe), watched by ``_watch`` while it runs."""
        with self._state:
            self._writing_since = time.monotonic()
        try:
            work()
        finally:
            with self._state:
                self._writing_since = None

    # ------------------------------------------------------------------ the thread
    def _run(self) -> None:
        backlog: deque[_Batch] = deque()
        stopping = False
        while True:
            if not backlog:
                if stopping:
                    return
                try:
                    item = self._queue.get(timeout=None if self.condition.ok else RETRY_S)
                except queue.Empty:
                    self._timed(self._probe)
                    continue
                if item is None:
                    stopping = True
                    continue
                backlog.append(item)
            while True:  # take everything queued meanwhile, to see every deadline
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    stopping = True
                else:
                    backlog.append(item)
            self._expire(backlog)
            if not backlog:
                continue
            batch = backlog[0]
            try:
                self._timed(lambda: self._write(batch.writes))
            except IntegrityError as error:  # this batch is wrong (its session's record is gone), not the store
                backlog.popleft()
                self._done(batch, NotRecorded(StoreCondition("unavailable", f"the session's record cannot take it ({error_line(error)})", time.time())))
                continue
            except SQLAlchemyError as error:
                self._failed(error)
                if batch.deadline is not None:  # a command's: its client hears now, not later
                    backlog.popleft()
                    self._done(batch, NotRecorded(self.condition))
                else:
                    time.sleep(RETRY_S)
                continue
            backlog.popleft()
            self.written += len(batch.writes)
            self._done(batch, None)
            self._set(OK if self._waiting <= self.capacity else self._busy())

    def _expire(self, backlog: deque[_Batch]) -> None:
        now = time.monotonic()
        for batch in [b for b in backlog if b.deadline is not None and b.deadline < now]:
            backlog.remove(batch)
            condition = self.condition if not self.condition.ok else StoreCondition("busy", "the writes before it took too long", time.time())
            self._done(batch, NotRecorded(condition))

    def _done(self, batch: _Batch, error: BaseException | None) -> None:
        with self._lock:
            self._waiting -= len(batch.writes)
        if not batch.future.set_running_or_notify_cancel():
            return  # its waiter gave up (a server stopping: asyncio cancels what it awaited); nobody to tell
        if error is None:
            batch.future.set_result(None)
        else:
            batch.future.set_exception(error)

    def _write(self, writes: list[Write]) -> None:
        with self._sessionmaker() as db, db.begin():
            for write in writes:
                if isinstance(write, EventWrite):
                    repository.add_event(db, write.session_id, write.event)
                elif isinstance(write, FinishWrite):
                    repository.finish_session(db, write.session_id, write.summary)
                else:
                    record = db.get(PlaySessionRecord, write.session_id)
                    if record is not None and record.state == "running":
                        repository.interrupt(db, record, {"reason": write.reason})

    def _busy(self) -> StoreCondition:
        return StoreCondition("busy", f"{self._waiting} records are waiting to be written", time.time())

    def _probe(self) -> None:
        """A real write (the heartbeat row), to see whether a failing store has recovered, and a
        write that changes no row on each table the game writes: it takes their write locks, so a
        lock held on ``events`` alone (PostgreSQL's LOCK TABLE) keeps the store failing, not the
        game stepping while its events cannot be written. Then an event row inserted and rolled
        back: it needs what a real event needs (the INSERT privilege, and on PostgreSQL room for
        the table to grow where it lives: the row is made before its foreign key is checked), so
        a revoked INSERT or a full tablespace of ``events`` also keeps it failing; the heartbeat,
        updated in place elsewhere, saw neither."""
        try:
            with self._sessionmaker() as db:
                with db.begin():
                    row = db.get(Heartbeat, 1)
                    if row is None:
                        db.add(Heartbeat(id=1, at=utc_now()))
                    else:
                        row.at = utc_now()
                    for table in (EventRecord, PlaySessionRecord):
                        db.execute(update(table).where(false()).values(id=table.id))
                trial = db.begin()
                try:  # of no session, with an id of its own: no session's row is waited on, no id used up
                    db.execute(insert(EventRecord).values(id=-1, session_id=-1, seq=-1, step=0, t=0.0, type="probe", data={}, created_at=utc_now()))
                except IntegrityError:
                    pass  # its foreign key refused it once made: the insert itself could be done
                finally:
                    trial.rollback()
        except SQLAlchemyError as error:
            self._failed(error)
            return
        self._set(OK)

    def _failed(self, error: SQLAlchemyError) -> None:
        condition = classify(error)
        if condition.kind == "read-only":
            # a PostgreSQL connection keeps the read-only default it was opened under: fresh
            # ones, or the writer would stay read-only after the database was made writable again
            self._engine.dispose()
        self._set(condition)

    def _set(self, condition: StoreCondition) -> None:
        with self._state:
            self._change(condition)

    def _change(self, condition: StoreCondition) -> None:
        previous = self.condition
        if previous.kind == condition.kind:
            return
        if not condition.ok and not previous.ok:
            condition = StoreCondition(condition.kind, condition.message, previous.since)
        self.condition = condition
        if self.on_change is not None:
            try:
                self.on_change(condition)
            except Exception:  # a listener's fault must not stop the writer
                pass
