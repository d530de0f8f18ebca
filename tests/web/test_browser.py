"""The pages in a real browser (Playwright + Debian's Chromium, headless): the viser console, an
unknown play code, the therapist's page showing a store that cannot be written and the pages
under their CSP. Screenshots go to SHOTS. The child's page has its own file (test_child_page.py),
and so has the therapist's (test_therapist_page.py)."""

from __future__ import annotations

import pytest

from browser_support import SHOTS, browser_page, needs_chromium
from support import PASSWORD, add_therapist, live_server, wait_until

pytestmark = needs_chromium


@pytest.fixture
def database(tmp_path):
    url = f"sqlite:///{tmp_path / 'browser.db'}"
    add_therapist(url, "ana")
    return url


def test_an_unknown_play_code_gets_a_calm_message(database):
    with live_server(database) as server, browser_page() as page:
        page.goto(f"{server.url}/play/NOSUCH99")
        page.wait_for_function("document.getElementById('title').textContent.includes('not open')")
        assert page.locator("#go").is_disabled()


def test_viser_console_renders_the_live_session(database):
    from app.web.bench import free_port

    with live_server(database, viser_port=free_port()) as server, browser_page(1280, 800) as page:
        client = server.login("ana")
        session = client.post("/api/sessions", json={"level": "around-the-block"}).json()
        assert session["viser_url"]
        client.post(f"/api/sessions/{session['id']}/commands", json={"go": True})
        console = server.app.state.console
        page.goto(session["viser_url"])
        page.wait_for_selector("canvas", timeout=30_000)
        # without the token: no session listed, nothing unlocked
        page.wait_for_selector("text=Access token", timeout=30_000)
        page.wait_for_timeout(500)
        assert console.views == {} and f"#{session['id']}" not in page.inner_text("body")
        assert session["code"] not in page.inner_text("body")
        box = page.get_by_role("textbox")  # the token box (a text area: Enter in it unlocks too)
        box.fill("not-the-token")
        page.get_by_role("button", name="Unlock").click()
        page.wait_for_selector("text=wrong token")
        assert console.views == {}
        box.fill(session["viser_token"])
        page.get_by_role("button", name="Unlock").click()
        page.wait_for_timeout(4000)  # the console picks the session and draws it
        assert len(console.views) == 1
        view = next(iter(console.views.values()))
        assert view.current is not None and view.current.id == session["id"]
        assert session["code"] not in page.inner_text("body")
        shot = page.screenshot(path=str(SHOTS / "screenshot-viser.png"))
        from io import BytesIO

        from PIL import Image

        pixels = Image.open(BytesIO(shot)).convert("RGB").resize((64, 40))
        colours = {pixels.getpixel((x, y)) for x in range(64) for y in range(40)}
        assert len(colours) > 20, "the console looks blank"
        # a GUI change reaches the live session
        view.window.value = 1.0  # (sent once the slider rests: TUNE_SETTLE_S)
        wait_until(lambda: server.ask(session["id"], "describe")["profile"]["window_s"] == 1.0, what="the tune applied")


def test_pages_work_under_their_content_security_policy(database):
    """With the server's CSP enforced (no inline or eval'd script, nothing from elsewhere) the
    child's page, the therapist's page and the API page run their scripts and report no
    violation."""
    with live_server(database) as server:
        client = server.login("ana")
        session = client.post("/api/sessions", json={"level": "reach-the-star"}).json()
        with browser_page(enforce_csp=True) as page:
            violations: list[str] = []
            page.on("console", lambda message: violations.append(message.text) if "Content Security Policy" in message.text else None)
            page.goto(f"{server.url}/play/{session['code']}")
            page.locator("#go").wait_for()
            page.wait_for_timeout(500)  # frames arrive: the canvas is drawn by play.js
            assert page.locator("#go").is_enabled()
            page.goto(f"{server.url}/docs")
            page.locator(".opblock").first.wait_for()  # Swagger UI (served from this server) listed the routes
            page.goto(f"{server.url}/therapist")
            page.locator("#login-box").wait_for()  # therapist.js showed the login form
            headers = client.get("/therapist").headers
            assert "script-src 'self'" in headers["content-security-policy"]
            assert violations == []


def test_the_therapist_page_shows_a_store_that_cannot_be_written(database, tmp_path, monkeypatch):
    """A read-only store (SQLite's query_only, through the fault file): the live panel says so,
    typed, while the robot waits; it goes away when the store recovers."""
    import json

    faults = tmp_path / "faults.json"
    monkeypatch.setenv("BINDBOT_STORE_FAULTS", str(faults))
    with live_server(database) as server, browser_page(1280, 1100) as page:
        page.goto(f"{server.url}/therapist")
        page.fill("#username", "ana")
        page.fill("#password", PASSWORD)
        page.click("#login button")
        page.wait_for_selector("#app:not([hidden])")
        page.select_option("#start-level", "free-play")
        page.click("#start-go")
        page.wait_for_function("window.bindbot.frame && window.bindbot.frame.store && window.bindbot.frame.store.ok")
        assert page.locator("#live-store").is_hidden()
        faults.write_text(json.dumps({"read_only": True}))
        page.click("#live-go")  # its record cannot be written: refused, and the store is flagged
        page.wait_for_selector("#live-store:not([hidden])")
        assert "read-only" in page.locator("#live-store").text_content()
        assert page.evaluate("window.bindbot.frame.state") == "ready"  # the go was not applied
        faults.write_text("{}")
        page.wait_for_selector("#live-store", state="hidden", timeout=10_000)
        page.click("#live-go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
