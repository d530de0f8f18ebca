"""The child's page plays the arm at a table (level "grasp-the-toy", body "arm") in a real
browser: Playwright driving Debian's headless Chromium against a real server (uvicorn in a
thread, real engine workers).

On a phone and a desktop: the table, the body and the arm are drawn (the arm's upper arm and
forearm are checked by the canvas's pixels where they lie, at the start and where the frame
says they are once it has reached), ▶ makes the arm reach for the toy and the results card
comes, with no page error and nothing loaded from elsewhere; tap-placed pieces keep off the
arm's start posture and the body; the palm's steering field is drawn as a fan round the palm,
its decision a short line out of it. The viewport test writes docs/screenshot-grasp*.png when
BINDBOT_SCREENSHOTS=docs (browser_support.SHOTS)."""

from __future__ import annotations

import math

import pytest

from browser_support import SHOTS, browser_page, client_point, needs_chromium
from support import add_therapist, live_server

pytestmark = needs_chromium

LEVEL = "grasp-the-toy"
# the arm's start posture (shoulder -10 deg, elbow 145 deg): shoulder, elbow, palm (m)
SHOULDER, START_ELBOW, START_PALM = (0.0, 0.0), (0.315, -0.056), (0.0818, 0.1778)
UPPER_W, FOREARM_W, PALM_R = 0.09, 0.07, 0.04
SHIRT, SKIN = (0x7F, 0x9C, 0xBB), (0xF5, 0xD7, 0xB9)  # arena.js: COLORS.shirt, COLORS.skin
NOSE = (0xD9, 0x48, 0x0F)  # arena.js: COLORS.nose, the steering decision's line
# the body at the table's near edge as capsules (arena.js BODY): (a, b, r)
BODY = [((-0.36, -0.11), (-0.04, -0.11), 0.1), ((-0.2, -0.06), (-0.2, -0.06), 0.08)]
VIEWPORTS = {
    # name: (width, height, mobile and touch, screenshot)
    "phone": (390, 844, True, "screenshot-grasp-phone.png"),
    "desktop": (1280, 800, False, "screenshot-grasp.png"),
}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('grasp') / 'grasp.db'}"
    add_therapist(url, "ana")
    with live_server(url) as running:
        running.client = running.login("ana")
        yield running


@pytest.fixture
def session(server):
    """start(**body) -> a live session's JSON (the REST reply); every one is ended afterwards."""
    started = []

    def start(**body):
        body.setdefault("level", LEVEL)
        body.setdefault("profile", "typical")
        response = server.client.post("/api/sessions", json=body)
        assert response.status_code == 201, response.text
        started.append(response.json())
        return started[-1]

    yield start
    for s in started:
        server.client.post(f"/api/sessions/{s['id']}/end")


def child_page(width=1280, height=800, *, mobile=False):
    return browser_page(width, height, mobile=mobile, args=("--autoplay-policy=no-user-gesture-required",))


def open_play(page, server, s) -> None:
    page.goto(f"{server.url}/play/{s['code']}")
    page.wait_for_function("window.bindbot && window.bindbot.frame !== null")


def pixel(page, x: float, y: float) -> tuple[int, int, int]:
    """The canvas's colour where the world point (x, y) m is drawn."""
    return tuple(page.evaluate(
        """([x, y]) => { const v = window.bindbot.view, [px, py] = v.px(x, y);
             return Array.from(v.ctx.getImageData(Math.round(px), Math.round(py), 1, 1).data.slice(0, 3)); }""",
        [x, y],
    ))


def near(colour, expected, tolerance=14) -> bool:
    return all(abs(c - e) <= tolerance for c, e in zip(colour, expected))


def midpoint(a, b):
    return ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)


def assert_arm_drawn(page, elbow, palm) -> None:
    """The upper arm (the shirt's sleeve) and the forearm (skin) are drawn at their middles."""
    upper, forearm = pixel(page, *midpoint(SHOULDER, elbow)), pixel(page, *midpoint(elbow, palm))
    assert near(upper, SHIRT), ("upper arm", upper)
    assert near(forearm, SKIN), ("forearm", forearm)


def segment_distance(x, y, a, b) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = dx * dx + dy * dy
    k = 0.0 if n == 0 else max(0.0, min(1.0, ((x - a[0]) * dx + (y - a[1]) * dy) / n))
    return math.hypot(x - (a[0] + k * dx), y - (a[1] + k * dy))


@pytest.mark.parametrize("name", list(VIEWPORTS))
def test_the_arm_reaches_for_the_toy_on_a_phone_and_a_desktop(server, session, name):
    """The level's title (no robot), the arm drawn at its start over the table, ▶: the arm reaches
    the toy, the results card comes (its words are the hand's), the arm drawn where the last
    frame has it; no page error, every request to this server."""
    width, height, mobile, shot = VIEWPORTS[name]
    s = session(seed=1)
    with child_page(width, height, mobile=mobile) as page:
        open_play(page, server, s)
        page.wait_for_timeout(300)
        info = page.evaluate("window.bindbot.info")
        assert info["level"]["body"] == "arm" and info["arm"]["upper_m"] == 0.32
        title = page.locator("#title").text_content()
        assert title == "Grasp the toy" and "robot" not in title.lower()
        assert page.locator("#arena").get_attribute("aria-label").startswith("The table, the arm on it.")
        if not mobile:  # a click on the cup (a circle) names it a cup, not a block
            cup = next(i for i in page.evaluate("window.bindbot.frame.items") if i["kind"] == "circle")
            page.evaluate("Sounds.configure({...window.bindbot.settings, speech: true})")  # as the therapist may set it
            page.mouse.click(*client_point(page, cup["x"], cup["y"]))
            page.wait_for_function("window.bindbot.spoken.some(s => s.text === 'Cup')", timeout=5_000)
        frame = page.evaluate("window.bindbot.frame")
        assert frame["state"] == "ready"
        assert math.dist(frame["arm"]["elbow"], START_ELBOW) < 0.005 and math.dist(frame["arm"]["hand"], START_PALM) < 0.005
        assert_arm_drawn(page, START_ELBOW, START_PALM)
        (page.tap if mobile else page.click)("#go")
        page.wait_for_function("window.bindbot.frame.state === 'running'")
        page.wait_for_function("window.bindbot.view.trail.length > 3")
        page.wait_for_selector("#done[open]", timeout=25_000)
        page.wait_for_timeout(1400)  # the card's entrance, the toy's burst and the arena's redraw beside it
        frame = page.evaluate("window.bindbot.frame")
        assert frame["state"] == "reached"
        toy = next(i for i in frame["items"] if i["kind"] == "target")
        assert math.dist(frame["arm"]["hand"], (toy["x"], toy["y"])) < 0.08, (frame["arm"], toy)
        assert_arm_drawn(page, frame["arm"]["elbow"], frame["arm"]["hand"])
        message = page.locator("#done-message").text_content()
        assert message and "robot" not in message.lower(), message
        # the whole table (the arm's path with it) is drawn inside the canvas beside the card
        canvas = page.locator("#arena").bounding_box()
        for corner in ((-0.6, -0.1), (0.6, 0.7)):
            x, y = client_point(page, *corner)
            assert canvas["x"] - 1 <= x <= canvas["x"] + canvas["width"] + 1 and canvas["y"] - 1 <= y <= canvas["y"] + canvas["height"] + 1
        page.screenshot(path=str(SHOTS / shot))
        assert page.requests and all(url.startswith((server.url, server.ws_url, "data:")) for url in page.requests), page.requests
        assert page.errors == []


def test_tap_placed_pieces_keep_off_the_arms_start_and_the_body(server, session):
    """A toy and two blocks tapped in from the tray land where nothing is: off the whole arm at
    its start posture (upper arm, forearm, palm) and off the child's body at the table's edge."""
    s = session(seed=2)
    with child_page() as page:
        open_play(page, server, s)
        for selector, count in (("#star", 3), ("#block", 4), ("#block", 5)):
            page.click(selector)
            page.wait_for_function(f"window.bindbot.frame.items.length === {count}")
        placed = page.evaluate("window.bindbot.frame.items")[2:]
        assert [p["kind"] for p in placed] == ["target", "box", "box"]
        arm = [(SHOULDER, START_ELBOW, UPPER_W / 2), (START_ELBOW, START_PALM, FOREARM_W / 2), (START_PALM, START_PALM, PALM_R)]
        for item in placed:
            own = page.evaluate("(item) => window.bindbot.view.reach(item)", item)
            for a, b, r in arm + BODY:
                assert segment_distance(item["x"], item["y"], a, b) >= r + own + 0.01, (item, a, b)
        assert_arm_drawn(page, START_ELBOW, START_PALM)
        assert page.errors == []


def test_tapped_blocks_find_room_at_a_table_of_five_toys_without_a_refusal(server, session):
    """Five toys in an arc: every block tapped in is placed at once where the server takes it (the
    page keeps the level's rules: no block within the grasp clearance of the arm holding a toy,
    no toy the joints cannot reach). An outside review saw 6 of 6 taps say "no room" and 72
    refusals in the record, the page not knowing the rules (53 refusals on the built-in level)."""
    level = server.client.get("/api/levels/grasp-the-toy").json()
    level = {**level, "name": "fan", "items": [{"kind": "target", "x": x, "y": y} for x, y in ((-0.35, 0.5), (-0.15, 0.6), (0.05, 0.62), (0.25, 0.55), (0.45, 0.4))]}
    s = session(level=level, seed=2)
    with child_page() as page:
        open_play(page, server, s)
        for count in range(6, 10):
            page.click("#block")
            page.wait_for_function(f"window.bindbot.frame.items.length === {count}", timeout=10_000)
        assert "no room" not in page.inner_text("#say")
        page.click("#star")  # a sixth toy: the level's limit is five, said at once, nothing tried
        page.wait_for_function("document.getElementById('say').textContent.includes('enough stars')", timeout=5_000)
    events = server.client.get(f"/api/sessions/{s['id']}").json()["events"]
    assert [e for e in events if e["type"] == "refused"] == []
    # and on the built-in level, three toys and three blocks tapped in: none refused either
    s = session(seed=2)
    with child_page() as page:
        open_play(page, server, s)
        for count, selector in enumerate(("#star", "#block", "#star", "#block", "#star", "#block"), start=3):
            page.click(selector)
            page.wait_for_function(f"window.bindbot.frame.items.length === {count}", timeout=10_000)
    events = server.client.get(f"/api/sessions/{s['id']}").json()["events"]
    assert [e["reason"] for e in events if e["type"] == "refused"] == []


def drawn_with_and_without_the_fan(page, points) -> dict:
    """The canvas's colours at world points (m), drawn once with the fan off and once as set,
    in one go (no frame comes in between)."""
    return page.evaluate(
        """(points) => { const v = window.bindbot.view, fan = v.fan, out = {};
             const read = () => points.map(([x, y]) => { const [px, py] = v.px(x, y);
               return Array.from(v.ctx.getImageData(Math.round(px), Math.round(py), 1, 1).data.slice(0, 3)); });
             v.fan = "off"; v.draw(); out.off = read();
             v.fan = fan; v.draw(); out.on = read(); return out; }""",
        points,
    )


def test_the_palms_steering_field_is_a_fan_round_the_palm_on_a_phone(server, session):
    """Under way (then stopped, so the frame stands still) the steering field's strongest
    direction is drawn as a fan's wedge out from the palm (greener than the table with the fan
    off), and its decision as a short orange line out of the palm's edge."""
    s = session(seed=1)
    with child_page(390, 844, mobile=True) as page:
        open_play(page, server, s)
        angles = page.evaluate("window.bindbot.info.arm.steering_angles_deg")
        assert angles == [5.0 * j for j in range(72)]
        page.tap("#go")
        page.wait_for_function(
            "window.bindbot.frame.state === 'running' && window.bindbot.view.trail.length > 3"
            " && window.bindbot.frame.arm.steering.decision_deg !== null && Math.max(...window.bindbot.frame.arm.steering.u) > 0"
        )
        page.tap("#stop")
        page.wait_for_function("window.bindbot.frame.state === 'stopped'")
        page.wait_for_timeout(400)  # the drawn arm catches up with the last frame
        steering, hand = page.evaluate("window.bindbot.frame.arm.steering"), page.evaluate("window.bindbot.view.armPose().hand")
        assert len(steering["u"]) == len(steering["input"]) == 72
        assert math.dist(hand, page.evaluate("window.bindbot.frame.arm.hand")) < 1e-3  # (the frame rounds it)
        peak = angles[max(range(72), key=lambda j: steering["u"][j])]
        act = 1 / (1 + math.exp(-max(steering["u"])))
        # the wedge (soft fan: 0.08 + 0.16 act m long) beyond the decision's line, and the line itself
        line_m = PALM_R + max(0.05, 14 * page.evaluate("window.bindbot.view.metresPerPixel()"))
        out = (line_m + 0.08 + 0.16 * act) / 2

        def at(r, deg):
            return [hand[0] + r * math.cos(math.radians(deg)), hand[1] + r * math.sin(math.radians(deg))]

        colours = drawn_with_and_without_the_fan(page, [at(out, peak), at((PALM_R + line_m) / 2, steering["decision_deg"])])
        (wedge_off, line_off), (wedge_on, line_on) = colours["off"], colours["on"]
        def greener(c):  # the fan's colour is (32, 140, 120): green over red
            return c[1] - c[0]

        assert greener(wedge_on) > greener(wedge_off) + 40, (wedge_off, wedge_on)
        assert near(line_on, NOSE, 24) and not near(line_off, NOSE, 24), (line_off, line_on)
        assert page.errors == []


def test_an_arm_level_kept_without_a_title_is_headed_in_the_arms_words(server, session):
    """"Keep the layout as level" with no title: the child's page headed the table, the arm and
    the toy "Help the robot find the star"."""
    played = session()
    kept = server.client.post("/api/levels/keep", json={"session": played["id"], "name": "arm-untitled"})
    assert kept.status_code == 201, kept.text
    s = session(level="arm-untitled")
    with child_page() as page:
        open_play(page, server, s)
        assert page.inner_text("#title") == "Help the arm grasp the toy"
