"""Fixes from a review of the web layer: the viser console's access token and binding, deleting a
child with a live session, a failing session dropped whole, deep JSON on a socket, huge ids, the
console's own slider updates, and a refused start leaving no "running" record."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from websockets.sync.client import connect

import asyncio
import time
from contextlib import contextmanager
from typing import Any, Iterator
import functools

from app.web.live import LiveSessions, Refused
from app.web.bench import free_port
from app.web.main import Settings, create_app
from game.levels import builtin_level
from game.profiles import Profile, builtin_profile
from game.store import Store
from game.store.writer import NotRecorded, RecordWriter
from support import PASSWORD, add_therapist, ask, login, live_server


# ------------------------------------------------------------------ 1. the viser console's access
def test_serve_binds_the_console_to_localhost_unless_viser_host_is_given(monkeypatch, tmp_path):
    from types import SimpleNamespace

    import app.web.main
    from app.cli.main import main

    seen = []
    monkeypatch.chdir(tmp_path)  # serve opens its default database (./data/bindbot.db) first
    app_made = SimpleNamespace(state=SimpleNamespace(live=SimpleNamespace(not_recorded_at_end=0)))
    monkeypatch.setattr(app.web.main, "create_app", lambda settings: seen.append(settings) or app_made)
    monkeypatch.setattr(app.web.main, "server", lambda *a: SimpleNamespace(run=lambda: None))
    assert main(["serve", "--host", "0.0.0.0"]) == 0
    assert seen[-1].viser_host == "127.0.0.1"
    assert main(["serve", "--host", "0.0.0.0", "--viser-host", "0.0.0.0"]) == 0
    assert seen[-1].viser_host == "0.0.0.0"


def test_the_console_needs_the_therapists_token_and_never_shows_play_codes(database_url):
    from app.web.viser_console import ConsoleView, ViserConsole

    add_therapist(database_url, "ana")
    add_therapist(database_url, "ben")
    app = create_app(Settings(database_url=database_url, viser_port=free_port()))
    with TestClient(app) as client:
        assert client.post("/api/login", json={"username": "ana", "password": PASSWORD}).status_code == 200
        me = client.get("/api/me").json()
        console: ViserConsole = app.state.console
        assert me["viser_url"] and me["viser_token"] == console.token_for("ana")
        started = client.post("/api/sessions", json={"level": "reach-the-star"}).json()
        assert started["viser_token"] == me["viser_token"]
        assert me["viser_token"] not in me["viser_url"]  # (viser cannot read it from the address)
        live = app.state.live.get(started["id"])
        other = client.portal.call(functools.partial(app.state.live.start, builtin_level("free-play"), builtin_profile("typical"), owner="ben"))
        # no token, a wrong one, someone else's: nothing unlocked
        assert console.owner_for("") is None and console.owner_for("nope") is None
        assert console.owner_for(console.token_for("ben")) == "ben" != console.owner_for(me["viser_token"])
        assert console.owner_for(me["viser_token"]) == "ana"
        assert console.views == {}  # nobody has unlocked a console
        # an unlocked view lists its therapist's sessions only, without their play codes
        view = ConsoleView(console, console.server, "ana")  # (the server stands in for a client)
        view.refresh_choices()
        assert view.current is live
        assert all(live.code not in option and other.code not in option for option in view.choose.options)
        assert not any(f"#{other.id} " in option for option in view.choose.options)
        assert live.code not in ViserConsole._label(live)


# ------------------------------------------------------------------ 6. the console's own updates
def test_choosing_a_session_in_the_console_sends_no_tune(database_url):
    from app.web.viser_console import ConsoleView

    add_therapist(database_url, "ana")
    app = create_app(Settings(database_url=database_url, viser_port=free_port(), engine_workers=0))
    with TestClient(app) as client:
        assert client.post("/api/login", json={"username": "ana", "password": PASSWORD}).status_code == 200
        profile = {**builtin_profile("typical").model_dump(mode="json"), "name": "mine", "visual_delay_s": 0.5, "window_s": 1.0}
        started = client.post("/api/sessions", json={"level": "free-play", "profile": profile}).json()
        console = app.state.console
        view = ConsoleView(console, console.server, "ana")
        view.refresh_choices()
        assert view.current is app.state.live.get(started["id"])
        assert view.visual.value == 0.5 and view.window.value == 1.0  # the sliders show the session
        events = client.get(f"/api/sessions/{started['id']}").json()["events"]
        assert [e for e in events if e["type"] == "profile_changed"] == []
        view.window.value = 1.5  # a real change still reaches the session (once it rests)
        view.flush_tunes(now=True)
        assert ask(client, started["id"], "describe")["profile"]["window_s"] == 1.5
        assert ask(client, started["id"], "describe")["profile"]["visual_delay_s"] == 0.5


@contextmanager
def console_on_a_session(database_url: str, profile: dict | str = "typical") -> Iterator[tuple[TestClient, dict, Any]]:
    """(a logged-in client, a free-play session it started, a console view showing it); the
    server stands in for the view's browser client."""
    from app.web.viser_console import ConsoleView

    add_therapist(database_url, "ana")
    app = create_app(Settings(database_url=database_url, viser_port=free_port(), engine_workers=0))
    with TestClient(app) as client:
        assert client.post("/api/login", json={"username": "ana", "password": PASSWORD}).status_code == 200
        started = client.post("/api/sessions", json={"level": "free-play", "profile": profile}).json()
        view = ConsoleView(app.state.console, app.state.console.server, "ana")
        view.refresh_choices()
        yield client, started, view


def test_the_consoles_sliders_send_one_tune_where_they_rest_and_before_a_button(database_url):
    """A slider dragged through ten values sends one tune, TUNE_SETTLE_S after its last move,
    with the value it rests at (two sliders moved together: one tune with both). A move just
    before Go is applied before Go; one overtaken by a profile chosen after it is not sent."""
    from app.web.viser_console import TUNE_SETTLE_S

    with console_on_a_session(database_url) as (client, started, view):

        def changes() -> list[dict]:
            events = client.get(f"/api/sessions/{started['id']}").json()["events"]
            return [e for e in events if e["type"] in ("profile_changed", "started")]

        for k in range(1, 11):
            view.visual.value = round(0.1 * k, 2)
        view.window.value = 1.0
        assert not view.tunes_due() and changes() == []  # still moving
        view.flush_tunes()  # not yet rested: nothing
        assert changes() == []
        time.sleep(TUNE_SETTLE_S + 0.05)
        assert view.tunes_due()
        view.flush_tunes()
        sent = changes()
        assert len(sent) == 1 and sent[0]["settings"]["visual_delay_s"] == 1.0 and sent[0]["settings"]["window_s"] == 1.0
        view.flush_tunes(now=True)  # nothing left to send
        assert len(changes()) == 1

        view.proprio.value = 0.6  # then Go at once: the tune first
        view._command({"go": True})
        view.wait_idle()
        sent = changes()
        assert [e["type"] for e in sent[1:]] == ["profile_changed", "started"] and sent[1]["settings"]["proprio_delay_s"] == 0.6

        view.visual.value = 2.5  # overtaken by the profile chosen after it
        view.profile.value = "proprio-delayed"
        view.wait_idle()
        time.sleep(TUNE_SETTLE_S + 0.05)
        assert not view.tunes_due()
        view.flush_tunes(now=True)
        assert ask(client, started["id"], "describe")["profile"]["name"] == "proprio-delayed"
        assert ask(client, started["id"], "describe")["profile"]["visual_delay_s"] != 2.5
        assert len(changes()) == 4
        time.sleep(1.0)  # (IN_USE_S after the move) the sliders show the profile chosen
        view.refresh_choices()
        chosen = builtin_profile("proprio-delayed")
        assert (view.visual.value, view.proprio.value) == (chosen.visual_delay_s, chosen.proprio_delay_s)


def test_the_consoles_sliders_follow_a_change_made_elsewhere_unless_in_use(database_url):
    from app.web.viser_console import IN_USE_S

    with console_on_a_session(database_url) as (client, started, view):
        tune = lambda **values: client.post(f"/api/sessions/{started['id']}/commands", json={"tune": values})
        assert tune(visual_delay_s=1.5).status_code == 200  # the therapist's page
        view.refresh_choices()
        assert view.visual.value == 1.5
        events = client.get(f"/api/sessions/{started['id']}").json()["events"]
        assert len([e for e in events if e["type"] == "profile_changed"]) == 1  # following sends nothing back
        view.window.value = 2.0  # in use here: a change from elsewhere does not move it under the hand
        assert tune(visual_delay_s=0.5).status_code == 200
        view.refresh_choices()
        assert view.visual.value == 1.5 and view.window.value == 2.0
        time.sleep(IN_USE_S + 0.05)
        view.flush_tunes()
        view.refresh_choices()
        assert view.visual.value == 0.5 and view.window.value == 2.0
        assert ask(client, started["id"], "describe")["profile"]["window_s"] == 2.0


def test_a_change_made_elsewhere_to_the_values_this_console_last_sent_is_followed(database_url):
    """The console knew its own tune's echo by its values, for ever: after it had sent visual
    0.5, the therapist's page choosing a profile and then tuning back to 0.5 left its slider at
    1.0 while the session ran at 0.5. The echo is now known by the profile the tune made."""
    from app.web.viser_console import IN_USE_S, TUNE_SETTLE_S

    with console_on_a_session(database_url) as (client, started, view):
        command = lambda data: client.post(f"/api/sessions/{started['id']}/commands", json=data)
        view.visual.value = 0.5  # this console's tune
        time.sleep(TUNE_SETTLE_S + 0.05)
        view.flush_tunes()
        assert ask(client, started["id"], "describe")["profile"]["visual_delay_s"] == 0.5
        time.sleep(IN_USE_S + 0.05)
        view.refresh_choices()  # its own echo: the slider stays where it is
        assert view.visual.value == 0.5
        assert command({"profile": "visual-delayed"}).status_code == 200  # the therapist's page
        view.refresh_choices()
        assert view.visual.value == builtin_profile("visual-delayed").visual_delay_s
        assert command({"tune": {"visual_delay_s": 0.5}}).status_code == 200  # back to this console's value
        view.refresh_choices()
        assert view.visual.value == 0.5 and view.profile.value != "visual-delayed"


# ------------------------------------------------------------------ 2. deleting a child that plays
def test_deleting_a_child_with_a_live_session_is_a_409_and_the_session_goes_on(app, ana):
    assert ana.post("/api/children", json={"code": "C-7", "nickname": "Kit"}).status_code in (200, 201)
    started = ana.post("/api/sessions", json={"child": "C-7", "level": "reach-the-star"}).json()
    refused = ana.delete("/api/children/C-7")
    assert refused.status_code == 409 and "live session" in refused.json()["detail"]
    assert ana.post(f"/api/sessions/{started['id']}/commands", json={"go": True}).status_code == 200
    assert ana.post(f"/api/sessions/{started['id']}/end").status_code == 200
    assert ana.delete("/api/children/C-7").status_code == 200
    assert ana.get("/api/children/C-7").status_code == 404


def test_a_command_whose_record_cannot_be_written_changes_nothing_and_end_all_goes_on(database_url):
    """A session whose record was deleted under it: its command is refused (NotRecorded), the
    session is as it was, the store is not flagged for it, and ending every session goes on."""
    store = Store(database_url)
    writer = RecordWriter(store)
    level, profile = builtin_level("reach-the-star"), builtin_profile("typical")

    async def run() -> None:
        live_sessions = LiveSessions(engine_workers=0)
        live_sessions.open(writer)
        try:
            broken_id = store.start_session(level, profile, 0, child_code="C-1").session_id
            broken = await live_sessions.start(level, profile, session_id=broken_id)
            good_id = store.start_session(level, profile, 0).session_id
            good = await live_sessions.start(level, profile, session_id=good_id)
            store.delete_child("C-1")  # the child and the broken session's record are gone
            for command in ({"go": True}, {"go": True}):  # the first one taken back, the second fails alike
                with pytest.raises(NotRecorded):
                    await live_sessions.command(broken, command)
            assert (await live_sessions.ask(broken, "snapshot"))["state"] == "ready"  # taken back
            assert live_sessions.condition.ok  # one session's missing record is not the store's fault
            assert (await live_sessions.command(good, {"go": True}))[0]["type"] == "started"
            assert await live_sessions.end_all() == 2
            assert live_sessions.all() == [] and live_sessions.by_code(good.code) is None
        finally:
            await live_sessions.close()

    try:
        asyncio.run(run())
        assert writer.close()
        assert store.show_session(good_id := max(r["id"] for r in store.list_sessions()))["state"] == "finished"
    finally:
        store.close()


# ------------------------------------------------------------------ 3. a session whose step raised
def test_a_session_whose_step_raised_is_dropped_by_id_and_code_and_ended(database_url):
    store = Store(database_url)
    writer = RecordWriter(store)
    level, profile = builtin_level("reach-the-star"), builtin_profile("typical")

    async def run() -> int:
        live_sessions = LiveSessions(engine_workers=0)  # the worker as a thread: its games are reachable
        live_sessions.open(writer)
        try:
            session_id = store.start_session(level, profile, 0).session_id
            live = await live_sessions.start(level, profile, session_id=session_id)
            await live_sessions.command(live, {"go": True})
            game = live.shard.engine.games[session_id]

            def boom() -> None:
                raise RuntimeError("broken step")

            game.session.step = boom
            await asyncio.sleep(0.3)
            assert live_sessions.get(live.id) is None and live_sessions.by_code(live.code) is None
            assert live.closed and game.session.closed
            return session_id
        finally:
            await live_sessions.close()

    try:
        session_id = asyncio.run(run())
        assert writer.close()
        assert store.show_session(session_id)["state"] == "finished"
    finally:
        store.close()


# ------------------------------------------------------------------ 4. deep JSON on a socket
def test_deeply_nested_json_gets_an_error_frame_and_the_stream_goes_on(tmp_path):
    url = f"sqlite:///{tmp_path / 'ws.db'}"
    add_therapist(url, "ana")
    with live_server(url) as server:
        client = server.login("ana")
        started = client.post("/api/sessions", json={"level": "reach-the-star"}).json()
        with connect(f"{server.ws_url}/ws/play/{started['code']}") as ws:
            assert json.loads(ws.recv(timeout=5))["type"] == "hello"
            ws.send("[" * 2000 + "]" * 2000)
            replies = []
            while not any(m["type"] == "error" for m in replies):
                message = json.loads(ws.recv(timeout=5))
                if message["type"] != "frame":
                    replies.append(message)
            assert "nested" in replies[-1]["error"]
            ws.send(json.dumps({"ref": 1, "command": {"go": True}}))
            while True:
                message = json.loads(ws.recv(timeout=5))
                if message["type"] == "ack":
                    assert message["ref"] == 1
                    break
        client.close()


# ------------------------------------------------------------------ 5. huge ids
@pytest.mark.parametrize("method,path", [
    ("get", "/api/sessions/{id}"),
    ("get", "/api/sessions/{id}/export"),
    ("post", "/api/sessions/{id}/end"),
    ("get", "/api/sessions/{id}/summary.png"),
])
@pytest.mark.parametrize("session_id", ["99999999999999999999", "0", "-1"])
def test_out_of_range_session_ids_are_a_422_naming_the_parameter(ana, method, path, session_id):
    response = getattr(ana, method)(path.format(id=session_id))
    assert response.status_code == 422, response.text
    assert response.json()["error"].startswith("session_id: ")


def test_a_huge_session_in_a_compare_body_is_a_422(ana):
    response = ana.post("/api/compare", json={"session": 99999999999999999999, "profile_a": "typical", "profile_b": "typical"})
    assert response.status_code == 422, response.text
    assert response.json()["error"].startswith("session")


# ------------------------------------------------------------------ 7. a refused start
def test_a_start_refused_at_the_last_moment_leaves_no_running_record(app, ana, monkeypatch):
    live_sessions = app.state.live

    async def refuse(*args, **kwargs):
        raise Refused("this server already runs 1 live sessions (its limit); end one first", status=503)

    monkeypatch.setattr(live_sessions, "start", refuse)
    response = ana.post("/api/sessions", json={"level": "reach-the-star"})
    assert response.status_code == 503
    store = app.state.store
    assert [row["state"] for row in store.list_sessions()] in ([], ["interrupted"])
    assert all(row["state"] != "running" for row in store.list_sessions())


def test_the_console_says_why_a_command_was_not_done_and_a_redraw_does_not_wipe_it(database_url):
    """A review found the console silent: errors were overwritten by the next frame's state line,
    layout refusals cleared it, and its commands skipped the session's budget. Now each says why
    in its own line, kept until the next command."""
    with console_on_a_session(database_url) as (client, started, view):
        view._command({"place": {"kind": "box", "x": 0.0, "y": 0.0}})  # on the robot's start
        view.wait_idle()
        assert view.notice.content.startswith("*not done: box at (0, 0)") and "robot's start" in view.notice.content
        view.refresh_choices()
        view.draw()
        assert "robot's start" in view.notice.content  # the state line is another element
        view._command({"tune": {"visual_delay_s": 9.0}})
        view.wait_idle()
        assert "must lie in 0..3" in view.notice.content
        live = client.app.state.live.get(started["id"])
        live.budget.tokens, live.budget.rate = 0.0, 0.0  # the session's budget spent (by its sockets, say)
        view._command({"go": True})
        view.wait_idle()
        assert "too many commands" in view.notice.content
        assert ask(client, started["id"], "snapshot")["state"] == "ready"  # not done
        live.budget.rate = 20.0
        time.sleep(0.1)
        view._command({"go": True})
        view.wait_idle()
        assert view.notice.content == "" and ask(client, started["id"], "snapshot")["state"] == "running"


def test_a_custom_profile_shows_as_custom_and_a_built_in_can_be_chosen_from_it(database_url):
    with console_on_a_session(database_url, profile={**builtin_profile("typical").model_dump(mode="json"), "name": "slow", "visual_delay_s": 2.0}) as (client, started, view):
        assert view.profile.value == "(custom)" and view.visual.value == 2.0
        view.profile.value = "typical"  # the list showed "typical" before: choosing it sent nothing
        view.wait_idle()
        assert ask(client, started["id"], "describe")["profile"]["name"] == "typical"


def test_the_console_says_when_the_session_shown_has_ended(database_url):
    with console_on_a_session(database_url) as (client, started, view):
        assert client.post(f"/api/sessions/{started['id']}/end").status_code == 200
        deadline = time.monotonic() + 10
        while client.app.state.live.get(started["id"]) is not None and time.monotonic() < deadline:
            time.sleep(0.05)
        view.refresh_choices()
        assert view.current is None and f"session #{started['id']} has ended" in view.status.content
        # its plots and its body's title went with it (they kept its last data beside "no live session")
        assert not view.plot.visible and view.title.content.endswith("no live session")


def test_a_slow_command_and_a_moved_slider_never_crowd_out_stop(database_url):
    """A review paused the engine worker while a slider was due: the redraw loop queued a flush
    every round, filled the console's 8 places, and the therapist's Stop was dropped. At most
    one flush waits, and it takes no command's place."""
    import threading

    with console_on_a_session(database_url) as (client, started, view):
        view._command({"go": True})
        view.wait_idle()
        held = threading.Event()
        view.submit(held.wait)  # the one in flight, slow
        view.visual.value = 1.0
        time.sleep(0.3)
        for _ in range(40):  # the redraw loop, 20 times a second for 2 s
            assert view.tunes_due()
            view.submit_flush()
        view._command({"stop": True})
        assert "too many" not in view.notice.content
        held.set()
        view.wait_idle()
        assert ask(client, started["id"], "snapshot")["state"] == "stopped"
        assert ask(client, started["id"], "describe")["profile"]["visual_delay_s"] == 1.0


def test_a_write_whose_waiter_gave_up_is_written_and_the_writer_goes_on(tmp_path):
    """A second Ctrl-C cancels what the server was awaiting, a write's future among them: the
    writer then set a cancelled future's result and its thread died with a traceback (a fresh
    clone's make test caught it). The write is still made, nobody is told, the writer goes on."""
    import sqlite3
    import threading

    from game.session import Event
    from game.store.writer import EventWrite

    database = tmp_path / "writer.db"  # SQLite: another connection holds it
    store = Store(f"sqlite:///{database}")
    writer = RecordWriter(store)
    crashes: list = []
    before, threading.excepthook = threading.excepthook, lambda args: crashes.append(args)
    try:
        session_id = store.start_session(builtin_level("reach-the-star"), builtin_profile("typical"), 0).session_id
        holder = sqlite3.connect(database, timeout=5, isolation_level=None)
        holder.execute("BEGIN EXCLUSIVE")  # the write waits
        future = writer.submit([EventWrite(session_id, Event(seq=1, step=0, t=0.0, type="note", data={}))])
        time.sleep(0.3)
        assert future.cancel()  # the waiter gives up
        holder.execute("COMMIT")
        holder.close()
        later = writer.submit([EventWrite(session_id, Event(seq=2, step=0, t=0.0, type="note", data={}))])
        later.result(timeout=10)  # the writer went on
        assert [e["seq"] for e in store.show_session(session_id)["events"]][-2:] == [1, 2]
        assert crashes == []
    finally:
        threading.excepthook = before
        writer.close()
