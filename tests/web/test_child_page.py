"""The child's page (issue 12, "Play v2") in a real browser: Playwright driving Debian's headless
Chromium against a real server (uvicorn in a thread, real engine workers).

The flow on a phone (portrait and landscape), a touch tablet and a desktop, each fitting the
arena and the tray without scrolling; keyboard-only play; reduced motion; tap-placing pieces
that never overlap; bumps drawn where they happened; the results card a modal dialog beside the
path; live settings; plans moving on; the end of a session; the connection lost and back (the
server stopped under the page, a proxy cut); every note inside small screens; axe-core on the page
and the card.
The viewport tests write the README's screenshots (browser_support.SHOTS)."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from typing import Iterator

import pytest

from app.web.main import Settings
from browser_support import SHOTS, browser_page, client_point, drag, needs_chromium
from support import CutProxy, LiveServer, add_therapist, live_server

pytestmark = needs_chromium

ROBOT_RADIUS_M = 0.037
# a level where the robot (proprio-delayed, seed 1) bumps into the block at about 5 s of driving
# and still reaches the star at about 12 s (around-the-block, the paper's Fig. 8)
BUMP_LEVEL = "around-the-block"
VIEWPORTS = {
    # name: (width, height, phone/tablet: mobile and touch, screenshot)
    "phone": (390, 844, True, "screenshot-child-phone.png"),
    "phone-landscape": (844, 390, True, "screenshot-child-phone-landscape.png"),
    "tablet": (1024, 768, True, "screenshot-child-tablet.png"),
    "desktop": (1280, 800, False, "screenshot-child.png"),
}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One server for the module (starting one costs seconds on this machine); each test starts
    and ends its own sessions."""
    url = f"sqlite:///{tmp_path_factory.mktemp('child') / 'child.db'}"
    add_therapist(url, "ana")
    with live_server(url) as running:
        running.client = running.login("ana")
        yield running


@pytest.fixture
def session(server):
    """start(**body) -> a live session's JSON (the REST reply); every one is ended afterwards."""
    started = []

    def start(**body):
        body.setdefault("level", "reach-the-star")
        response = server.client.post("/api/sessions", json=body)
        assert response.status_code == 201, response.text
        started.append(response.json())
        return started[-1]

    yield start
    for s in started:
        server.client.post(f"/api/sessions/{s['id']}/end")


def child_page(width=1280, height=800, *, mobile=False, reduced_motion=None, scale=None, enforce_csp=False):
    """The child's page in a fresh Chromium (sounds may start without a gesture)."""
    return browser_page(width, height, mobile=mobile, reduced_motion=reduced_motion, scale=scale,
                        enforce_csp=enforce_csp, args=("--autoplay-policy=no-user-gesture-required",))


def open_play(page, server, session) -> None:
    page.goto(f"{server.url}/play/{session['code']}")
    page.wait_for_function("window.bindbot && window.bindbot.frame !== null")


def box(page, selector: str) -> dict:
    found = page.locator(selector).bounding_box()
    assert found is not None, f"{selector} is not shown"
    return found


def overlaps(a: dict, b: dict) -> bool:
    return a["x"] < b["x"] + b["width"] - 0.5 and b["x"] < a["x"] + a["width"] - 0.5 and a["y"] < b["y"] + b["height"] - 0.5 and b["y"] < a["y"] + a["height"] - 0.5


def inside_viewport(page, b: dict) -> bool:
    size = page.viewport_size
    return b["x"] >= -0.5 and b["y"] >= -0.5 and b["x"] + b["width"] <= size["width"] + 0.5 and b["y"] + b["height"] <= size["height"] + 0.5


def press(page, selector: str, touch: bool) -> None:
    (page.tap if touch else page.click)(selector)


def items(page) -> list[dict]:
    return page.evaluate("window.bindbot.frame.items")


def reach(page, item: dict) -> float:
    """How far an item reaches from its centre as the page draws it (m)."""
    return page.evaluate("(item) => window.bindbot.view.reach(item)", item)


def assert_fits(page) -> None:
    """The arena is shown (> 100 px each way, inside the viewport), every control is at least
    48 px each way, the tray lies wholly inside the viewport and nothing scrolls."""
    canvas = box(page, "#arena")
    assert canvas["width"] > 100 and canvas["height"] > 100, canvas
    assert inside_viewport(page, canvas), canvas
    for selector in ("#star", "#block", "#bin", "#undo", "#go", "#stop", "#again"):
        control = box(page, selector)
        assert control["width"] >= 48 and control["height"] >= 48, (selector, control)
        assert inside_viewport(page, control), (selector, control)
    assert inside_viewport(page, box(page, "#tray")), box(page, "#tray")
    scroll = page.evaluate("[document.scrollingElement.scrollHeight, innerHeight, document.scrollingElement.scrollWidth, innerWidth]")
    assert scroll[0] <= scroll[1] + 1 and scroll[2] <= scroll[3] + 1, scroll


# ---------------------------------------------------------------------------------- viewports
@pytest.mark.parametrize("name", list(VIEWPORTS))
def test_the_childs_flow_fits_every_screen(server, session, name):
    """Phone portrait and landscape, a touch tablet and a desktop: the arena and the tray fit
    without scrolling, every control is big enough, no page error; a piece placed, ▶, the results
    card beside the path (never over the arena), the arena still in view."""
    width, height, mobile, shot = VIEWPORTS[name]
    s = session(level="reach-the-star", seed=1)
    with child_page(width, height, mobile=mobile) as page:
        open_play(page, server, s)
        page.wait_for_timeout(300)
        assert_fits(page)
        press(page, "#star", mobile)
        page.wait_for_function("window.bindbot.frame.items.filter(i => i.kind === 'target').length === 2")
        press(page, "#go", mobile)
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.wait_for_function("window.bindbot.view.trail.length > 5")
        assert_fits(page)
        page.wait_for_selector("#done[open]", timeout=40_000)
        page.wait_for_timeout(1400)  # the card's entrance, the star's burst and the arena's redraw beside it
        assert page.evaluate("document.getElementById('done').matches(':modal')")
        canvas, card = box(page, "#arena"), box(page, "#done")
        assert not overlaps(canvas, card), (canvas, card)
        assert canvas["width"] > 100 and canvas["height"] > 100 and inside_viewport(page, canvas)
        assert inside_viewport(page, card), card
        for selector in ("#play-again", "#close-card"):
            b = box(page, selector)
            assert b["width"] >= 48 and b["height"] >= 48, (selector, b)
        # the whole arena, the path with it, is drawn inside the canvas beside the card
        a = page.evaluate("window.bindbot.info.level.arena")
        for corner in ((a["xmin"], a["ymin"]), (a["xmax"], a["ymax"])):
            x, y = client_point(page, *corner)
            assert canvas["x"] - 1 <= x <= canvas["x"] + canvas["width"] + 1 and canvas["y"] - 1 <= y <= canvas["y"] + canvas["height"] + 1
        page.screenshot(path=str(SHOTS / shot))
        assert page.evaluate("document.scrollingElement.scrollHeight <= innerHeight + 1")
        press(page, "#close-card", mobile)
        page.wait_for_selector("#done", state="hidden")
        assert_fits(page)
        assert page.errors == []


# ---------------------------------------------------------------------------------- pieces
def test_dragging_pieces_in_moving_them_binning_them_and_undo(server, session):
    """With the mouse: a star and a block dragged in from the tray land where dropped, the block
    is dragged somewhere else, then into the bin; undo brings it back, moves it back, takes it
    away (each by the inverse command); ▶, the robot finds the star, the card, ↺ again."""
    s = session(level="free-play", seed=2)
    with child_page() as page:
        open_play(page, server, s)
        drag(page, centre(page, "#star"), client_point(page, 0.45, 0.05))
        page.wait_for_function("window.bindbot.frame.items.some(i => i.kind === 'target')")
        drag(page, centre(page, "#block"), client_point(page, 0.2, 0.4))
        page.wait_for_function("window.bindbot.frame.items.some(i => i.kind === 'box')")
        star = next(i for i in items(page) if i["kind"] == "target")
        block = next(i for i in items(page) if i["kind"] == "box")
        assert abs(star["x"] - 0.45) < 0.02 and abs(star["y"] - 0.05) < 0.02
        assert abs(block["x"] - 0.2) < 0.02 and abs(block["y"] - 0.4) < 0.02
        drag(page, client_point(page, block["x"], block["y"]), client_point(page, 0.1, 0.6))
        page.wait_for_function("window.bindbot.frame.items.some(i => i.kind === 'box' && Math.abs(i.y - 0.6) < 0.02)")
        drag(page, client_point(page, 0.1, 0.6), centre(page, "#bin"))
        page.wait_for_function("!window.bindbot.frame.items.some(i => i.kind === 'box')")
        page.click("#undo")  # the block comes back where it was (a place: a new id)
        page.wait_for_function("window.bindbot.frame.items.some(i => i.kind === 'box' && Math.abs(i.y - 0.6) < 0.02)")
        page.click("#undo")  # the move is taken back
        page.wait_for_function("window.bindbot.frame.items.some(i => i.kind === 'box' && Math.abs(i.y - 0.4) < 0.02)")
        page.click("#undo")  # and the placing
        page.wait_for_function("!window.bindbot.frame.items.some(i => i.kind === 'box')")
        assert page.locator("#block").is_enabled()
        page.click("#undo")  # the star's placing
        page.wait_for_function("window.bindbot.frame.items.length === 0")
        assert page.locator("#undo").is_disabled()
        drag(page, centre(page, "#star"), client_point(page, 0.45, 0.05))
        page.wait_for_function("window.bindbot.frame.items.some(i => i.kind === 'target')")
        assert any(p["name"] == "place" and p["audible"] for p in page.evaluate("window.bindbot.sounds"))
        page.click("#go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.wait_for_selector("#done[open]", timeout=40_000)
        assert page.evaluate("window.bindbot.frame.state") == "reached"
        stars = page.evaluate("window.bindbot.frame.score.stars")
        assert stars >= 1 and page.locator("#stars svg").count() == 3
        assert page.locator("#stars").get_attribute("aria-label") == f"{stars} of 3 stars"
        assert page.evaluate("window.bindbot.stickerCount") == 1
        assert any(p["name"] == "reach" for p in page.evaluate("window.bindbot.sounds"))
        page.click("#play-again")
        page.wait_for_function("window.bindbot.frame.state === 'ready' && window.bindbot.view.trail.length <= 1")
        assert not page.locator("#done").is_visible()
        assert page.errors == []


def centre(page, selector: str) -> tuple[float, float]:
    b = box(page, selector)
    return (b["x"] + b["width"] / 2, b["y"] + b["height"] / 2)


def test_tap_placing_five_pieces_none_overlapping_the_star_the_start_or_each_other(server, session):
    """A phone, by touch: five taps on the tray place five pieces at free spots, each in view,
    none covering the level's star, the robot's start or another piece, each with a hit area of
    48 px and more."""
    s = session(level="reach-the-star")
    with child_page(390, 844, mobile=True) as page:
        open_play(page, server, s)
        for count, piece in enumerate(("#star", "#block", "#block", "#star", "#block"), start=2):
            page.tap(piece)
            page.wait_for_function(f"window.bindbot.frame.items.length === {count}")
        placed = items(page)
        level = page.evaluate("window.bindbot.info.level")
        start, arena = level["start"], level["arena"]
        canvas = box(page, "#arena")
        reaches = {item["id"]: reach(page, item) for item in placed}
        metres_per_px = page.evaluate("window.bindbot.view.metresPerPixel()")
        for k, a in enumerate(placed):
            ra = reaches[a["id"]]
            assert arena["xmin"] < a["x"] - ra and a["x"] + ra < arena["xmax"] and arena["ymin"] < a["y"] - ra and a["y"] + ra < arena["ymax"], a
            assert math.hypot(a["x"] - start["x"], a["y"] - start["y"]) >= ROBOT_RADIUS_M + ra + 0.01, ("on the start", a)
            x, y = client_point(page, a["x"], a["y"])
            assert canvas["x"] < x < canvas["x"] + canvas["width"] and canvas["y"] < y < canvas["y"] + canvas["height"]
            for b in placed[k + 1:]:
                gap = math.hypot(a["x"] - b["x"], a["y"] - b["y"])
                assert gap >= ra + reaches[b["id"]], ("overlapping", a, b)
                assert gap >= 48 * metres_per_px, ("hit areas overlap", a, b)
            # a finger anywhere within 24 px of the piece's centre picks it
            for dx, dy in ((23, 0), (-23, 0), (0, 23), (0, -23)):
                picked = page.evaluate(
                    "([x, y]) => { const v = window.bindbot.view, [wx, wy] = v.world(x, y), i = v.itemAt(wx, wy); return i && i.id; }",
                    [x + dx, y + dy],
                )
                assert picked == a["id"], (a, dx, dy, picked)
        assert page.errors == []


# ---------------------------------------------------------------------------------- keyboard
def focused(page) -> str:
    return page.evaluate("document.activeElement ? document.activeElement.id : ''")


def tab_to(page, element_id: str, most: int = 20) -> None:
    for _ in range(most):
        if focused(page) == element_id:
            return
        page.keyboard.press("Tab")
    assert focused(page) == element_id, f"Tab never reached #{element_id} (at #{focused(page)})"


def test_keyboard_only_play_and_the_card_is_a_modal_dialog_with_focus_trapped(server, session):
    """No mouse: Tab to the star, Enter places it at a free spot and chooses it, the arrows move
    it, N picks the next piece, Tab to ▶, Enter; the results card is a modal dialog (showModal),
    Tab and Shift+Tab stay inside it, Escape closes it and focus returns to ▶; Space on ▶ plays
    again."""
    s = session(level="reach-the-star", seed=1)
    with child_page() as page:
        open_play(page, server, s)
        tab_to(page, "star")
        page.keyboard.press("Enter")
        page.wait_for_function("window.bindbot.frame.items.filter(i => i.kind === 'target').length === 2")
        # the arena has the new piece, chosen (once the ack is in: a frame may show the piece first)
        page.wait_for_function("document.activeElement && document.activeElement.id === 'arena'")
        chosen = page.evaluate("window.bindbot.view.selected")
        star = next(i for i in items(page) if i["id"] == chosen)
        page.keyboard.press("ArrowDown")
        page.wait_for_function(f"window.bindbot.frame.items.some(i => i.id === {chosen} && Math.abs(i.y - {star['y'] - 0.05}) < 0.002)")
        page.keyboard.press("n")
        assert page.evaluate("window.bindbot.view.selected") != chosen
        page.keyboard.press("n")
        assert page.evaluate("window.bindbot.view.selected") == chosen
        for control in ("star", "block", "bin", "undo", "go"):
            page.keyboard.press("Tab")
            assert focused(page) == control, (control, focused(page))
        page.keyboard.press("Enter")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.wait_for_selector("#done[open]", timeout=40_000)
        assert page.evaluate("document.getElementById('done').matches(':modal')")
        assert page.evaluate("document.getElementById('done').contains(document.activeElement)")
        visited = set()
        for key in ["Tab"] * 5 + ["Shift+Tab"] * 5:
            page.keyboard.press(key)
            assert page.evaluate("document.getElementById('done').contains(document.activeElement)"), key
            visited.add(focused(page))
        assert visited >= {"play-again", "close-card"}
        page.keyboard.press("Escape")
        page.wait_for_selector("#done", state="hidden")
        # focus back on ▶ (the dialog's "close" event, which moves it, comes after the dialog has shut)
        page.wait_for_function("document.activeElement && document.activeElement.id === 'go'", timeout=5_000)
        page.keyboard.press("Space")  # ▶ after the end (Space, like Enter): again, and go
        page.wait_for_function("window.bindbot.frame.attempt === 2 && window.bindbot.frame.state === 'running'")
        assert page.errors == []


# ---------------------------------------------------------------------------------- bumps, stars
def canvas_pixels(page, x: float, y: float, radius_px: float) -> list[list[int]]:
    """The canvas's RGBA pixels in a square of ± radius_px (CSS px) round the world point (x, y)."""
    return page.evaluate(
        """([x, y, r]) => { const v = window.bindbot.view, [px, py] = v.px(x, y), k = Math.round(r * v.ratio);
             const d = v.ctx.getImageData(Math.round(px) - k, Math.round(py) - k, 2 * k + 1, 2 * k + 1).data, out = [];
             for (let i = 0; i < d.length; i += 4) out.push([d[i], d[i + 1], d[i + 2], d[i + 3]]); return out; }""",
        [x, y, radius_px],
    )


def count_colour(pixels, rgb, tolerance=24) -> int:
    return sum(1 for p in pixels if all(abs(p[i] - rgb[i]) <= tolerance for i in range(3)))


def drawn_there(page, x: float, y: float, radius_px: float, rgb, at_least: int, within_s: float = 3.0) -> int:
    """How many pixels of ``rgb`` round (x, y), read until there are ``at_least`` or
    ``within_s`` has passed: a layout change (the end card opening) resizes the canvas, which
    clears it until the next animation frame redraws it, and on a loaded machine one read can
    fall in that gap."""
    deadline = time.monotonic() + within_s
    while True:
        count = count_colour(canvas_pixels(page, x, y, radius_px), rgb)
        if count >= at_least or time.monotonic() > deadline:
            return count
        page.wait_for_timeout(100)


BUMP_RGB = (0xC9, 0x2A, 0x2A)
GLOW_EDGE_RGB = (0xE6, 0x77, 0x00)


def bump_session(session):
    return session(level=BUMP_LEVEL, profile="proprio-delayed", seed=1)


def test_a_bump_is_marked_where_it_happened(server, session):
    """The robot (proprio-delayed) drives into the block: the page marks the bump with a small ×
    at the bump event's x, y (the robot's centre then), drawn on the canvas there, and the robot
    wobbles; the mark stays for the attempt."""
    s = bump_session(session)
    with child_page() as page:
        open_play(page, server, s)
        page.click("#go")
        page.wait_for_function("window.bindbot.bumpMarks.length > 0", timeout=40_000)
        page.wait_for_timeout(200)
        marks = page.evaluate("window.bindbot.bumpMarks")
        bumps = page.evaluate("[...window.bindbot.view.events.values()].filter(e => e.type === 'bump')")
        assert len(marks) == len(bumps) >= 1
        for mark, bump in zip(marks, bumps):
            assert "x" in bump and "y" in bump, f"the server's bump event carries no x, y: {bump}"
            assert mark["x"] == pytest.approx(bump["x"], abs=1e-9) and mark["y"] == pytest.approx(bump["y"], abs=1e-9)
        trail = page.evaluate("window.bindbot.view.trail")
        mark = marks[0]
        assert min(math.hypot(mark["x"] - x, mark["y"] - y) for x, y in trail) < 0.03  # on the path
        assert drawn_there(page, mark["x"], mark["y"], 8, BUMP_RGB, 12) >= 12  # the × is drawn there
        assert page.evaluate("window.bindbot.view.shakes.map(s => s.kind)") == ["wobble"] * len(marks)
        page.wait_for_selector("#done[open]", timeout=40_000)
        assert page.evaluate("window.bindbot.bumpMarks.length") >= 1  # still there at the end
        assert drawn_there(page, mark["x"], mark["y"], 8, BUMP_RGB, 12) >= 12
        assert page.evaluate("window.bindbot.celebrations.map(c => c.kind)") == ["burst"]
        # the card says the score's message and, for the star it missed, the server's tip
        score = page.evaluate("window.bindbot.frame.score")
        assert score["tip"], score
        assert page.inner_text("#done-message") == score["message"] and page.inner_text("#done-tip") == score["tip"]
        assert page.errors == []


def test_reduced_motion_still_marks_the_bump_and_the_star_without_moving(server, session):
    """prefers-reduced-motion: the bump still gets its ×, the robot a colour pulse instead of a
    wobble; the collected star a still golden highlight instead of a burst; nothing on the canvas
    moves once the robot stands (two pictures of the star's corner are the same); the card comes
    without its entrance."""
    s = bump_session(session)
    with child_page(reduced_motion="reduce") as page:
        open_play(page, server, s)
        assert page.evaluate("matchMedia('(prefers-reduced-motion: reduce)').matches")
        page.click("#go")
        page.wait_for_function("window.bindbot.bumpMarks.length > 0", timeout=40_000)
        page.wait_for_timeout(100)
        mark = page.evaluate("window.bindbot.bumpMarks[0]")
        assert drawn_there(page, mark["x"], mark["y"], 8, BUMP_RGB, 12) >= 12
        kinds = page.evaluate("window.bindbot.view.shakes.map(s => s.kind)")
        assert kinds and set(kinds) == {"pulse"}
        page.wait_for_selector("#done[open]", timeout=40_000)
        assert page.evaluate("window.bindbot.frame.state") == "reached"
        celebrations = page.evaluate("window.bindbot.celebrations")
        assert [c["kind"] for c in celebrations] == ["highlight"]
        star = celebrations[0]
        assert page.evaluate("window.bindbot.view.activeEffects()").count("highlight") == 1
        assert drawn_there(page, star["x"], star["y"], 30, GLOW_EDGE_RGB, 20) >= 20  # the highlight is drawn
        page.wait_for_timeout(300)
        first = canvas_pixels(page, star["x"], star["y"], 30)
        page.wait_for_timeout(400)
        assert canvas_pixels(page, star["x"], star["y"], 30) == first  # and it stands still
        assert page.evaluate("getComputedStyle(document.getElementById('done')).animationName") == "none"
        assert drawn_there(page, mark["x"], mark["y"], 8, BUMP_RGB, 12) >= 12
        assert page.errors == []


# ---------------------------------------------------------------------------------- settings
def fan_pixels(page) -> int:
    """How many canvas pixels round the robot carry the attention fan's green."""
    return page.evaluate(
        """() => { const v = window.bindbot.view, f = v.frame, [px, py] = v.px(f.robot.x, f.robot.y), k = Math.round(0.3 * v.scale);
             const d = v.ctx.getImageData(Math.round(px) - k, Math.round(py) - k, 2 * k + 1, 2 * k + 1).data; let n = 0;
             for (let i = 0; i < d.length; i += 4) if (d[i + 1] > d[i] + 50 && d[i + 1] > d[i + 2] + 10) n++; return n; }"""
    )


def test_live_settings_change_sounds_speech_and_the_fan_without_a_reload(server, session):
    """The therapist's settings reach the open page at once: muted sounds stay silent, speech
    says the controls' names, the fan is off, soft (clearly visible) or clear."""
    s = session(level="reach-the-star", settings={"sound": False, "fan": "off"})
    with child_page() as page:
        open_play(page, server, s)
        assert page.evaluate("window.bindbot.settings.sound") is False and page.evaluate("window.bindbot.view.fan") == "off"
        page.click("#star")
        page.wait_for_function("window.bindbot.frame.items.length === 2")
        page.wait_for_function("window.bindbot.sounds.some(p => p.name === 'place')")
        assert not any(p["audible"] for p in page.evaluate("window.bindbot.sounds"))
        page.click("#go")
        page.wait_for_function("window.bindbot.frame.state === 'running' && window.bindbot.view.trail.length > 3")
        page.click("#stop")
        page.wait_for_function("window.bindbot.frame.state === 'stopped'")
        page.wait_for_timeout(300)
        assert fan_pixels(page) == 0
        counts = {}
        for fan in ("soft", "clear"):
            answer = server.client.put(f"/api/sessions/{s['id']}/settings", json={"fan": fan})
            assert answer.status_code == 200, answer.text
            page.wait_for_function(f"window.bindbot.view.fan === '{fan}'")
            page.wait_for_timeout(200)
            counts[fan] = fan_pixels(page)
        assert counts["soft"] > 400 and counts["clear"] > counts["soft"], counts
        answer = server.client.put(f"/api/sessions/{s['id']}/settings", json={"sound": True, "speech": True, "volume": 0.3})
        assert answer.status_code == 200, answer.text
        page.wait_for_function("window.bindbot.settings.speech === true && window.bindbot.settings.volume === 0.3")
        page.click("#block")
        page.wait_for_function("window.bindbot.frame.items.length === 3")
        page.wait_for_function("window.bindbot.sounds.some(p => p.name === 'place' && p.audible)")
        assert {"Block"} <= {said["text"] for said in page.evaluate("window.bindbot.spoken")}
        assert page.errors == []


# ---------------------------------------------------------------------------------- plans, the end
def test_a_plan_moves_on_with_a_short_transition_under_the_same_code(server):
    """A plan of two levels: the first one's card has ▶▶ next; it sends {"next": true}, the page
    shows the next level's card with a big ▶, fetches /api/play/{code} again and plays the second
    level on a new socket; its own card has no ▶▶."""
    plan = [{"level": "reach-the-star", "profile": "typical", "attempt_s": 30}, {"level": "around-the-block", "profile": "typical"}]
    response = server.client.post("/api/sessions", json={"plan": plan})
    assert response.status_code == 201, response.text
    s = response.json()
    try:
        with child_page() as page:
            open_play(page, server, s)
            assert page.evaluate("[window.bindbot.plan.step, window.bindbot.plan.of]") == [1, 2]
            page.click("#go")
            page.wait_for_selector("#done[open]", timeout=40_000)
            assert page.locator("#next").is_visible()
            assert focused(page) == "next"
            b = box(page, "#next")
            assert b["width"] >= 48 and b["height"] >= 48
            page.keyboard.press("Enter")
            page.wait_for_selector("#next-card[open]")
            assert page.evaluate("document.getElementById('next-card').matches(':modal')")
            page.wait_for_function("document.getElementById('next-title').textContent === 'Around the block'")
            page.wait_for_function("window.bindbot.frame && window.bindbot.frame.level === 'around-the-block'")
            assert page.locator("#plan-dots li").count() == 2
            assert box(page, "#next-go")["width"] >= 96
            from axe import assert_accessible

            assert_accessible(page)  # the transition card too
            page.click("#next-go")
            page.wait_for_selector("#next-card", state="hidden")
            page.wait_for_function("document.activeElement && document.activeElement.id === 'go'", timeout=5_000)
            assert page.locator("#title").inner_text() == "Around the block"
            assert page.evaluate("window.bindbot.plan.step") == 2 and page.evaluate("window.bindbot.plan.of") == 2
            assert page.evaluate("window.bindbot.closed") is None and page.locator("#go").is_enabled()
            assert page.evaluate("window.bindbot.bumpMarks.length") == 0 and page.evaluate("window.bindbot.view.trail.length") <= 1
            assert page.errors == []
    finally:
        for live in server.client.get("/api/sessions/live").json():
            server.client.post(f"/api/sessions/{live['id']}/end")


# how a session ends, the session's settings for it, and what the child's note says
ENDINGS = (("ended", {}, "All done"), ("abandoned", {"settings": {"idle_s": 10}}, "rest"))


def end_it(server, s: dict, why: str) -> None:
    """End a session as the therapist does ("ended") or as nobody playing does ("abandoned")."""
    if why == "ended":
        server.client.post(f"/api/sessions/{s['id']}/end")
    else:
        server.app.state.live.get(s["id"]).last_activity -= 100.0  # idle past its 10 s


def test_an_ended_or_abandoned_session_disables_the_controls_with_a_calm_note(server, session):
    for why, body, note in ENDINGS:
        s = session(level="reach-the-star", **body)
        with child_page() as page:
            open_play(page, server, s)
            end_it(server, s, why)
            page.wait_for_selector("#closed-note:visible", timeout=15_000)
            assert note in page.locator("#closed-text").inner_text()
            assert page.evaluate("window.bindbot.closed") == why
            for control in ("#star", "#block", "#bin", "#undo", "#go", "#stop", "#again"):
                assert page.locator(control).is_disabled(), control
            assert_fits(page)
            assert page.errors == []


def test_stickers_carry_across_the_childs_sessions(server, session):
    """One sticker per reached attempt: those of the child's earlier sessions (info.stickers)
    and those earned now, in a small row."""
    assert server.client.post("/api/children", json={"code": "sticky", "nickname": "Fox"}).status_code == 201
    first = session(level="reach-the-star", child="sticky")
    server.client.post(f"/api/sessions/{first['id']}/commands", json={"go": True})
    deadline = time.monotonic() + 40
    while server.ask(first["id"])["state"] != "reached":
        assert time.monotonic() < deadline
        time.sleep(0.3)
    server.client.post(f"/api/sessions/{first['id']}/end")
    second = session(level="reach-the-star", child="sticky")
    with child_page() as page:
        open_play(page, server, second)
        assert page.evaluate("window.bindbot.info.stickers") == 1
        assert page.locator("#stickers li").count() == 1 and page.evaluate("window.bindbot.stickerCount") == 1
        page.click("#go")
        page.wait_for_selector("#done[open]", timeout=40_000)
        page.wait_for_function("window.bindbot.stickerCount === 2")
        assert page.locator("#stickers li").count() == 2
        assert "2" in page.locator("#stickers").get_attribute("aria-label")
        assert page.errors == []


# ---------------------------------------------------------------------------------- axe-core
def test_axe_finds_nothing_serious_on_the_childs_page_in_play_and_on_the_card(server, session):
    from axe import assert_accessible

    s = session(level="reach-the-star", seed=1)
    with child_page() as page:
        open_play(page, server, s)
        page.click("#star")
        page.wait_for_function("window.bindbot.frame.items.length === 2")
        page.click("#go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        assert_accessible(page)
        page.wait_for_selector("#done[open]", timeout=40_000)
        page.wait_for_timeout(600)  # the card's entrance is over
        assert_accessible(page)
        assert page.errors == []


def test_the_childs_page_loads_nothing_from_elsewhere_and_runs_under_its_csp(server, session):
    """With the server's CSP enforced: every request goes to this server, no violation, and the
    flow works (a piece by keyboard, ▶, the card)."""
    s = session(level="reach-the-star", seed=1)
    with child_page(enforce_csp=True) as page:
        page.goto(f"{server.url}/play/{s['code']}")
        page.locator("#go:enabled").wait_for()
        page.focus("#star")
        page.keyboard.press("Enter")
        page.locator("#undo:enabled").wait_for()
        page.focus("#go")
        page.keyboard.press("Enter")
        page.locator("#done[open]").wait_for(timeout=40_000)
        page.keyboard.press("Escape")
        page.locator("#done").wait_for(state="hidden")
        assert page.requests and all(url.startswith((server.url, server.ws_url, "data:")) for url in page.requests), page.requests
        assert page.errors == []  # a CSP violation is a console error


# ---------------------------------------------------------------------------------- notes on small screens
CONTROLS = ("#star", "#block", "#bin", "#undo", "#go", "#stop", "#again")


def note_inside(page) -> dict:
    """The status note: shown, and wholly inside the viewport (and nothing scrolls)."""
    note = box(page, "#closed-note")
    assert inside_viewport(page, note), (page.viewport_size, note, page.inner_text("#closed-text"))
    text = box(page, "#closed-text")
    assert inside_viewport(page, text) and text["y"] + text["height"] <= note["y"] + note["height"] + 0.5, (note, text)
    scroll = page.evaluate("[document.scrollingElement.scrollHeight, innerHeight, document.scrollingElement.scrollWidth, innerWidth]")
    assert scroll[0] <= scroll[1] + 1 and scroll[2] <= scroll[3] + 1, scroll
    return note


NOTE_VIEWPORTS = {"phone-sideways": (640, 360), "phone": (360, 640), "phone-landscape": (844, 390), "tablet": (768, 1024), "desktop": (1366, 768)}


@pytest.mark.parametrize("name", list(NOTE_VIEWPORTS))
def test_every_note_fits_inside_the_screen(server, session, name):
    """The end ("All done"), a rest (abandoned) and a code that is not open: each note wholly
    inside the viewport, nothing scrolls, the controls still on the screen (off)."""
    width, height = NOTE_VIEWPORTS[name]
    mobile = name != "desktop"
    with child_page(width, height, mobile=mobile) as page:
        page.goto(f"{server.url}/play/ZZZZZZZZ")
        page.wait_for_selector("#closed-note:visible")
        assert "new code" in page.inner_text("#closed-text")
        note_inside(page)
    for why, body, words in ENDINGS:
        s = session(level="reach-the-star", **body)
        with child_page(width, height, mobile=mobile) as page:
            open_play(page, server, s)
            end_it(server, s, why)
            page.wait_for_selector("#closed-note:visible", timeout=15_000)
            assert words in page.inner_text("#closed-text")
            note_inside(page)
            for control in CONTROLS:
                b = box(page, control)
                assert inside_viewport(page, b), (control, b)
            assert page.errors == []


def test_an_empty_sticker_list_leaves_no_gap_under_a_title_of_two_lines(server):
    """A phone held upright, a code that is not open: the title wraps to two lines and the bar
    follows it at once (no empty row of stickers between them)."""
    with child_page(360, 640, mobile=True) as page:
        page.goto(f"{server.url}/play/ZZZZZZZZ")
        page.wait_for_selector("#closed-note:visible")
        title, bar = box(page, "#title"), box(page, "#countdown")
        assert title["height"] > 40  # two lines
        gap = bar["y"] - (title["y"] + title["height"])
        assert gap <= 12, gap  # the head's row gap, no more


# ---------------------------------------------------------------------------------- the server goes away
OFFLINE = "Waiting for the game to come back"


def drive_then_cut(page, proxy: CutProxy, s: dict) -> None:
    """Open the play page through ``proxy``, press Go, and cut the proxy as the robot drives:
    the page's waiting note is up when this returns."""
    page.goto(f"{proxy.url}/play/{s['code']}")
    page.wait_for_function("window.bindbot && window.bindbot.frame !== null")
    page.tap("#go")
    page.wait_for_function("window.bindbot.frame.state === 'running'")
    proxy.cut()
    page.wait_for_selector("#closed-note:visible", timeout=15_000)


def test_a_server_that_goes_away_unannounced_is_waited_for_and_a_restart_says_the_code_is_gone(tmp_path):
    """The server goes away under an open page without a word (killed, or the network cut: a
    proxy in between is cut): the page says calmly that it waits for the game (on the screen and
    in the live region), every control is off, and a tap that still got through says the same,
    never "no room". The server starts again (the same records): the play code died with the
    session, so the page says to ask for a new code."""
    url = f"sqlite:///{tmp_path / 'away.db'}"
    add_therapist(url, "ana")
    server = LiveServer(Settings(database_url=url)).start()
    proxy = CutProxy(server.port)
    again = None
    try:
        client = server.login("ana")
        s = client.post("/api/sessions", json={"level": "reach-the-star"}).json()
        client.close()
        with child_page(390, 844, mobile=True) as page:
            drive_then_cut(page, proxy, s)
            assert OFFLINE in page.inner_text("#closed-text")
            assert OFFLINE in page.inner_text("#say")
            assert page.evaluate("window.bindbot.offline") is True and page.evaluate("window.bindbot.closed") is None
            for control in CONTROLS:
                assert page.locator(control).is_disabled(), control
            note_inside(page)
            # a tap that gets through anyway (a button turned back on): it says it is waiting, not "no room"
            page.evaluate("document.getElementById('star').disabled = false")
            page.focus("#star")
            page.keyboard.press("Enter")
            page.wait_for_timeout(500)
            assert "no room" not in page.inner_text("#say") and OFFLINE in page.inner_text("#say")
            page.evaluate("document.getElementById('star').disabled = true")
            server.stop()  # its goodbye goes nowhere: the proxy is cut
            again = LiveServer(Settings(database_url=url)).start()
            proxy.target = again.port
            proxy.mend()
            page.wait_for_function("document.getElementById('closed-text').textContent.includes('new code')", timeout=15_000)
            assert page.evaluate("window.bindbot.offline") is False and page.evaluate("window.bindbot.closed") == "not-open"
            for control in CONTROLS:
                assert page.locator(control).is_disabled(), control
            assert [e for e in page.errors if "ERR_CONNECTION" not in e and "WebSocket" not in e] == []
    finally:
        proxy.cut()
        server.stop()
        if again:
            again.stop()


@contextmanager
def own_server(tmp_path, name: str, level: str = "reach-the-star") -> Iterator[tuple[LiveServer, dict]]:
    """A live server of this test's own (its own records) and one session on it."""
    url = f"sqlite:///{tmp_path / (name + '.db')}"
    add_therapist(url, "ana")
    with live_server(url) as server:
        client = server.login("ana")
        started = client.post("/api/sessions", json={"level": level}).json()
        client.close()
        yield server, started


def test_a_server_stopping_says_the_game_has_stopped(tmp_path):
    """Ctrl-C on the server: it ends the session and says why before it goes, so the page says
    the game has stopped (not that it waits), with every control off."""
    with own_server(tmp_path, "stop") as (server, s), child_page(640, 360, mobile=True) as page:
        open_play(page, server, s)
        page.tap("#go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        server.server.should_exit = True  # what Ctrl-C does
        page.wait_for_function("window.bindbot.closed === 'server'", timeout=15_000)
        assert "The game has stopped for now. Ask your grown-up for a new code." in page.inner_text("#closed-text")  # the code dies with it
        assert page.evaluate("window.bindbot.offline") is False
        for control in CONTROLS:
            assert page.locator(control).is_disabled(), control
        note_inside(page)


def test_a_lost_connection_waits_calmly_and_the_game_comes_back_when_it_does(server, session):
    """A phone held sideways loses its connection while the robot drives: the note says it waits
    (inside the screen), the controls are off; the connection comes back: the note goes, the
    controls are on again, and a star tapped in is placed."""
    s = session(level="reach-the-star")
    proxy = CutProxy(server.port)
    try:
        with child_page(640, 360, mobile=True) as page:
            drive_then_cut(page, proxy, s)
            assert OFFLINE in page.inner_text("#closed-text") and OFFLINE in page.inner_text("#say")
            for control in CONTROLS:
                assert page.locator(control).is_disabled(), control
            note_inside(page)
            page.wait_for_timeout(2000)  # the page keeps trying, refused: still waiting
            assert page.locator("#closed-note").is_visible()
            proxy.mend()
            page.wait_for_selector("#closed-note", state="hidden", timeout=15_000)
            assert page.evaluate("window.bindbot.offline") is False and page.evaluate("window.bindbot.closed") is None
            assert "back" in page.inner_text("#say")
            page.wait_for_selector("#star:enabled")
            for control in ("#star", "#block", "#bin", "#again"):
                assert page.locator(control).is_enabled(), control
            before = len(items(page))
            page.tap("#star")
            page.wait_for_function(f"window.bindbot.frame.items.length === {before + 1}")
            assert_fits(page)
            assert [e for e in page.errors if "ERR_CONNECTION" not in e and "WebSocket" not in e] == []
    finally:
        proxy.cut()


def test_a_tap_while_the_records_are_locked_a_moment_is_placed_when_they_are_back(tmp_path):
    """Another program holds the database for 0.8 s as the child taps Star: the command is
    refused (not recorded, so not applied), the page tries it again a little later, and the star
    is placed, without the child being told anything went wrong."""
    import sqlite3

    db = tmp_path / "lock.db"
    with own_server(tmp_path, "lock") as (server, s), child_page(640, 360, mobile=True) as page:
        open_play(page, server, s)
        before = len(items(page))
        holder = sqlite3.connect(db, timeout=5, isolation_level=None)
        holder.execute("BEGIN EXCLUSIVE")
        try:
            page.tap("#star")
            time.sleep(0.8)
        finally:
            holder.execute("COMMIT")
            holder.close()
        page.wait_for_function(f"window.bindbot.frame.items.length === {before + 1}", timeout=15_000)
        assert "try that another way" not in page.inner_text("#say")


def test_the_last_frame_does_not_decide_the_words_before_its_closed_message(server, session):
    """A session ended for a rest: its last frame (closed) can reach the page before the
    "closed" message that says why. The page waits for the why, with the controls off, and says
    "Time for a rest", not "All done" (the socket's messages are held back in between)."""
    import json
    import re

    s = session(level="reach-the-star", settings={"idle_s": 10})
    held, sockets, closes = [], [], []

    def route(ws) -> None:
        upstream = ws.connect_to_server()

        def from_server(message) -> None:
            if isinstance(message, str) and json.loads(message).get("type") == "closed":
                held.append(message)  # kept back until the test lets it through
                return
            ws.send(message)

        upstream.on_message(from_server)
        upstream.on_close(lambda code, reason: closes.append((code, reason)))  # held back too
        ws.on_message(upstream.send)
        sockets.append(ws)

    with child_page(640, 360, mobile=True) as page:
        page.route_web_socket(re.compile(r".*/ws/play/.*"), route)
        open_play(page, server, s)
        server.app.state.live.get(s["id"]).last_activity -= 100.0
        for _ in range(150):
            if held:
                break
            page.wait_for_timeout(100)
        assert held, "the session never closed"
        page.wait_for_timeout(500)
        assert "All done" not in page.inner_text("#closed-text") or not page.locator("#closed-note").is_visible()
        for control in CONTROLS:
            assert page.locator(control).is_disabled(), control
        sockets[-1].send(held[0])
        page.wait_for_timeout(200)
        code, reason = closes[-1] if closes else (1000, "")
        sockets[-1].close(code=code, reason=reason)
        page.wait_for_selector("#closed-note:visible", timeout=5_000)
        assert "rest" in page.inner_text("#closed-text")


def move_on_when_reached(client, started: dict) -> None:
    """The therapist's "next level", as soon as the plan allows it (the attempt has ended)."""
    deadline = time.monotonic() + 60
    while (answer := client.post(f"/api/sessions/{started['id']}/next")).status_code == 409:
        assert time.monotonic() < deadline, answer.text
        time.sleep(0.3)
    assert answer.status_code == 200, answer.text


def test_a_plan_moving_on_while_the_page_is_away_is_taken_up_when_it_is_back(tmp_path):
    """The child's connection is down when the therapist moves the plan on: the "next" message
    goes nowhere. When the page is back, the code's hello is for the next level, and the page
    takes it up as the "next" message would have (the next level drawn and named), instead of
    driving the new session under the old drawing."""
    url = f"sqlite:///{tmp_path / 'plan.db'}"
    add_therapist(url, "ana")
    with live_server(url) as server:
        client = server.login("ana")
        plan = [{"level": "reach-the-star"}, {"level": "around-the-block"}]
        started = client.post("/api/sessions", json={"plan": plan}).json()
        proxy = CutProxy(server.port)
        try:
            with child_page(640, 360, mobile=True) as page:
                drive_then_cut(page, proxy, started)
                move_on_when_reached(client, started)
                proxy.mend()
                page.wait_for_function("window.bindbot.info && window.bindbot.info.level.name === 'around-the-block'", timeout=20_000)
                page.wait_for_function("window.bindbot.frame !== null && window.bindbot.offline === false")
                assert page.evaluate("window.bindbot.plan.step") == 2
        finally:
            proxy.cut()
            client.close()


def test_the_level_waits_through_a_long_network_gap_in_a_plans_move(tmp_path):
    """The plan moves on and the page cannot fetch the next level for 13 s (the network): it
    keeps trying, and shows the next level when it can, never "not open" for a live code."""
    url = f"sqlite:///{tmp_path / 'gap.db'}"
    add_therapist(url, "ana")
    with live_server(url) as server:
        client = server.login("ana")
        started = client.post("/api/sessions", json={"plan": [{"level": "reach-the-star"}, {"level": "around-the-block"}]}).json()
        blocked = {"on": False}

        def gate(route) -> None:
            if blocked["on"]:
                route.abort()
            else:
                route.continue_()

        with child_page(640, 360, mobile=True) as page:
            page.route("**/api/play/*", gate)
            open_play(page, server, started)
            page.tap("#go")
            blocked["on"] = True
            move_on_when_reached(client, started)
            page.wait_for_timeout(13_000)
            assert "not open" not in page.inner_text("#title")
            blocked["on"] = False
            page.wait_for_function("window.bindbot.info.level.name === 'around-the-block'", timeout=15_000)
        client.close()


def test_records_locked_for_long_make_the_page_wait_calmly_and_go_on_after(tmp_path):
    """Another program holds the database for 3 s: the robot waits, and so does the child's page:
    a calm note, nothing to press (no "try another way"); then everything comes back on."""
    import sqlite3

    db = tmp_path / "long.db"
    with own_server(tmp_path, "long") as (server, s), child_page(640, 360, mobile=True) as page:
        open_play(page, server, s)
        holder = sqlite3.connect(db, timeout=5, isolation_level=None)
        holder.execute("BEGIN EXCLUSIVE")
        try:
            page.tap("#star")  # the tap that finds the records locked
            page.wait_for_function("window.bindbot.storeWait === true", timeout=10_000)
            assert "Just a moment" in page.inner_text("#closed-text") and page.locator("#closed-note").is_visible()
            for control in CONTROLS:
                assert page.locator(control).is_disabled(), control
            page.wait_for_timeout(2_000)
            assert "another way" not in page.inner_text("#say")
        finally:
            holder.execute("COMMIT")
            holder.close()
        page.wait_for_function("window.bindbot.storeWait === false", timeout=10_000)
        page.wait_for_selector("#closed-note", state="hidden")
        page.wait_for_selector("#star:enabled")
        before = len(items(page))
        page.tap("#star")
        page.wait_for_function(f"window.bindbot.frame.items.length === {before + 1}")


def test_going_offline_keeps_the_keyboard_somewhere_and_not_open_is_said(server, session):
    """The focused Star button goes off with the connection: focus moves to the note, not to the
    page; the arena is no Tab stop while off. A code that is not open says so in the live region."""
    s = session(level="reach-the-star")
    proxy = CutProxy(server.port)
    try:
        with child_page(640, 360, mobile=True) as page:
            page.goto(f"{proxy.url}/play/{s['code']}")
            page.wait_for_function("window.bindbot && window.bindbot.frame !== null")
            page.focus("#star")
            proxy.cut()
            page.wait_for_selector("#closed-note:visible", timeout=15_000)
            assert page.evaluate("document.activeElement.id") == "closed-note"
            assert page.evaluate("document.getElementById('arena').tabIndex") == -1
    finally:
        proxy.cut()
    with child_page(640, 360, mobile=True) as page:
        page.goto(f"{server.url}/play/ZZZZZZZZ")
        page.wait_for_selector("#closed-note:visible")
        assert "new code" in page.inner_text("#say")


def test_a_drag_under_way_when_the_records_lock_is_let_go_and_places_nothing(tmp_path):
    """The child is dragging the star when the records become locked for a while: the page waits
    and lets the drag go (no piece under the finger, nothing follows the mouse), and letting go of
    the mouse during the wait moves nothing, even once the records are back."""
    import sqlite3

    db = tmp_path / "dragwait.db"
    with own_server(tmp_path, "dragwait") as (server, s), child_page() as page:
        open_play(page, server, s)
        star = next(i for i in items(page) if i["kind"] == "target")
        start = client_point(page, star["x"], star["y"])
        page.mouse.move(*start)
        page.mouse.down()
        page.mouse.move(start[0] + 20, start[1] + 20)
        page.mouse.move(start[0] + 40, start[1] + 40)
        assert page.evaluate("window.bindbot.view.dragging !== null")
        holder = sqlite3.connect(db, timeout=5, isolation_level=None)
        holder.execute("BEGIN EXCLUSIVE")
        try:
            page.focus("#arena")
            page.keyboard.press("ArrowLeft")  # a command that finds the records locked
            page.wait_for_function("window.bindbot.storeWait === true", timeout=10_000)
            assert page.evaluate("window.bindbot.view.dragging === null")
            page.mouse.move(start[0] + 80, start[1] + 60)
            assert page.evaluate("window.bindbot.view.dragging === null")
            page.wait_for_timeout(1_500)  # the arrow's command has given up
            page.mouse.up()
        finally:
            holder.execute("COMMIT")
            holder.close()
        page.wait_for_function("window.bindbot.storeWait === false", timeout=10_000)
        page.wait_for_timeout(1_500)
        now = next(i for i in items(page) if i["kind"] == "target")
        assert abs(now["x"] - star["x"]) < 0.005 and abs(now["y"] - star["y"]) < 0.005, (star, now)
