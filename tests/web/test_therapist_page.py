"""The therapist's page in a real browser (Playwright + Debian's Chromium, headless) against a
real server: the review's defects, each fixed and kept fixed (errors said beside their control,
the child kept after Start, "custom (from ...)" after a live change, the ghost when watching,
an ended session greyed with every event shown once, pictures in place, the nickname hint, one-line
slider labels), the play settings built from their declarations and changed live, a two-level
session plan from start to summary, the controls' size on a touch tablet (44 px), no sideways
scrolling on a phone, a login lapsed by a server restart, the delay sliders under the keyboard,
and axe-core.
Screenshots: screenshot-therapist.png and screenshot-therapist-tablet.png (SHOTS)."""

from __future__ import annotations

import math
import re
import time

import pytest

from axe import assert_accessible
from browser_support import SHOTS, browser_page, needs_chromium
from app.web.main import Settings
from support import PASSWORD, CutProxy, LiveServer, add_therapist, live_server

pytestmark = needs_chromium

AHEAD = {  # a star straight ahead, close: reached in a few seconds
    "name": "straight-ahead",
    "title": "Straight ahead",
    "arena": {"xmin": -0.5, "xmax": 0.5, "ymin": -0.5, "ymax": 0.5},
    "start": {"x": -0.3, "y": 0.0, "heading_deg": 0.0},
    "items": [{"kind": "target", "x": 0.0, "y": 0.0}],
}
AHEAD_TOO = {**AHEAD, "name": "straight-ahead-too", "title": "Straight ahead too", "items": [{"kind": "target", "x": 0.05, "y": 0.0}]}
# what a reply must never show a person: validators' and regular expressions' words
JARGON = re.compile(r"should match pattern|String should|Input should|\^\[|A-Za-z|value_error|body\.|pydantic|Field required")


@pytest.fixture
def database(tmp_path):
    url = f"sqlite:///{tmp_path / 'therapist.db'}"
    add_therapist(url, "ana")
    return url


def tablet_page(width: int = 1024, height: int = 768):
    """A touch tablet in landscape."""
    return browser_page(width, height, mobile=True)


def log_in(page, server, base: str | None = None) -> None:
    page.goto(f"{base or server.url}/therapist")
    page.fill("#username", "ana")
    page.fill("#password", PASSWORD)
    page.click("#login button")
    page.wait_for_selector("#app:not([hidden])")
    page.wait_for_selector("#start-settings-controls [data-setting]")  # built from /api/play-settings


def start_on_page(page, level: str = "free-play", **choose) -> int:
    """Start a session from the page's form; its id once the live panel has frames."""
    page.select_option("#start-level", level)
    for selector, value in choose.items():
        page.select_option(f"#start-{selector}", value)
    page.click("#start-go")
    page.wait_for_function("window.bindbot.frame !== null && window.bindbot.frame.session === window.bindbot.live.id")
    return page.evaluate("window.bindbot.live.id")


def error_beside(page, control: str) -> str:
    """The error shown beside a control: its field's error span."""
    locator = page.locator(f"{control} ~ .field-error, .field:has({control}) > .field-error").first
    locator.wait_for()
    return locator.inner_text()


def shown_events(page) -> list[int]:
    return page.evaluate("[...document.querySelectorAll('#live-events li')].map(li => Number(li.dataset.seq))")


def settled_events(page, quiet_ms: int = 600, timeout_s: float = 10.0) -> list[int]:
    """The events shown once no new one has arrived for ``quiet_ms`` (a loaded machine can
    deliver a command's last event a frame or two after its first)."""
    deadline = time.monotonic() + timeout_s
    seen = shown_events(page)
    while time.monotonic() < deadline:
        page.wait_for_timeout(quiet_ms)
        now = shown_events(page)
        if now == seen:
            return now
        seen = now
    return seen


CONTROLS_TOO_SMALL = """() => [...document.querySelectorAll('button, input, select, textarea, a[href], summary, [role=button]')]
  .filter(e => { const r = e.getBoundingClientRect(), s = getComputedStyle(e);
                 return r.width > 0 && r.height > 0 && s.visibility !== 'hidden' && !e.closest('[hidden]'); })
  .map(e => ({ what: e.outerHTML.slice(0, 90), width: e.getBoundingClientRect().width, height: e.getBoundingClientRect().height }))
  .filter(c => c.height < 44 || c.width < 44)"""
VISIBLE_CONTROLS = """() => [...document.querySelectorAll('button, input, select, textarea, a[href], summary, [role=button]')]
  .filter(e => { const r = e.getBoundingClientRect(); return r.width > 0 && r.height > 0 && !e.closest('[hidden]'); }).length"""


def test_logged_out_page_is_accessible_and_says_a_wrong_password_beside_the_button(database):
    with live_server(database) as server, browser_page(1280, 900) as page:
        page.goto(f"{server.url}/therapist")
        page.wait_for_selector("#login-box:not([hidden])")
        assert_accessible(page)
        page.fill("#username", "ana")
        page.fill("#password", "wrong password")
        page.click("#login button")
        page.wait_for_selector("#login-error:has-text('wrong')")
        page.wait_for_timeout(2500)  # a wrong password is not a lapsed login: the page stays, the message too
        assert "wrong" in page.inner_text("#login-error").lower() and page.input_value("#username") == "ana"
        assert not JARGON.search(page.inner_text("#login-error"))
        button, error = page.locator("#login button").bounding_box(), page.locator("#login-error").bounding_box()
        assert 0 <= error["y"] - (button["y"] + button["height"]) < 40 and abs(error["x"] - button["x"]) < 40  # just under it


def test_the_child_form_hints_at_the_nickname_and_says_errors_readably_beside_their_field(database):
    with live_server(database) as server, browser_page(1280, 900) as page:
        log_in(page, server)
        hint = page.locator("#child-nickname-hint")
        assert hint.is_visible() and "real name" in hint.inner_text()
        assert "child-nickname-hint" in page.get_attribute("#child-nickname", "aria-describedby")
        nickname, below = page.locator("#child-nickname").bounding_box(), hint.bounding_box()
        assert 0 <= below["y"] - (nickname["y"] + nickname["height"]) < 20  # by the field
        # a code the server refuses: a sentence beside the code field, not the validator's pattern
        page.fill("#child-code", "bad code!")
        page.click("#add-child-go")
        message = error_beside(page, "#child-code")
        assert message and not JARGON.search(message), message
        assert page.get_attribute("#child-code", "aria-invalid") == "true"
        assert page.inner_text("#child-error") == ""  # said beside the field, not twice
        # a code taken already: the same place
        page.fill("#child-code", "C-0042")
        page.fill("#child-nickname", "Sky")
        page.click("#add-child-go")
        page.wait_for_selector("#children td:has-text('C-0042')")
        assert page.locator("#child-code-fielderror").count() == 0 and page.get_attribute("#child-code", "aria-invalid") is None
        page.fill("#child-code", "C-0042")
        page.click("#add-child-go")
        page.wait_for_selector(".field:has(#child-code) > .field-error, #child-error:not(:empty)")
        taken = page.inner_text(".field:has(#child-code)") + page.inner_text("#child-error")
        assert "C-0042" in taken and not JARGON.search(taken), taken
        # a bad attempt length at Start: beside that field
        page.fill("#start-attempt", "900")
        page.click("#start-go")
        message = error_beside(page, "#start-attempt")
        assert "600" in message and not JARGON.search(message), message
        assert page.locator("#live").is_hidden()


def test_start_keeps_the_child_and_a_live_change_is_custom_in_the_state_line_events_and_history(database):
    with live_server(database) as server, browser_page(1280, 1000) as page:
        client = server.login("ana")
        client.post("/api/children", json={"code": "C-0042", "nickname": "Sky"})
        log_in(page, server)
        # the play settings are the server's declarations, one control each
        declared = client.get("/api/play-settings").json()
        built = page.evaluate("[...document.querySelectorAll('#start-settings-controls [data-setting]')].map(e => e.dataset.setting)")
        assert built == [d["name"] for d in declared]
        for d in declared:
            control = page.locator(f"#start-set-{d['name']}")
            if d["kind"] == "bool":
                assert control.get_attribute("type") == "checkbox" and control.is_checked() == d["default"]
            elif d["kind"] == "choice":
                assert page.eval_on_selector(f"#start-set-{d['name']}", "s => [...s.options].map(o => o.value)") == d["choices"]
            else:
                assert float(control.get_attribute("min")) == d["min"] and float(control.get_attribute("max")) == d["max"]
        page.uncheck("#start-set-sound")
        page.select_option("#start-set-fan", "clear")
        page.select_option("#start-child", "C-0042")
        assert page.input_value("#start-attempt") == "45"  # a built-in level's attempt
        page.fill("#start-attempt", "20")
        session = start_on_page(page, "reach-the-star", profile="typical")
        assert page.input_value("#start-child") == "C-0042"  # the form keeps its child
        live = client.get("/api/sessions/live").json()[0]
        assert live["id"] == session and live["attempt_s"] == 20 and live["child"] == "C-0042"
        assert live["settings"]["sound"] is False and live["settings"]["fan"] == "clear"
        assert page.is_checked("#live-set-sound") is False and page.input_value("#live-set-fan") == "clear"
        # the slider labels stay on one line each
        for slider in ("vd", "pd", "win"):
            label = page.locator(f"label[for='{slider}']").bounding_box()
            assert label["height"] < 30, (slider, label)
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        left = int(page.inner_text("#live-left").split()[0])
        assert 0 < left <= 20
        # a live delay change: "custom (from typical)" in the state line and the events
        page.locator("#win").fill("1")  # a slider: fires input and change
        page.wait_for_function("document.getElementById('live-profile').textContent === 'custom (from typical)'")
        page.wait_for_function("document.getElementById('live-events').textContent.includes('custom (from typical)')")
        assert server.ask(session, "describe")["profile"]["window_s"] == 1.0
        # and the history's row of the live session, without a reload
        page.wait_for_selector(f"#history tr[data-session='{session}']:has-text('custom (from typical)')")
        # a play setting changed live: sent to the server, kept by the page
        page.select_option("#live-set-fan", "off")
        page.wait_for_function(f"fetch('/api/sessions/live').then(r => r.json()).then(l => l[0].settings.fan === 'off')")
        assert client.get(f"/api/play/{live['code']}").json()["settings"]["fan"] == "off"
        assert_accessible(page)  # logged in, watching a live session
        page.screenshot(path=str(SHOTS / "screenshot-therapist.png"), full_page=True)
        # a bad live value: the server's sentence beside that control, nothing changed
        page.fill("#live-set-idle_s", "5")
        page.dispatch_event("#live-set-idle_s", "change")
        message = error_beside(page, "#live-set-idle_s")
        assert "10" in message and not JARGON.search(message), message
        assert client.get("/api/sessions/live").json()[0]["settings"]["idle_s"] == 120
        assert not message.startswith("idle_s")  # the field's name is the label beside it
        # the history says so too, after the end
        page.click("#live-end")
        page.wait_for_selector("#live-ended:not([hidden])")
        page.wait_for_selector(f"#history tr[data-session='{session}'] td.state:has-text('finished')")
        assert page.inner_text(f"#history tr[data-session='{session}'] td.profile") == "custom (from typical)"


def test_watching_a_session_with_a_ghost_shows_its_ghost(database):
    with live_server(database) as server, browser_page(1280, 900) as page:
        client = server.login("ana")
        started = client.post("/api/sessions", json={"level": "around-the-block", "ghost": "proprio-delayed"}).json()
        log_in(page, server)
        page.click(f"#history button[data-watch='{started['id']}']")
        page.wait_for_function(f"window.bindbot.frame && window.bindbot.frame.session === {started['id']}")
        assert page.input_value("#live-ghost") == "proprio-delayed"
        # and a ghost removed elsewhere is seen as removed
        client.put(f"/api/sessions/{started['id']}/ghost", json={"profile": None})
        page.wait_for_function("document.getElementById('live-ghost').value === ''")


def test_an_ended_session_greys_its_controls_and_shows_each_event_once_also_after_reconnects(database):
    with live_server(database) as server, browser_page(1280, 900) as page:
        log_in(page, server)
        start_on_page(page, "reach-the-star")
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.click("#live-stop")
        page.wait_for_function("document.querySelectorAll('#live-events li').length >= 2")
        before = settled_events(page)
        assert len(before) == len(set(before))
        # the socket drops: the page reconnects (a new hello, frames again) and adds nothing twice
        hellos = page.evaluate("window.bindbot.hellos")
        page.evaluate("window.bindbot.link.socket.close()")
        page.wait_for_function(f"window.bindbot.hellos > {hellos}", timeout=15_000)
        after = settled_events(page)
        assert sorted(after) == sorted(before)
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.click("#live-end")
        page.wait_for_selector("#live-ended:not([hidden])")
        assert page.inner_text("#live-state") == "ended"
        assert page.evaluate("document.getElementById('live-controls').disabled")
        for control in ("#live-go", "#live-stop", "#live-reset", "#live-end", "#live-profile-select", "#live-ghost", "#vd", "#live-set-fan"):
            assert page.locator(control).is_disabled(), control
        assert float(page.eval_on_selector("#live-controls", "e => getComputedStyle(e).opacity")) < 1  # greyed
        page.wait_for_timeout(2500)  # long enough for any reconnect
        final = settled_events(page)
        # every event once, the earlier ones kept, and the second go's "started". Not "+ 2": the
        # list does not show "ended" (it is in the record; the page stops at "closed"), and the
        # attempt's one "response" (~0.13 s of driving) falls before or after the first stop
        # depending on how fast the stop gets through (4 against 3 + 2 on a loaded machine)
        texts = page.evaluate("[...document.querySelectorAll('#live-events li')].map(li => li.textContent)")
        assert len(final) == len(set(final)) and set(before) < set(final), (before, final)
        assert sum(" s Go (attempt" in text for text in texts) == 2, texts
        assert "not connected" not in page.inner_text("#live")
        assert page.evaluate("window.bindbot.link.stopped")


def test_a_session_nobody_plays_ends_itself_and_the_page_says_why(database):
    with live_server(database) as server, browser_page(1280, 900) as page:
        log_in(page, server)
        page.fill("#start-set-idle_s", "10")  # the shortest idle time the declarations allow
        session = start_on_page(page, "reach-the-star")
        assert server.app.state.live.get(session).settings.idle_s == 10
        page.wait_for_selector("#live-ended:not([hidden])", timeout=40_000)
        assert "nobody played" in page.inner_text("#live-ended")
        assert page.locator("#live-go").is_disabled() and page.inner_text("#live-state") == "ended"
        page.wait_for_selector(f"#history tr[data-session='{session}'] td.state:has-text('abandoned')")


def test_deleting_a_child_with_a_live_session_says_why_beside_delete_and_offers_to_end_it(database):
    with live_server(database) as server, browser_page(1280, 900) as page:
        client = server.login("ana")
        client.post("/api/children", json={"code": "C-0007", "nickname": "Bo"})
        log_in(page, server)
        session = start_on_page(page, "free-play", child="C-0007")
        page.on("dialog", lambda dialog: dialog.accept())
        row = "#children tr[data-child='C-0007']"
        page.click(f"{row} button[data-delete]")
        message = page.locator(f"{row} .row-error")
        message.wait_for()
        page.wait_for_selector(f"{row} .row-error button.end-for-delete")
        assert "live session" in message.inner_text() and not JARGON.search(message.inner_text())
        delete, said = page.locator(f"{row} button[data-delete]").bounding_box(), message.bounding_box()
        assert abs(said["y"] - (delete["y"] + delete["height"])) < 40  # beside the Delete control
        page.click(f"{row} button.end-for-delete")
        page.wait_for_selector(f"{row} .row-error:has-text('can be deleted now')")
        page.wait_for_timeout(1000)  # the children's table is rebuilt meanwhile: the line stays
        assert "can be deleted now" in page.inner_text(f"{row} .row-error")
        assert page.inner_text("#live-state") == "ended"  # the page watched it: it shows it ended
        assert server.app.state.live.get(session) is None
        page.click(f"{row} button[data-delete]")
        page.wait_for_selector(row, state="detached")
        assert client.get("/api/children").json() == []


def test_progress_and_summary_pictures_open_in_place_and_progress_leaves_running_sessions_out(database):
    with live_server(database) as server, browser_page(1280, 800) as page:
        client = server.login("ana")
        client.post("/api/children", json={"code": "C-0042", "nickname": "Sky"})
        finished = client.post("/api/sessions", json={"level": "reach-the-star", "child": "C-0042"}).json()
        client.post(f"/api/sessions/{finished['id']}/end")
        running = client.post("/api/sessions", json={"level": "reach-the-star", "child": "C-0042"}).json()
        progress = client.get("/api/children/C-0042/progress").json()
        # the running session counts for nothing (not as a session of 0 stars)
        assert progress["finished"] == 1 and progress["by_level"]["reach-the-star"]["sessions"] == 1, progress
        assert all(row["state"] != "running" or row["id"] == running["id"] for row in progress["sessions"])
        log_in(page, server)
        for opener, title in (("#children button[data-progress='C-0042']", "Progress of C-0042"),
                              (f"#history button[data-picture='{finished['id']}']", f"Session {finished['id']}")):
            page.click(opener)
            page.wait_for_selector("#viewer[open]")
            assert page.inner_text("#viewer-title") == title
            page.wait_for_function("(() => { const i = document.querySelector('#viewer-body img'); return i && i.complete && i.naturalWidth > 0; })()",
                                   timeout=40_000)
            box = page.locator("#viewer-body img").bounding_box()
            assert box["y"] >= 0 and box["y"] + box["height"] <= 800 + 1 and box["height"] > 150  # in view, no scrolling
            page.keyboard.press("Escape")
            page.wait_for_selector("#viewer", state="hidden")
            assert page.evaluate("(selector) => document.activeElement === document.querySelector(selector)", opener)  # focus back


def test_a_two_level_plan_moves_on_to_its_next_level_and_ends_with_its_summary(database):
    with live_server(database) as server, browser_page(1280, 1000) as page:
        client = server.login("ana")
        for level in (AHEAD, AHEAD_TOO):
            assert client.post("/api/levels", json=level).status_code == 201
        log_in(page, server)
        rows = page.locator("#plan-steps li")
        assert rows.count() == 2
        page.click("#plan-add")
        assert rows.count() == 3
        rows.nth(2).locator(".plan-remove").click()
        assert rows.count() == 2
        rows.nth(0).locator(".plan-level").select_option("straight-ahead")
        rows.nth(1).locator(".plan-level").select_option("straight-ahead-too")
        rows.nth(1).locator(".plan-profile").select_option("visual-delayed")
        # a bad row's error stands beside that row's control (the server says plan[1].attempt_s)
        rows.nth(1).locator(".plan-attempt").fill("2")
        page.click("#plan-go")
        page.wait_for_selector("#plan-steps li:nth-child(2) .plan-attempt[aria-invalid='true']")
        assert "5..600" in rows.nth(1).inner_text()
        assert page.locator("#start [aria-invalid='true']").count() == 1  # that one only
        rows.nth(1).locator(".plan-attempt").fill("25")
        page.click("#plan-go")
        page.wait_for_function("window.bindbot.frame !== null && window.bindbot.frame.session === window.bindbot.live.id")
        first = page.evaluate("window.bindbot.live")
        assert first["plan"]["step"] == 1 and first["plan"]["of"] == 2
        assert [s["level"] for s in first["plan"]["steps"]] == ["straight-ahead", "straight-ahead-too"]
        assert first["plan"]["steps"][1]["attempt_s"] == 25 and first["plan"]["steps"][1]["profile"] == "visual-delayed"
        assert "step 1 of 2" in page.inner_text("#live-plan")
        assert page.locator("#live-next").is_visible() and page.locator("#live-next").is_disabled()
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'reached'", timeout=40_000)
        page.wait_for_selector("#live-next:enabled")
        page.click("#live-next")
        # the owner socket's "next": the page watches the plan's next session
        page.wait_for_function(f"window.bindbot.live.id !== {first['id']} && window.bindbot.frame && window.bindbot.frame.session === window.bindbot.live.id",
                               timeout=20_000)
        second = page.evaluate("window.bindbot.live")
        assert second["plan"]["id"] == first["plan"]["id"] and second["plan"]["step"] == 2
        assert page.inner_text("#live-id") == str(second["id"]) and "step 2 of 2" in page.inner_text("#live-plan")
        assert page.locator("#live-ended").is_hidden() and page.locator("#live-go").is_enabled()
        assert page.input_value("#live-profile-select") == "visual-delayed"
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'reached'", timeout=40_000)
        assert page.locator("#live-next").is_disabled()  # the last level, and the page says so
        page.wait_for_selector("#live-plan-note:has-text(\"the plan's last level\")")
        page.click("#live-end")
        summary = page.locator("#live-plan-summary")
        summary.wait_for()
        page.wait_for_selector("#live-plan-summary table")
        plan = client.get(f"/api/plans/{first['plan']['id']}").json()
        assert [s["session_id"] for s in plan["steps"]] == [first["id"], second["id"]]
        assert all(s["outcome"] == "reached" for s in plan["steps"]) and plan["stars"] >= 2
        text = summary.inner_text()
        assert "straight-ahead-too" in text and f"The plan of 2 levels: done, {plan['stars']} stars in all" in text
        assert summary.locator("tbody tr").count() == 2
        # the history lists both steps, and opens the plan's summary in place
        page.wait_for_selector(f"#history tr[data-session='{second['id']}'] button[data-plan]")
        assert "step 1 of 2" in page.inner_text(f"#history tr[data-session='{first['id']}']")
        page.click(f"#history tr[data-session='{first['id']}'] button[data-plan]")
        page.wait_for_selector("#viewer[open] table")
        assert page.locator("#viewer tbody tr").count() == 2
        assert_accessible(page)  # the dialog, the plan's tables


def test_every_control_is_at_least_44_px_each_way_on_a_touch_tablet(database):
    with live_server(database) as server, tablet_page() as page:
        client = server.login("ana")
        client.post("/api/children", json={"code": "C-0042", "nickname": "Sky"})
        page.goto(f"{server.url}/therapist")
        page.wait_for_selector("#login-box:not([hidden])")
        assert page.evaluate("matchMedia('(pointer: coarse)').matches")  # a touch screen
        assert page.evaluate(CONTROLS_TOO_SMALL) == []
        log_in(page, server)
        start_on_page(page, "around-the-block", child="C-0042", ghost="proprio-delayed")
        page.wait_for_selector("#history button[data-watch]")
        assert page.evaluate(VISIBLE_CONTROLS) >= 45  # the check is not empty: the whole page, a live session watched
        too_small = page.evaluate(CONTROLS_TOO_SMALL)
        assert too_small == [], too_small
        assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")  # nothing off the side
        for slider in ("vd", "pd", "win"):  # their labels on one line, also here
            assert page.locator(f"label[for='{slider}']").bounding_box()["height"] < 30, slider
        page.screenshot(path=str(SHOTS / "screenshot-therapist-tablet.png"))
        page.click("#children button[data-progress='C-0042']")
        page.wait_for_selector("#viewer[open]")
        assert page.evaluate(CONTROLS_TOO_SMALL) == []


def test_compare_two_profiles_side_by_side_on_this_sessions_layout(database):
    with live_server(database) as server, browser_page(1280, 1000) as page:
        log_in(page, server)
        session = start_on_page(page, "around-the-block", profile="typical")
        # a profile chosen while it runs: its delays on the sliders
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.select_option("#live-profile-select", "visual-delayed")
        page.wait_for_function("window.bindbot.frame.profile === 'visual-delayed'")
        assert page.input_value("#vd") == "1" and page.inner_text("#live-profile") == "visual-delayed"
        assert server.ask(session, "describe")["profile"]["visual_delay_s"] == 1.0
        assert page.input_value("#compare-level") == f"session:{session}"
        page.select_option("#compare-a", "typical")
        page.select_option("#compare-b", "proprio-delayed")
        page.focus("#compare-seed")
        page.keyboard.press("Enter")  # keyboard usable: Enter submits the form
        page.wait_for_function("window.bindbot.compare !== null", timeout=40_000)
        page.wait_for_selector("#compare-picture img")
        # both measured at one moment (the history above may be rebuilt meanwhile and move them)
        box_a, box_b = page.evaluate("""['a', 'b'].map((k) => { const r = document.getElementById('compare-arena-' + k).getBoundingClientRect();
            return {x: r.x, y: r.y, width: r.width, height: r.height}; })""")
        assert box_a["width"] > 200 and box_a["height"] > 200
        assert abs(box_a["y"] - box_b["y"]) < 2 and box_b["x"] > box_a["x"] + box_a["width"] - 1  # side by side
        outcome_a, outcome_b = page.inner_text("#compare-outcome-a"), page.inner_text("#compare-outcome-b")
        assert "typical" in outcome_a and "reached" in outcome_a and "proprio-delayed" in outcome_b
        assert page.inner_text("#compare-outcome-a .bumps") == "0" and int(page.inner_text("#compare-outcome-b .bumps")) >= 1
        for key in ("a", "b"):  # each arena has its path drawn (the trail colour is on the canvas)
            assert page.evaluate(
                """(id) => { const c = document.getElementById(id), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                   let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] === 0x6c && d[i + 1] === 0x8e && d[i + 2] === 0xbf) n++; return n; }""",
                f"compare-arena-{key}",
            ) > 50
        # the result says what it is of, and goes when one of its inputs changes
        heading = page.inner_text("#compare-of")
        assert f"this session's layout (#{session}), seed 0: typical (A) and proprio-delayed (B)" == heading, heading
        # a bad seed: the server's sentence beside the seed field
        page.fill("#compare-seed", "-3")
        assert page.locator("#compare-result").is_hidden()
        page.click("#compare-go")
        message = error_beside(page, "#compare-seed")
        assert "0 or more" in message and not JARGON.search(message), message  # the validator's words, said plainly
        # a live setting refused shows what is in force again; an empty one is said, not sent as null
        idle = page.locator("#live-set-idle_s")
        idle.fill("5")
        idle.dispatch_event("change")
        assert "10" in error_beside(page, "#live-set-idle_s")
        page.wait_for_function("document.getElementById('live-set-idle_s').value === '120'")
        idle.fill("")
        idle.dispatch_event("change")
        assert "give a number" in error_beside(page, "#live-set-idle_s")
        assert page.evaluate("window.bindbot.live.settings.idle_s") == 120  # nothing was changed


def test_compare_leaves_out_the_toys_each_side_collected_on_the_way(database):
    with live_server(database) as server, browser_page(1280, 1000) as page:
        log_in(page, server)
        page.select_option("#compare-level", "three-toys")
        page.select_option("#compare-a", "typical")
        page.select_option("#compare-b", "typical")
        page.click("#compare-go")
        page.wait_for_function("window.bindbot.compare !== null", timeout=60_000)
        drawn = page.evaluate("window.bindbot.compareViews.map(([view]) => view.frame.items.filter((i) => !i.collected).length)")
        assert drawn == [1, 1]  # three toys: two picked up on the way, the last one where the path ends


# the arm at a table (grasp-the-toy): its start posture (shoulder -10 deg, elbow 145 deg) and colours
ARM_START_ELBOW, ARM_START_PALM = (0.315, -0.056), (0.0818, 0.1778)
SHIRT, SKIN = (0x7F, 0x9C, 0xBB), (0xF5, 0xD7, 0xB9)  # arena.js: COLORS.shirt, COLORS.skin


def test_compare_on_the_arm_draws_each_arm_where_its_path_ends(database):
    """An arm level's comparison: each side's arm is drawn in its posture at the end of its run
    (the server's end joints; here checked against the geometry's own inverse, the elbow towards
    the midline), its palm where the path ends, not in the start posture."""
    from engine.arm.geometry import ArmGeometry

    geometry = ArmGeometry()

    def mid(a, b, k=0.5):
        return (a[0] + k * (b[0] - a[0]), a[1] + k * (b[1] - a[1]))

    def near(colour, expected, tolerance=14):
        return all(abs(c - e) <= tolerance for c, e in zip(colour, expected))

    with live_server(database) as server, browser_page(1280, 1000) as page:
        log_in(page, server)
        page.select_option("#compare-level", "grasp-the-toy")
        page.select_option("#compare-a", "typical")
        page.select_option("#compare-b", "proprio-delayed")
        page.click("#compare-go")
        page.wait_for_function("window.bindbot.compare !== null", timeout=60_000)
        page.wait_for_timeout(200)
        for index, key in enumerate(("a", "b")):
            side = page.evaluate(f"window.bindbot.compare.{key}")
            x, y = side["trajectory"][-1][1:3]
            assert math.dist((x, y), ARM_START_PALM) > 0.2, (key, x, y)  # it reached away from the start
            q1, q2 = geometry.inverse(x, y)
            elbow, palm = geometry.elbow(q1), geometry.hand(q1, q2)
            assert math.dist(palm, (x, y)) < 1e-3
            pose = page.evaluate(f"window.bindbot.compareViews[{index}][0].armPose()")
            assert math.dist(pose["hand"], (x, y)) < 1e-3, (key, pose)
            assert math.dist(pose["elbow"], elbow) < 0.005, (key, pose, elbow)

            def pixel(px, py):
                return tuple(page.evaluate(
                    """([i, x, y]) => { const v = window.bindbot.compareViews[i][0], [px, py] = v.px(x, y);
                         return Array.from(v.ctx.getImageData(Math.round(px), Math.round(py), 1, 1).data.slice(0, 3)); }""",
                    [index, px, py],
                ))

            # drawn at the end: the sleeve, the forearm and the palm where the engine left them
            assert near(pixel(*mid((0.0, 0.0), elbow, 0.6)), SHIRT), (key, "upper arm")
            assert near(pixel(*mid(elbow, palm)), SKIN), (key, "forearm")
            assert near(pixel(*palm), SKIN), (key, "palm")
            # and not in the start posture
            start = {"start upper arm": mid((0.0, 0.0), ARM_START_ELBOW, 0.6), "start forearm": mid(ARM_START_ELBOW, ARM_START_PALM)}
            for name, point in start.items():
                colour = pixel(*point)
                assert not near(colour, SHIRT) and not near(colour, SKIN), (key, name, colour)


def test_the_logged_in_page_runs_under_its_content_security_policy(database):
    """With the CSP enforced, the page watching a live session (settings built, a plan's rows,
    a picture in the dialog) reports no violation."""
    with live_server(database) as server, browser_page(1280, 900, enforce_csp=True) as page:
        violations: list[str] = []
        page.on("console", lambda message: violations.append(message.text) if "Content Security Policy" in message.text else None)
        log_in(page, server)
        page.select_option("#start-level", "reach-the-star")
        page.click("#start-go")
        page.wait_for_selector("#live-bumps:has-text('0')")  # frames arrive
        page.locator("#history button[data-picture]").first.click()
        page.locator("#viewer-body img").wait_for()
        page.wait_for_timeout(500)
        assert violations == []


def test_the_page_has_its_own_icon_and_asks_for_no_favicon(database):
    """<link rel=icon href="data:,"> as the child's page: no /favicon.ico 404 in the console."""
    with live_server(database) as server, browser_page(1280, 900) as page:
        log_in(page, server)
        page.wait_for_timeout(500)
        # the one console error left is the logged-out page's /api/me (401) before the login
        assert [e for e in page.errors if "401" not in e] == [], page.errors
        assert not [url for url in page.requests if "favicon" in url], page.requests
        assert page.get_attribute("link[rel=icon]", "href") == "data:,"


LIVE_CONTROLS = ("#live-go", "#live-stop", "#live-reset", "#live-end", "#live-profile-select", "#live-ghost", "#vd", "#live-set-fan")


def test_a_server_restart_logs_the_page_out_and_it_says_so_plainly(database):
    """Logins live in the server's memory: a restart under a watched, running session logs the
    page out. The server goes away unannounced (a proxy in between is cut, as a crash or the
    network looks) and comes back: the owner socket is refused (4401), and the page says plainly
    that it was logged out because the server restarted, shows the login box, turns the live
    controls off and does not call the session running; never the raw "log in first". Logging in
    again gives the page afresh, its history saying how the session ended."""
    server = LiveServer(Settings(database_url=database)).start()
    proxy = CutProxy(server.port)
    again = None
    try:
        with browser_page(1280, 900) as page:
            log_in(page, server, base=proxy.url)
            session = start_on_page(page, "reach-the-star")
            page.click("#live-go")
            page.wait_for_function("window.bindbot.frame.state === 'running'")
            proxy.cut()
            server.stop()  # its goodbye goes nowhere: the proxy is cut
            again = LiveServer(Settings(database_url=database)).start()
            proxy.target = again.port
            proxy.mend()
            page.wait_for_selector("#login-box:not([hidden])", timeout=20_000)
            lapsed = page.inner_text("#login-lapsed")
            assert "logged out" in lapsed and "server restarted" in lapsed and "Log in again" in lapsed, lapsed
            assert page.input_value("#password") == ""  # the login is not renewed by pressing Log in
            assert page.evaluate("document.getElementById('app').inert && document.getElementById('who').inert")
            page.keyboard.press("Tab")
            page.keyboard.press("Tab")
            page.keyboard.press("Tab")  # name, password, Log in: then nothing behind the box
            assert page.evaluate("!document.getElementById('app').contains(document.activeElement)")
            page.focus("#username")
            page.wait_for_timeout(300)
            assert "log in first" not in page.inner_text("body").lower()
            assert page.inner_text("#live-state") != "running"
            assert page.evaluate("document.getElementById('live-controls').disabled")
            for control in LIVE_CONTROLS:
                assert page.locator(control).is_disabled(), control
            assert page.evaluate("document.activeElement.id") == "username"
            assert_accessible(page)
            page.fill("#username", "ana")
            page.fill("#password", PASSWORD)
            page.click("#login button")
            page.wait_for_selector("#app:not([hidden])")
            page.wait_for_selector("#login-box", state="hidden")
            page.wait_for_selector(f"#history tr[data-session='{session}'] td.state:has-text('finished')")
            assert page.locator("#live").is_hidden()
    finally:
        proxy.cut()
        server.stop()
        if again:
            again.stop()


def test_a_server_stopping_ends_the_watched_session_with_its_reason(database):
    """Ctrl-C on the server: the page watching a running session is told it ended because the
    server is shutting down (not "reconnecting"), and its controls are off."""
    with live_server(database) as server, browser_page(1280, 900) as page:
        log_in(page, server)
        start_on_page(page, "reach-the-star")
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        server.server.should_exit = True  # what Ctrl-C does
        page.wait_for_function("document.getElementById('live-ended').textContent.includes('the server is shutting down')", timeout=15_000)
        assert page.inner_text("#live-state") == "ended" and "Reconnecting" not in page.inner_text("#live")
        for control in LIVE_CONTROLS:
            assert page.locator(control).is_disabled(), control


def test_a_lapsed_login_said_by_the_api_shows_the_login_box_at_once(database):
    """The API answers 401 to a page that was logged in (the login dropped): the page says it
    was logged out and shows the login box, without waiting for a reload."""
    with live_server(database) as server, browser_page(1280, 900) as page:
        log_in(page, server)
        start_on_page(page, "reach-the-star")
        page.context.clear_cookies()
        page.fill("#child-code", "C-0001")
        page.click("#add-child-go")
        page.wait_for_selector("#login-box:not([hidden])", timeout=5_000)
        assert "logged out" in page.inner_text("#login-lapsed")
        assert page.evaluate("document.getElementById('live-controls').disabled")
        assert page.inner_text("#live-state") != "running"


def test_a_delay_slider_held_by_the_keyboard_is_not_moved_back_and_its_tunes_are_coalesced(database):
    """60 ArrowRight presses on "Visual delay" (25 ms apart) while the session runs: the thumb
    only ever moves on (the echoes of earlier tunes do not pull it back), it ends at 3.0 s, the
    engine has 3.0 s, and a few tunes were sent, not 60."""
    with live_server(database) as server, browser_page(1280, 1000) as page:
        log_in(page, server)
        session = start_on_page(page, "reach-the-star", profile="typical")
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        assert page.input_value("#vd") == "0"
        page.focus("#vd")
        values = []
        for _ in range(60):
            page.keyboard.press("ArrowRight")
            page.wait_for_timeout(25)
            values.append(float(page.input_value("#vd")))
        page.wait_for_timeout(1500)
        assert values == sorted(values), values  # never pulled back
        assert page.input_value("#vd") == "3" and page.inner_text("#vd-out") == "3"
        assert server.ask(session, "describe")["profile"]["visual_delay_s"] == 3.0
        page.wait_for_function("[...document.querySelectorAll('#live-events li')].some(li => li.textContent.includes('profile now'))")
        page.wait_for_timeout(500)
        changes = page.evaluate("[...document.querySelectorAll('#live-events li')].filter(li => li.textContent.includes('profile now')).length")
        assert 1 <= changes <= 5, changes
        assert float(page.input_value("#vd")) == 3.0  # and the last echo leaves it there
        assert page.inner_text("#live-error") == ""


def test_a_profile_chosen_after_a_slider_move_is_the_one_that_stands(database):
    """A few presses on a delay slider, then at once a profile from the list: the slider's change
    still waiting to be sent is dropped, so the engine runs that profile, not a custom one."""
    with live_server(database) as server, browser_page(1280, 1000) as page:
        log_in(page, server)
        session = start_on_page(page, "reach-the-star", profile="visual-delayed")
        page.focus("#pd")
        for _ in range(10):
            page.keyboard.press("ArrowRight")
        page.select_option("#live-profile-select", "typical")
        page.wait_for_timeout(1500)
        profile = server.ask(session, "describe")["profile"]
        assert profile["name"] == "typical" and profile["proprio_delay_s"] == 0.0, profile
        assert page.input_value("#pd") == "0"  # the echo of the profile moves the slider back


WIDER_THAN_THE_SCREEN = """(width) => [...document.querySelectorAll('body *')]
  .filter(e => { const r = e.getBoundingClientRect(); return r.width > 0 && r.right > width + 1 && !e.closest('[hidden]')
                 && !(e.parentElement && e.parentElement.closest('.table-box')); })
  .map(e => `${e.tagName.toLowerCase()}#${e.id}.${e.className} ${Math.round(e.getBoundingClientRect().right)}`)"""


@pytest.mark.parametrize("width,height", [(360, 640), (640, 360)])
def test_a_phone_never_scrolls_the_page_sideways(database, width, height):
    """Logged in on a phone (upright and sideways), a child, a history row and a live session
    watched: the document is no wider than the screen (the tables scroll inside their own box,
    the live arena fits its section). Measured against the screen's width: a phone's layout
    viewport (innerWidth) widens to the document."""
    with live_server(database) as server, browser_page(width, height, mobile=True) as page:
        client = server.login("ana")
        client.post("/api/children", json={"code": "C-0042", "nickname": "Sky"})
        long_title = "A level with the longest title a therapist may give it, eighty characters in all"[:80]
        assert client.post("/api/levels", json={**AHEAD, "name": "long-title", "title": long_title}).status_code == 201
        log_in(page, server)
        page.locator("#plan-steps .plan-level").first.select_option("long-title")  # a box that grew with its title widened the page
        start_on_page(page, "around-the-block", child="C-0042", ghost="proprio-delayed")
        page.wait_for_selector("#history button[data-watch]")
        page.wait_for_selector("#children tr[data-child='C-0042']")
        page.wait_for_timeout(300)
        wide = page.evaluate(WIDER_THAN_THE_SCREEN, width)
        assert wide == [], wide
        assert page.evaluate("document.documentElement.scrollWidth") <= width, page.evaluate("document.documentElement.scrollWidth")
        canvas, live = page.locator("#live-arena").bounding_box(), page.locator("#live").bounding_box()
        assert canvas["width"] > 150 and canvas["x"] + canvas["width"] <= live["x"] + live["width"] + 0.5, (canvas, live)
        for table in ("#children", "#history"):  # each table's box scrolls, not the page
            holder = page.locator(f".table-box:has({table})").bounding_box()
            assert holder["x"] + holder["width"] <= width + 0.5, (table, holder)


def test_enter_in_a_plan_row_starts_the_plan_and_unreadable_numbers_are_said_not_defaulted(database):
    """Enter in a plan row's box submitted the form through its first button, the single level's
    Start, and a number box holding "4-" (the browser reads it as empty) started a session on
    the default: now Enter starts the plan, and text that is not a number is said beside its box."""
    with live_server(database) as server, browser_page(1280, 1000) as page:
        client = server.login("ana")
        log_in(page, server)
        for box, typed, good in (("#start-seed", "4-", "0"), ("#start-attempt", "--30", "45")):
            page.fill(box, "")
            page.locator(box).press_sequentially(typed)
            page.click("#start-go")
            assert "not a number" in error_beside(page, box)
            assert client.get("/api/sessions").json() == []  # nothing started
            page.fill(box, good)
        row = page.locator("#plan-steps li").nth(1)
        row.locator(".plan-attempt").fill("")
        row.locator(".plan-attempt").press_sequentially("1e")
        row.locator(".plan-attempt").press("Enter")
        page.wait_for_selector("#plan-steps li:nth-child(2) .plan-attempt[aria-invalid='true']")
        assert "not a number" in row.inner_text() and client.get("/api/sessions").json() == []
        row.locator(".plan-attempt").fill("20")
        # pressed again while the first start is under way: still one plan. The three presses are
        # made in the page at once: Playwright's press() focuses the box again before each, and on
        # a loaded machine the first start had finished by the third (a second plan, as asked)
        page.evaluate("""() => { const box = document.querySelector("#plan-steps li:nth-child(2) .plan-attempt"); box.focus();
            for (let k = 0; k < 3; k++) box.dispatchEvent(new KeyboardEvent("keydown", { key: "Enter", bubbles: true, cancelable: true })); }""")
        page.wait_for_function("window.bindbot.live !== null && window.bindbot.live.plan !== null")
        page.wait_for_timeout(1500)
        started = client.get("/api/sessions").json()
        assert len(started) == 1 and started[0]["plan"] is not None, started
        assert page.evaluate("document.activeElement.id") == "live-title"  # focus follows to what started


def test_a_level_from_before_the_rules_says_why_and_is_mended_on_the_page_and_a_layout_is_kept_as_a_level(database):
    """The page had no way to edit a level: a kept level today's rules refuse says why under its
    box, in words, and "Leave out what they refuse" mends it; a watched session's layout is
    kept as a level of one's own."""
    from game.levels import builtin_level, recorded_level
    from game.store import Store

    old = {key: value for key, value in builtin_level("grasp-the-toy").to_json().items() if key != "rules"}
    toy, cup = old["items"]
    block = {"kind": "box", "x": toy["x"], "y": toy["y"] - 0.06, "width": 0.04, "height": 0.04}
    store = Store(database)
    store.save_level(recorded_level({**old, "name": "old-arm", "title": "Old arm", "items": [toy, block, cup]}), therapist="ana")
    store.save_level(recorded_level({**old, "name": "no-reach", "title": "No reach", "items": [{"kind": "target", "x": 0.45, "y": 0.1}]}), therapist="ana")
    store.save_level(recorded_level({**builtin_level("grasp-the-toy").to_json(), "name": "grasp-copy"}), therapist="ana")  # a built-in's title
    store.close()
    with live_server(database) as server, browser_page(360, 640, mobile=True) as page:
        client = server.login("ana")
        log_in(page, server)
        # two levels of one title are told apart by their names (they looked the same)
        assert page.inner_text("#start-level option[value='grasp-copy']") == "Grasp the toy (grasp-copy)"
        assert page.inner_text("#start-level option[value='grasp-the-toy']") == "Grasp the toy (grasp-the-toy)"
        page.select_option("#start-level", "old-arm")
        note = page.locator(".field:has(#start-level) .level-note")
        note.wait_for()
        words = note.inner_text()
        assert "Needs an edit" in words and "the block at (-0.05, 0.51)" in words and "the toy (piece 1)" in words, words
        assert "item 1" not in words and "box at" not in words and "edit it)" not in words
        page.click("#start-go")  # still refused, and the error stands beside the Level box
        assert "too near" in error_beside(page, "#start-level")
        note.locator("button.mend").click()
        page.wait_for_selector(".field:has(#start-level) .mend-done:has-text('left out 1 piece')")
        assert note.count() == 0 and page.inner_text("#start-level option[value='old-arm']") == "Old arm"
        assert [item["kind"] for item in client.get("/api/levels/old-arm").json()["items"]] == ["target", "circle"]
        page.select_option("#start-level", "free-play")  # the mended line is about old-arm only
        assert page.locator(".field:has(#start-level) .mend-done").count() == 0
        # a level whose only toy today's rules refuse cannot be mended: said in words, with the way to make it anew
        page.select_option("#start-level", "no-reach")
        page.locator(".field:has(#start-level) .level-note button.mend").click()
        result = page.locator(".field:has(#start-level) .mend-result.error")
        result.wait_for()
        assert "cannot be mended" in result.inner_text() and "keep the layout under this level's name" in result.inner_text()
        assert "the toy at (0.45, 0.1)" in result.inner_text(), result.inner_text()
        assert client.get("/api/levels/no-reach").json()["rules"] == 1  # unchanged
        session = start_on_page(page, "free-play")
        assert client.post(f"/api/sessions/{session}/commands", json={"place": {"kind": "box", "x": 0.45, "y": 0.1}}).status_code == 200
        page.fill("#keep-name", "Bad Name")
        page.click("#keep-go")
        assert "name" in error_beside(page, "#keep-name").lower()
        page.fill("#keep-name", "my-box")
        page.fill("#keep-level-title", "My box")
        page.click("#keep-go")
        page.wait_for_selector("#keep-done:has-text('Kept as')")
        assert page.locator("#start-level option[value='my-box']").count() == 1
        assert client.get("/api/levels/my-box").json()["items"][-1]["x"] == 0.45
        assert page.evaluate("document.documentElement.scrollWidth") <= 360
        assert_accessible(page)
