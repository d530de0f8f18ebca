"""The records through SQLAlchemy, on SQLite and (with BINDBOT_TEST_DATABASE_URL) PostgreSQL:
migrations, one commit per event, replay from the records, children's data, recovery."""

import socket
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import create_engine, func, select, text

from game.levels import builtin_level, parse_level
from game.profiles import BUILTIN_PROFILES, parse_profile
from game.progress import child_progress
from game.replay import replay_record
from game.script import parse_script, run_script
from game.session import PlaySession
from game.store import NotFound, Store
from game.store.database import HEAD_REVISION, head_revision
from game.store.models import Base, EventRecord, PlaySessionRecord
from game.store.repository import process_token

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = {
    "level": "around-the-block",
    "profile": "proprio-delayed",
    "seed": 3,
    "timeline": [{"t": 0.2, "go": True}],
}


@pytest.fixture
def store(database_url):
    store = Store(database_url)
    yield store
    store.close()


def played(store, script=SCRIPT, child="C-0001", nickname="Robin"):
    script = parse_script(script)
    recorder = store.start_session(
        script.resolved_level,
        script.resolved_profile,
        script.seed,
        child_code=child,
        nickname=nickname,
        source="script",
    )
    return recorder.session_id, run_script(script, recorder=recorder)


def test_migrations_build_exactly_the_models(store):
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    assert head_revision() == HEAD_REVISION
    with store.engine.connect() as connection:
        assert connection.execute(text("SELECT version_num FROM alembic_version")).scalar() == HEAD_REVISION
        differences = compare_metadata(
            MigrationContext.configure(connection, opts={"compare_type": True}), Base.metadata
        )
    assert differences == []
    if store.engine.dialect.name == "sqlite":
        with store.engine.connect() as connection:
            assert connection.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert connection.execute(text("PRAGMA foreign_keys")).scalar() == 1
    Store(store.url).close()  # opening again: already at head, nothing to do


def test_migrations_go_down_and_up_again(store):
    from alembic import command
    from sqlalchemy import inspect

    from game.store.database import alembic_config, upgrade

    config = alembic_config()
    with store.engine.begin() as connection:
        config.attributes["connection"] = connection
        command.downgrade(config, "base")
    assert set(inspect(store.engine).get_table_names()) <= {"alembic_version"}
    upgrade(store.engine)
    assert {"therapists", "children", "profiles", "levels", "sessions", "events"} <= set(
        inspect(store.engine).get_table_names()
    )


def test_each_event_is_committed_as_it_happens(store):
    level, profile = builtin_level("around-the-block"), BUILTIN_PROFILES["proprio-delayed"]
    recorder = store.start_session(level, profile, 1, source="live")
    session = PlaySession(level, profile, 1, recorder=recorder)
    outside = create_engine(store.url)  # another connection, as another process would see it

    def committed():
        with outside.connect() as connection:
            return connection.execute(
                select(func.count())
                .select_from(EventRecord)
                .where(EventRecord.session_id == recorder.session_id)
            ).scalar()

    assert committed() == 0
    session.go()
    assert committed() == 1
    while session.state == "running":
        new = session.step()
        if new:
            assert committed() == len(session.events)
    assert [e.type for e in session.events][-1] == "reached" and committed() == len(session.events)
    with outside.connect() as connection:
        assert (
            connection.execute(
                select(PlaySessionRecord.state).where(PlaySessionRecord.id == recorder.session_id)
            ).scalar()
            == "running"
        )
    session.close()
    with outside.connect() as connection:
        row = connection.execute(
            select(PlaySessionRecord).where(PlaySessionRecord.id == recorder.session_id)
        ).one()
    assert (row.state, row.outcome, row.collisions, row.steps) == ("finished", "reached", 1, session.steps)
    outside.dispose()


def test_stored_session_replays_identically(store):
    script = {
        **SCRIPT,
        "until": "timeout",
        "timeline": [
            {"t": 0.2, "go": True},
            {"t": 2.0, "place": {"kind": "box", "x": 0.1, "y": 0.6}},
            {"t": 3.0, "tune": {"proprio_delay_s": 0.0}},
            {"t": 4.0, "stop": True},
            {"t": 4.5, "go": True},
        ],
    }
    session_id, original = played(store, script)
    export = store.export_session(session_id)
    assert export["session"]["state"] == "finished" and export["replay"]["steps"] == original.steps
    assert export["events"] == original.events  # what the records hold is what happened
    again = replay_record(export)
    assert np.array_equal(again.trajectory, original.trajectory)  # point for point
    assert again.events == original.events
    assert export["summary"]["trajectory_sha256"] == again.trajectory_sha256


def test_listing_showing_and_unknown_ids(store):
    first, _ = played(store)
    second, _ = played(store, {**SCRIPT, "profile": "typical"}, child="C-0002")
    rows = store.list_sessions()
    assert [r["id"] for r in rows] == [first, second]
    assert [r["child"] for r in store.list_sessions(child_code="C-0002")] == ["C-0002"]
    assert [r["id"] for r in store.list_sessions(limit=1)] == [second]
    shown = store.show_session(first)
    assert (
        shown["profile"] == "proprio-delayed" and shown["summary"]["collisions"] == shown["collisions"] >= 1
    )
    with pytest.raises(NotFound, match="no session 999"):
        store.show_session(999)
    with pytest.raises(NotFound, match="no child with code 'C-9'"):
        store.list_sessions(child_code="C-9")


def test_child_export_progress_and_delete(store):
    played(store, child="C-0001", nickname="Robin")
    played(store, {**SCRIPT, "profile": "typical"}, child="C-0001")
    kept, _ = played(store, child="C-0002", nickname="Sam")
    export = store.export_child("C-0001")
    assert export["child"]["code"] == "C-0001" and export["child"]["nickname"] == "Robin"
    assert set(export["child"]) == {"code", "nickname", "created_at"}  # pseudonymous: nothing else
    assert len(export["sessions"]) == 2 and all(s["events"] for s in export["sessions"])

    progress = child_progress(*store.child_sessions("C-0001"))
    assert [s["profile"] for s in progress["sessions"]] == ["proprio-delayed", "typical"]
    level = progress["by_level"]["around-the-block"]
    assert (
        level["sessions"] == 2
        and level["reached"] == 2
        and level["best_stars"] == 3
        and level["fewest_bumps"] == 0
    )
    assert progress["stars_total"] == sum(s["stars"] for s in progress["sessions"])

    deleted = store.delete_child("C-0001")
    assert deleted["sessions"] == 2 and deleted["events"] > 0
    with store.engine.connect() as connection:
        sessions = connection.execute(select(PlaySessionRecord.id)).scalars().all()
        orphans = connection.execute(
            select(func.count()).select_from(EventRecord).where(EventRecord.session_id != kept)
        ).scalar()
    assert sessions == [kept] and orphans == 0
    assert [c["code"] for c in store.list_children()] == ["C-0002"]
    with pytest.raises(NotFound):
        store.export_child("C-0001")


def test_custom_profiles_and_levels_are_kept(store):
    profile = parse_profile({"name": "late-eyes", "visual_delay_s": 0.6})
    level = parse_level(
        {
            "name": "my-room",
            "arena": {"xmin": -0.3, "ymin": -0.3, "xmax": 0.6, "ymax": 0.6},
            "items": [{"kind": "target", "x": 0.4, "y": 0.3}],
        }
    )
    store.save_profile(profile, therapist="ana")
    store.save_level(level)
    assert store.load_profile("late-eyes", therapist="ana") == profile
    assert store.load_level("my-room") == level
    store.save_profile(profile.model_copy(update={"window_s": 0.3}), therapist="ana")  # replaces
    assert store.load_profile("late-eyes", therapist="ana").window_s == 0.3
    with pytest.raises(NotFound):
        store.load_profile("late-eyes")  # another owner's


def test_restart_marks_sessions_of_dead_processes_interrupted(store):
    level, profile = builtin_level("reach-the-star"), BUILTIN_PROFILES["typical"]
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    dead_pid = int(dead.stdout)
    ids = {}
    for name, owner in (
        ("dead", f"{socket.gethostname()}:{dead_pid}:1"),
        ("alive", process_token()),
        ("remote", "elsewhere:1:1"),
    ):
        recorder = store.start_session(level, profile, 0)
        session = PlaySession(level, profile, 0, recorder=recorder)
        session.go()
        session.advance(20)
        with store.transaction() as db:
            db.get(PlaySessionRecord, recorder.session_id).owner = owner
        ids[name] = (recorder.session_id, session.steps)
    reopened = Store(store.url)
    assert reopened.interrupted == [ids["dead"][0]]
    states = {row["id"]: row["state"] for row in reopened.list_sessions()}
    assert states == {ids["dead"][0]: "interrupted", ids["alive"][0]: "running", ids["remote"][0]: "running"}
    events = reopened.show_session(ids["dead"][0])["events"]
    assert events[0]["type"] == "started" and events[-1]["type"] == "interrupted"
    assert [e["seq"] for e in events] == list(range(len(events)))
    # a replay of a cut-off session runs to its last recorded event
    assert reopened.export_session(ids["dead"][0])["replay"]["steps"] == round(events[-2]["t"] / 0.02)
    reopened.close()


def test_package_ships_migrations_and_data():
    """An installed (non-editable) checkout needs these files: pyproject's package-data lists them."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["game"]
    shipped = {p for pattern in patterns for p in (ROOT / "game").glob(pattern)}
    needed = {
        p
        for p in (ROOT / "game").rglob("*")
        if p.is_file()
        and p.suffix in (".json", ".ini", ".mako")
        or "migrations" in p.parts
        and p.suffix == ".py"
    }
    needed = {p for p in needed if "__pycache__" not in p.parts}
    assert needed and needed <= shipped, sorted(str(p) for p in needed - shipped)
    assert any(p.name == "0001_initial.py" for p in shipped) and any(p.name == "alembic.ini" for p in shipped)


# ---------------------------------------------------------------------------------- faults at the door (review r6_db)
def test_a_store_whose_recovery_cannot_write_still_opens_for_reading(tmp_path, monkeypatch, caplog):
    """Opening marks cut-off sessions interrupted, a write: on a full disk or a read-only
    database that write raised a raw traceback, and not even a listing could be read."""
    url = f"sqlite:///{tmp_path / 'r.db'}"
    first = Store(url)
    level, profile = builtin_level("reach-the-star"), BUILTIN_PROFILES["typical"]
    recorder = first.start_session(level, profile, 0)
    with first.transaction() as db:
        db.get(PlaySessionRecord, recorder.session_id).owner = f"{socket.gethostname()}:999999999:1"
    first.close()
    faults = tmp_path / "faults.json"
    faults.write_text('{"read_only": true}')
    monkeypatch.setenv("BINDBOT_STORE_FAULTS", str(faults))
    with caplog.at_level("WARNING"):
        reading = Store(url)
    assert reading.interrupted == [] and "cannot be written now" in caplog.text and "readonly" in caplog.text.lower()
    assert [row["state"] for row in reading.list_sessions()] == ["running"]
    reading.close()
    faults.write_text("{}")  # writable again: the next start marks it
    again = Store(url)
    assert again.interrupted == [recorder.session_id]
    again.close()


def test_a_database_made_by_a_newer_bindbot_is_one_line(database_url):
    store = Store(database_url)
    with store.engine.begin() as connection:
        connection.execute(text("UPDATE alembic_version SET version_num = '0099'"))
    store.close()
    from game.store import StoreUnavailable

    with pytest.raises(StoreUnavailable) as raised:
        Store(database_url)
    assert "made by a newer bindbot (schema 0099; this one knows up to" in str(raised.value) and "\n" not in str(raised.value)


def test_a_name_taken_at_the_same_moment_is_a_conflict_without_the_rows_values(store):
    """The loser of a race on a unique name got a raw IntegrityError, whose parameters showed a
    new account's password hash."""
    from game.store import Conflict
    from game.store.models import Therapist

    store.set_password_hash("ana", "$argon2id$secret-hash")
    with pytest.raises(Conflict) as raised:
        with store.transaction() as db:
            db.add(Therapist(username="ana", password_hash="$argon2id$other-secret"))
    assert "secret" not in str(raised.value) and "at the same moment" in str(raised.value)


def test_a_kept_profile_in_a_form_this_bindbot_does_not_read_is_a_game_error(store):
    from game.store.models import ProfileRecord
    from game.validation import GameError

    settings = BUILTIN_PROFILES["typical"].model_dump(mode="json")
    settings = {**settings, "name": "slowvis", "visual_cue": {**settings["visual_cue"], "near_amplitude": 3.0}}
    with store.transaction() as db:
        db.add(ProfileRecord(name="slowvis", therapist_id=None, settings=settings))
    with pytest.raises(GameError) as raised:
        store.load_profile("slowvis")
    assert "near_amplitude" in str(raised.value) and "older bindbot" in str(raised.value)


def test_the_writers_probe_fails_while_an_event_cannot_be_inserted(database_url):
    """On PostgreSQL the probe (a heartbeat update and no-row updates) said "ok" while INSERT on
    events was revoked, or its tablespace was full: every command failed, the condition flapped
    and the game stepped on while no event could be written. It now inserts an event row and
    rolls it back, which needs what a real event needs. (Only PostgreSQL has privileges.)"""
    if not database_url.startswith("postgresql"):
        pytest.skip("PostgreSQL's privileges")
    from game.store.writer import RecordWriter

    from game.session import Event

    store = Store(database_url)
    owner = create_engine(store.engine.url)
    writer = RecordWriter(store)
    try:
        writer._probe()
        assert writer.condition.ok, writer.condition
        with owner.begin() as db:
            db.execute(text("REVOKE INSERT ON events FROM CURRENT_USER"))
        writer._probe()  # on a database with no session yet too (the first probe picked a session's row)
        assert writer.condition.kind == "unavailable" and "permission denied" in writer.condition.message, writer.condition
        with owner.begin() as db:
            db.execute(text("GRANT INSERT ON events TO CURRENT_USER"))
        for _ in range(5):
            writer._probe()
        assert writer.condition.ok, writer.condition
        recorder = store.start_session(builtin_level("reach-the-star"), BUILTIN_PROFILES["typical"], 1, source="live")
        recorder.record(Event(0, 0, 0.0, "note", {}))
        with store.transaction() as db:  # the probes' rows were rolled back, and used up no event id
            assert db.scalar(select(func.count()).select_from(EventRecord).where(EventRecord.type == "probe")) == 0
            assert db.scalar(select(EventRecord.id)) == 1
    finally:
        writer.close()
        owner.dispose()
        store.close()


def test_a_postgres_lock_fails_a_write_after_the_busy_timeout_as_locked(database_url):
    """On PostgreSQL a write behind another program's table lock waited for ever (no
    lock_timeout): it now fails after the busy timeout, as SQLite's does, and says "locked"."""
    if not database_url.startswith("postgresql"):
        pytest.skip("PostgreSQL's lock_timeout")
    import time

    from sqlalchemy.exc import OperationalError

    from game.store.writer import classify

    Store(database_url).close()
    locker = create_engine(database_url.replace("postgresql://", "postgresql+psycopg://", 1) if database_url.startswith("postgresql://") else database_url)
    quick = Store(database_url, busy_timeout_s=0.3)
    import threading

    locked, release = threading.Event(), threading.Event()

    def hold() -> None:  # the other program: the lock for 10 s at most, so a regression fails rather than hangs
        with locker.connect() as holder:
            holder.execute(text("BEGIN"))
            holder.execute(text("LOCK TABLE events IN ACCESS EXCLUSIVE MODE"))
            locked.set()
            release.wait(10.0)
            holder.execute(text("ROLLBACK"))

    holder = threading.Thread(target=hold)
    holder.start()
    try:
        assert locked.wait(10.0)
        began = time.monotonic()
        with pytest.raises(OperationalError) as raised:
            with quick.transaction() as db:
                db.execute(select(func.count()).select_from(EventRecord)).scalar()
        waited = time.monotonic() - began
        assert waited < 5.0, waited  # a bound, not a timing: without lock_timeout it waits until the lock is gone
        assert classify(raised.value).kind == "locked"
        # the writer's probe touches events too: it said "ok" (the heartbeat table was free) and
        # the game stepped again while its events could not be written
        from game.store.writer import RecordWriter

        writer = RecordWriter(quick)
        try:
            writer._probe()
            assert writer.condition.kind == "locked", writer.condition
        finally:
            writer.close()
    finally:
        release.set()
        holder.join()
        quick.close()
        locker.dispose()


def test_a_database_that_cannot_be_used_is_not_said_to_refuse_only_writes():
    """A REST read that failed (PostgreSQL's connection slots full, the server stopped) was told
    "the database cannot be written"."""
    from sqlalchemy.exc import OperationalError

    from game.store.writer import classify

    condition = classify(OperationalError("SELECT 1", {}, Exception("connection failed: remaining connection slots are reserved\nDETAIL: x")))
    assert condition.kind == "unavailable" and "written" not in condition.message, condition
    assert condition.message == "the database cannot be used now (connection failed: remaining connection slots are reserved)"


def test_a_database_that_does_not_answer_a_write_is_busy_until_it_does(database_url):
    """A server frozen mid-write (SIGSTOP on PostgreSQL: its kernel still acknowledges, so no
    timeout fires; on SQLite a write made to hang) left the condition "ok" and the game stepped
    on with nothing recorded. Past STALL_S the writer's watchdog says "busy"; the answer, when
    it comes, makes it ok again and nothing is lost."""
    import os
    import signal
    import time

    from game.session import Event
    from game.store.writer import STALL_S, EventWrite, RecordWriter

    store = Store(database_url)
    recorder = store.start_session(builtin_level("reach-the-star"), BUILTIN_PROFILES["typical"], 1, source="live")
    writer = RecordWriter(store)
    seen: list[str] = []
    writer.on_change = lambda condition: seen.append(condition.kind)
    try:
        if database_url.startswith("postgresql"):
            with writer._engine.connect() as connection:  # the writer's one pooled connection
                backend = connection.execute(text("SELECT pg_backend_pid()")).scalar()
            try:
                os.kill(backend, signal.SIGSTOP)
            except PermissionError:
                pytest.skip("stopping the server's backend needs its user or root")
            resume = lambda: os.kill(backend, signal.SIGCONT)
        else:
            gate, write = __import__("threading").Event(), writer._write
            writer._write = lambda writes: (gate.wait(30), write(writes))[1]
            resume = gate.set
        try:
            done = writer.submit([EventWrite(recorder.session_id, Event(0, 0, 0.0, "note", {"n": 1}))])
            deadline = time.monotonic() + STALL_S + 5
            while writer.condition.ok and time.monotonic() < deadline:
                time.sleep(0.05)
            assert writer.condition.kind == "busy" and "has not answered" in writer.condition.message, writer.condition
        finally:
            resume()
        done.result(timeout=30)
        deadline = time.monotonic() + 5
        while not writer.condition.ok and time.monotonic() < deadline:
            time.sleep(0.05)
        assert writer.condition.ok and seen[:2] == ["busy", "ok"], seen
        with store.transaction() as db:
            assert db.scalar(select(func.count()).select_from(EventRecord).where(EventRecord.session_id == recorder.session_id)) == 1
    finally:
        writer.close()
        store.close()


def test_a_level_changed_in_one_transaction_never_overwrites_a_save_made_meanwhile(database_url):
    """Mending read a level and kept the mended one in a second transaction: a keep of that name
    in between was overwritten by the mend of the older level. Now the level is read again under
    the write lock and must be as it was (else a Conflict); the keep made meanwhile is not lost."""
    from sqlalchemy.exc import SQLAlchemyError

    from game.store import Conflict

    store = Store(database_url)
    store.set_password_hash("ana", "$argon2id$secret-hash")
    records = store.for_therapist("ana")
    records.save_level(builtin_level("free-play").model_copy(update={"name": "mine"}))
    other = Store(database_url, busy_timeout_s=0.3, recover=False)
    outcome: dict[str, str] = {}

    def change(read):
        try:  # another request keeps a layout under the same name, mid-change
            other.for_therapist("ana").save_level(read.model_copy(update={"title": "kept meanwhile"}))
            outcome["keep"] = "saved"
        except SQLAlchemyError:
            outcome["keep"] = "refused"
        return read.model_copy(update={"title": "changed"}), None

    try:
        records.change_level("mine", change)
        outcome["change"] = "saved"
    except (SQLAlchemyError, Conflict):
        outcome["change"] = "refused"
    try:
        final = records.load_level("mine").title
        assert (outcome, final) in [
            ({"keep": "refused", "change": "saved"}, "changed"),
            ({"keep": "saved", "change": "refused"}, "kept meanwhile"),
        ], (outcome, final)
        records.change_level("mine", lambda read: (read.model_copy(update={"title": "again"}), None))  # nothing meanwhile: kept
        assert records.load_level("mine").title == "again"
    finally:
        other.close()
        store.close()


def test_changing_a_level_holds_no_write_lock_while_the_change_is_made(database_url):
    """Mending a crowded arm level takes a few tenths of a second; done under SQLite's write lock
    (the whole file's), it made the live writer (0.25 s busy timeout) refuse commands and pause
    every session. The change is made before the lock is taken."""
    store = Store(database_url)
    store.set_password_hash("ana", "$argon2id$secret-hash")
    records = store.for_therapist("ana")
    records.save_level(builtin_level("free-play").model_copy(update={"name": "mine"}))
    other = Store(database_url, busy_timeout_s=0.3, recover=False)

    def change(read):
        other.add_child("C-1")  # another program writes while the change is being made
        return read.model_copy(update={"title": "changed"}), None

    try:
        records.change_level("mine", change)
        assert records.load_level("mine").title == "changed" and [c["code"] for c in store.list_children()] == ["C-1"]
    finally:
        other.close()
        store.close()
