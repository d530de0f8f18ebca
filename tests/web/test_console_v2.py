"""The viser console, against a real server: Enter in the token box unlocks it; it opens on the
session watched on the therapist's page, else the newest; its list shows each session's state
and profile."""

from __future__ import annotations

import time

import pytest
from websockets.sync.client import connect

from app.web.bench import free_port
from app.web.live import LiveSession
from app.web.viser_console import ConsoleView
from browser_support import browser_page, needs_chromium
from support import add_therapist, live_server, wait_until

owner_watched_at_landed = pytest.mark.skipif(
    "owner_watched_at" not in getattr(LiveSession, "__dataclass_fields__", {}),
    reason="app/web/live.py does not record LiveSession.owner_watched_at yet",
)


@pytest.fixture
def database(tmp_path):
    url = f"sqlite:///{tmp_path / 'console.db'}"
    add_therapist(url, "ana")
    return url


until = wait_until


def open_console(page, url: str) -> None:
    page.goto(url)
    page.wait_for_selector("text=Access token", timeout=30_000)


def token_box(page):
    return page.get_by_role("textbox")  # the locked screen's one text box (a multi-line one)


def unlock(page, console, session: dict) -> ConsoleView:
    """Open ``session``'s console in ``page``, enter its token; the unlocked view, once it
    shows a session (the console's next round)."""
    open_console(page, session["viser_url"])
    box = token_box(page)
    box.fill(session["viser_token"])
    box.press("Enter")
    until(lambda: len(console.views) == 1, what="the console unlocked")
    view = next(iter(console.views.values()))
    until(lambda: view.current is not None, what="a session shown")
    return view


@needs_chromium
def test_enter_in_the_token_box_unlocks_and_a_wrong_token_counts_as_a_try(database):
    with live_server(database, viser_port=free_port(), engine_workers=0) as server, browser_page() as page:
        session = server.login("ana").post("/api/sessions", json={"level": "reach-the-star"}).json()
        console = server.app.state.console
        open_console(page, session["viser_url"])
        box = token_box(page)
        box.fill("not-the-token")
        box.press("Enter")
        page.wait_for_selector("text=wrong token (1 of 5)")
        assert console.views == {}
        until(lambda: box.input_value() == "not-the-token", what="the line break taken out of the box")
        # typed key by key and Enter at once (no pause): no key is lost on the way
        box.fill("")
        box.press_sequentially(session["viser_token"])
        box.press("Enter")
        until(lambda: len(console.views) == 1, what="the console unlocked")
        view = next(iter(console.views.values()))
        until(lambda: view.current is not None, what="a session shown")  # (the console's next round)
        assert view.owner == "ana" and view.current.id == session["id"]
        page.get_by_label("Live session").wait_for()
        assert session["code"] not in page.inner_text("body")


@needs_chromium
@owner_watched_at_landed
def test_console_opens_on_the_session_watched_on_the_therapists_page_and_lists_state_and_profile(database):
    with live_server(database, viser_port=free_port(), engine_workers=0) as server, browser_page() as page:
        client = server.login("ana")
        watched = client.post("/api/sessions", json={"level": "reach-the-star", "profile": "proprio-delayed"}).json()
        middle = client.post("/api/sessions", json={"level": "free-play"}).json()
        newest = client.post("/api/sessions", json={"level": "around-the-block"}).json()
        assert client.post(f"/api/sessions/{newest['id']}/commands", json={"go": True}).status_code == 200
        console = server.app.state.console
        cookie = f"bindbot_session={client.cookies['bindbot_session']}"
        # the therapist's page watches the oldest one: its owner socket
        with connect(f"{server.ws_url}/ws/sessions/{watched['id']}", additional_headers={"Cookie": cookie}) as owner:
            owner.recv(timeout=10)
            view = unlock(page, console, watched)
            assert view.current.id == watched["id"]
            shown = page.get_by_label("Live session")
            until(lambda: shown.input_value().startswith(f"#{watched['id']} "), what="the watched session shown")
            assert "ready" in shown.input_value() and "proprio-delayed" in shown.input_value()
            # the list, newest first: each session's state and profile
            until(lambda: any("running" in o for o in view.choose.options), what="the newest one's state")
            assert list(view.choose.options) == [
                f"#{newest['id']} around-the-block · running · typical",
                f"#{middle['id']} free-play · ready · typical",
                f"#{watched['id']} reach-the-star · ready · proprio-delayed",
            ]
            shown.click()
            options = page.get_by_role("option")
            options.first.wait_for()
            assert [o.strip() for o in options.all_inner_texts()] == list(view.choose.options)
            for started in (watched, middle, newest):
                assert started["code"] not in page.inner_text("body")


def test_console_opens_on_the_newest_session_keeps_a_choice_and_moves_on_when_its_session_ends(database):
    """Chosen by the rule (``ConsoleView.preferred``) whether or not live.py records
    ``owner_watched_at`` (read with getattr): set here by hand."""
    with live_server(database, viser_port=free_port(), engine_workers=0) as server:
        client = server.login("ana")
        first, second, third = (client.post("/api/sessions", json={"level": "free-play"}).json() for _ in range(3))
        console, live = server.app.state.console, server.app.state.live
        view = ConsoleView(console, console.server, "ana")  # (the server stands in for a client)
        view.refresh_choices()
        assert view.current.id == third["id"]  # nothing watched: the newest
        assert view.choose.value == f"#{third['id']} free-play · ready · typical"
        # the therapist's page watches the first one: a console opened now opens on it ...
        live.get(first["id"]).owner_watched_at = time.monotonic()
        other = ConsoleView(console, console.server, "ana")
        other.refresh_choices()
        assert other.current.id == first["id"]
        # ... and one already open stays where it is
        view.refresh_choices()
        assert view.current.id == third["id"]
        # a session chosen in the list is shown from the next round on
        view.choose.value = f"#{second['id']} free-play · ready · typical"
        view.refresh_choices()
        assert view.current.id == second["id"] and view.choose.value.startswith(f"#{second['id']} ")
        # its state follows the session
        assert client.post(f"/api/sessions/{second['id']}/commands", json={"go": True}).status_code == 200

        def running() -> bool:
            view.refresh_choices()
            return view.choose.value == f"#{second['id']} free-play · running · typical"

        until(running, what="the list showing the session running")
        # the session shown ends: the console goes to the watched one
        assert client.post(f"/api/sessions/{second['id']}/end").status_code == 200
        until(lambda: live.get(second["id"]) is None, what="the session gone")
        view.refresh_choices()
        assert view.current.id == first["id"]
        assert all(not option.startswith(f"#{second['id']} ") for option in view.choose.options)


@needs_chromium
def test_twenty_arrow_presses_on_a_consoles_slider_record_one_change_ending_where_it_rests(database, caplog):
    """The Visual delay slider in a real console, 20 ArrowRight presses 60 ms apart: the session
    ends at 1.0 s (20 steps of 0.05 s), recorded as one change, not one per press."""
    import logging

    caplog.set_level(logging.DEBUG, logger="app.web.viser_console")  # the sliders the server moved, said on failure
    with live_server(database, viser_port=free_port(), engine_workers=0) as server, browser_page() as page:
        client = server.login("ana")
        session = client.post("/api/sessions", json={"level": "free-play"}).json()
        view = unlock(page, server.app.state.console, session)
        slider = page.get_by_role("slider").first
        slider.wait_for()
        slider.focus()
        # the presses are timed in the page (60 ms apart: past viser's 50 ms send throttle, inside
        # the console's 250 ms settle), not by round trips from here, which a loaded machine stretches
        gaps = page.evaluate("""async () => {
            const thumb = document.activeElement, gaps = [];
            let last = performance.now();
            for (let k = 0; k < 20; k++) {
                for (const type of ["keydown", "keyup"])
                    thumb.dispatchEvent(new KeyboardEvent(type, { key: "ArrowRight", code: "ArrowRight", bubbles: true }));
                await new Promise((resolve) => setTimeout(resolve, 60));
                const now = performance.now(); gaps.push(now - last); last = now;
            }
            return gaps;
        }""")

        def visual() -> float:
            return server.ask(session["id"], "describe")["profile"]["visual_delay_s"]

        try:
            until(lambda: visual() == 1.0, what="the delay at where the slider rests")
        except AssertionError:
            shown = page.get_by_role("slider").first.get_attribute("aria-valuenow")
            moved = [r.getMessage() for r in caplog.records if "moved from" in r.getMessage()]
            raise AssertionError(f"the session's delay is {visual()}, the slider shows {shown}; gaps {[round(g) for g in gaps]}; moved by the server: {moved}") from None
        page.wait_for_timeout(1000)  # nothing more comes
        events = client.get(f"/api/sessions/{session['id']}").json()["events"]
        changes = [e for e in events if e["type"] == "profile_changed"]
        # one, and one more for each gap the page itself stretched past the settle
        allowed = 1 + sum(gap > 250 for gap in gaps)
        assert 1 <= len(changes) <= allowed, ([c["settings"]["visual_delay_s"] for c in changes], gaps)
        assert changes[-1]["settings"]["visual_delay_s"] == 1.0 and visual() == 1.0
