"""The REST API: validation (422 naming the field, nothing changed), login (401, rate limit),
and each therapist seeing only their own records (404 for anyone else's)."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from app.cli.main import main
from app.web.main import Settings, create_app
from support import PASSWORD, add_therapist, ask, login


def test_health_and_docs(app):
    with TestClient(app) as client:
        health = client.get("/api/health").json()
        assert health["status"] == "ok" and health["store"]["ok"] and health["engine_workers"] >= 1
        assert client.get("/docs").status_code == 200
        assert "/api/sessions" in client.get("/openapi.json").json()["paths"]


# docs/web.md: every other route needs the cookie (logout only drops it, logged in or not)
PUBLIC = {"/api/health", "/api/login", "/api/logout", "/api/play/{code}"}
SAMPLE = {"code": "C-1", "name": "typical", "session_id": "1", "plan_id": "1"}


def _api_routes() -> list[tuple[str, str]]:
    """Every REST route the app declares (its OpenAPI paths), so a new route cannot slip past."""
    paths = create_app(Settings(database_url="sqlite://", engine_workers=0)).openapi()["paths"]
    return [(method, path) for path, operations in paths.items() for method in operations]


def test_the_route_list_is_the_apps():
    routes = _api_routes()
    assert ("get", "/api/play-settings") in routes and ("post", "/api/compare") in routes
    assert {path for _, path in routes} >= PUBLIC


def test_protected_routes_need_alogin(app):
    protected = [r for r in _api_routes() if r[1] not in PUBLIC]
    with TestClient(app) as client:
        answers = {
            (method, path): client.request(method, re.sub(r"{(\w+)}", lambda m: SAMPLE[m.group(1)], path), json={}).status_code
            for method, path in protected
        }
    assert len(answers) >= 25 and set(answers.values()) == {401}, {k: v for k, v in answers.items() if v != 401}


def test_no_default_account_and_wrong_password(app):
    with TestClient(app) as client:
        assert client.post("/api/login", json={"username": "admin", "password": "admin"}).status_code == 401
        assert client.post("/api/login", json={"username": "ana", "password": "wrong password"}).status_code == 401
        assert client.get("/api/me").status_code == 401


def test_login_cookie_is_http_only(app):
    with TestClient(app) as client:
        response = client.post("/api/login", json={"username": "ana", "password": PASSWORD})
        cookie = response.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=strict" in cookie
        assert client.get("/api/me").json()["username"] == "ana"
        client.post("/api/logout")
        assert client.get("/api/me").status_code == 401


def test_login_attempts_are_rate_limited(app):
    with TestClient(app) as client:
        for _ in range(5):
            assert client.post("/api/login", json={"username": "ana", "password": "nope nope"}).status_code == 401
        response = client.post("/api/login", json={"username": "ana", "password": PASSWORD})
        assert response.status_code == 429  # even the right password waits now
        assert int(response.headers["retry-after"]) > 0


def _error(response) -> str:
    assert response.status_code == 422, response.text
    return response.json()["error"]


def test_bad_child_is_422_and_adds_nothing(ana):
    assert "code" in _error(ana.post("/api/children", json={"code": "has space", "nickname": "Kim"}))
    assert "nickname" in _error(ana.post("/api/children", json={"code": "C-1", "nickname": "x" * 41}))
    assert "name" in _error(ana.post("/api/children", json={"code": "C-1", "name": "Real Name"}))
    assert ana.get("/api/children").json() == []


def test_bad_session_bodies_are_422_and_record_nothing(ana):
    assert "profile.visual_delay_s" in _error(ana.post("/api/sessions", json={"profile": {"visual_delay_s": 9.0}}))
    assert "level: " in _error(ana.post("/api/sessions", json={"level": "no-such-level"}))
    assert "seed" in _error(ana.post("/api/sessions", json={"seed": -1}))
    assert "level." in _error(ana.post("/api/sessions", json={"level": {"name": "x", "arena": {"xmin": 0, "ymin": 0, "xmax": 0.1, "ymax": 1}}}))
    assert ana.get("/api/sessions").json() == []
    assert ana.get("/api/sessions/live").json() == []


def test_bad_profile_is_422_and_stores_nothing(ana):
    assert "window_s" in _error(ana.post("/api/profiles", json={"name": "slow", "window_s": 0.0}))
    assert "name" in _error(ana.post("/api/profiles", json={"name": "typical"}))
    assert ana.get("/api/profiles").json()["custom"] == []
    assert ana.post("/api/profiles", json={"name": "slow-vision", "visual_delay_s": 0.6}).status_code == 201
    assert [p["name"] for p in ana.get("/api/profiles").json()["custom"]] == ["slow-vision"]


def test_bad_command_is_422_and_changes_nothing(ana):
    started = ana.post("/api/sessions", json={"level": "reach-the-star"}).json()
    before = ask(ana, started["id"])["items"]
    error = _error(ana.post(f"/api/sessions/{started['id']}/commands", json={"place": {"kind": "target", "x": 99.0, "y": 0.2}}))
    assert error.startswith("place.x")
    assert "go" in _error(ana.post(f"/api/sessions/{started['id']}/commands", json={"go": True, "stop": True}))
    after = ask(ana, started["id"])
    assert after["items"] == before and after["state"] == "ready"


def _refusal(response) -> tuple[str, str | None]:
    assert response.status_code == 422, response.text
    return response.json()["error"], response.json()["field"]


JSON = {"content-type": "application/json"}


def test_refusals_name_what_the_person_wrote_and_nothing_internal(ana):
    """An outside review's cases: each error is a sentence about the body or the field the person
    sent (no pydantic names, no Python reprs, one path style), and strict values stay strict."""
    post = lambda path, **kw: _refusal(ana.post(path, **kw))
    assert post("/api/sessions", content=b"not json", headers=JSON) == ("the body is not valid JSON (Expecting value at character 0)", None)
    assert post("/api/children", content=b"", headers=JSON) == ("the body is empty; send a JSON object", None)
    # bodies FastAPI could not parse at all were its bare 400 "There was an error parsing the body"
    assert post("/api/levels/keep", content=b'{"session": 1, "name": "x", "title": "\xff\xfe"}', headers=JSON) == (
        "the body is not UTF-8 text (byte 0xff at position 38); send JSON as UTF-8", None)
    assert post("/api/sessions", content=b'{"seed": ' + b"9" * 5000 + b"}", headers=JSON)[0].endswith("a number in it has too many digits")
    assert post("/api/sessions", content=b"[" * 100_000, headers=JSON)[0].endswith("nested too deeply")
    assert post("/api/children", content=b'{"code": "C-1"}', headers={"content-type": "text/plain"})[1] is None
    assert "b'" not in post("/api/children", content=b'{"code": "C-1"}', headers={"content-type": "text/plain"})[0]
    assert post("/api/sessions", json={"level": "L" * 41}) == ("level: must be at most 40 characters (got 'LLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLLL')", "level")
    assert post("/api/sessions", json={"level": 5}) == ("level: must be a string or an object (got 5)", "level")
    assert post("/api/sessions", json={"plan": [{"level": "free-play"}, {"level": 5}]})[1] == "plan[1].level"
    assert post("/api/sessions", json={"plan": [{"level": "free-play"}, {"level": "free-play", "profile": "nope"}]})[1] == "plan[1].profile"
    assert post("/api/sessions", json={"seed": "3"}) == ("seed: must be an integer (got '3')", "seed")  # as /api/compare
    assert post("/api/children", json={"code": "C-9", "nickname": "a\u0000b"})[1] == "nickname"
    assert post("/api/children", json={"code": "C-9", "nickname": "two\nlines"})[1] == "nickname"
    for sneaky in ("a\u0085b", "a\u2028b", "a\x7fb"):  # C1 controls and Unicode's line separator too
        assert post("/api/children", json={"code": "C-9", "nickname": sneaky})[1] == "nickname", sneaky
    long = post("/api/children", json={"code": "C-9", "nickname": "x" * 100})[0]
    assert long.endswith("...')") and len(long) < 140  # cut short inside its quotes
    assert "UUID" in _refusal(ana.get("/api/plans/0"))[0]
    assert _compare(ana, level="around-the-block", picture="yes").status_code == 422
    assert ana.get("/api/children").json() == [] and ana.get("/api/sessions").json() == []

    started = ana.post("/api/sessions", json={"level": "reach-the-star"}).json()
    for body, field in (({"go": 1}, "go"), ({"stop": 1.0}, "stop"), ({"tune": {}}, "tune"), ({"tune": {"window_s": None}}, "tune.window_s")):
        assert _refusal(ana.post(f"/api/sessions/{started['id']}/commands", json=body))[1] == field, body
    for body, field in (({"fan": None}, "fan"), ({}, None)):
        assert _refusal(ana.put(f"/api/sessions/{started['id']}/settings", json=body))[1] == field, body
    snapshot = ask(ana, started["id"])
    assert snapshot["state"] == "ready" and snapshot["profile"] == "typical"
    assert ask(ana, started["id"], "result").events == []  # nothing was recorded


def test_a_session_from_start_to_summary(ana):
    assert ana.post("/api/children", json={"code": "C-0042", "nickname": "Sky"}).status_code == 201
    started = ana.post("/api/sessions", json={"child": "C-0042", "level": "reach-the-star", "profile": "visual-delayed", "seed": 3})
    assert started.status_code == 201, started.text
    session = started.json()
    assert session["play_url"] == f"/play/{session['code']}" and session["profile"] == "visual-delayed"
    # the play code opens the game without a login
    child = TestClient(ana.app)  # no cookie; not entered, so the app's lifespan is not run twice
    info = child.get(f"/api/play/{session['code']}").json()
    assert info["level"]["name"] == "reach-the-star" and len(info["field_angles_deg"]) == 72
    assert "profile" not in info
    assert child.get("/api/play/NOPE1234").status_code == 404
    assert child.get(f"/api/sessions/{session['id']}").status_code == 401
    events = ana.post(f"/api/sessions/{session['id']}/commands", json={"tune": {"visual_delay_s": 0.25}}).json()["events"]
    assert events[0]["type"] == "profile_changed" and events[0]["settings"]["visual_delay_s"] == 0.25
    assert ana.post(f"/api/sessions/{session['id']}/commands", json={"go": True}).json()["events"][0]["type"] == "started"
    summary = ana.post(f"/api/sessions/{session['id']}/end").json()["summary"]
    assert summary["level"] == "reach-the-star"
    record = ana.get(f"/api/sessions/{session['id']}").json()
    assert record["state"] == "finished" and record["live"] is None
    picture = ana.get(f"/api/sessions/{session['id']}/summary.png")
    assert picture.status_code == 200 and picture.content[:8] == b"\x89PNG\r\n\x1a\n"
    progress = ana.get("/api/children/C-0042/progress").json()
    assert progress["finished"] == 1
    exported = ana.get("/api/children/C-0042/export").json()
    assert exported["child"]["code"] == "C-0042" and len(exported["sessions"]) == 1
    deleted = ana.delete("/api/children/C-0042").json()
    assert deleted["sessions"] == 1
    assert ana.get("/api/children/C-0042").status_code == 404


def test_two_therapists_cannot_see_each_others_records(app, ana):
    ana.post("/api/children", json={"code": "C-7", "nickname": "Mo"})
    ana.post("/api/profiles", json={"name": "anas-profile", "proprio_delay_s": 0.4})
    session = ana.post("/api/sessions", json={"child": "C-7"}).json()
    ben = login(app, "ben", enter=False)
    try:
        assert ben.get("/api/children").json() == []
        assert ben.get("/api/sessions").json() == []
        assert ben.get("/api/sessions/live").json() == []
        for method, path in [
            ("get", "/api/children/C-7"),
            ("get", "/api/children/C-7/export"),
            ("get", "/api/children/C-7/progress"),
            ("delete", "/api/children/C-7"),
            ("get", f"/api/sessions/{session['id']}"),
            ("get", f"/api/sessions/{session['id']}/export"),
            ("get", f"/api/sessions/{session['id']}/summary.png"),
            ("post", f"/api/sessions/{session['id']}/end"),
            ("get", "/api/profiles/anas-profile"),
        ]:
            assert ben.request(method, path).status_code == 404, path
        assert ben.post(f"/api/sessions/{session['id']}/commands", json={"go": True}).status_code == 404
        assert ben.post("/api/sessions", json={"child": "C-7"}).status_code == 404
        assert ben.post("/api/sessions", json={"profile": "anas-profile"}).status_code == 422
        # nothing of ana's changed
        assert ana.get("/api/children/C-7").status_code == 200
        assert ask(ana, session["id"])["state"] == "ready"
    finally:
        ben.close()


def test_live_session_limit_is_a_clear_refusal(database_url):
    from app.web.live import Limits

    add_therapist(database_url, "ana")
    app = create_app(Settings(database_url=database_url, limits=Limits(max_live_sessions=2)))
    client = login(app, "ana")
    try:
        assert client.post("/api/sessions", json={}).status_code == 201
        assert client.post("/api/sessions", json={}).status_code == 201
        refused = client.post("/api/sessions", json={})
        assert refused.status_code == 503 and "limit" in refused.json()["detail"]
        assert len(client.get("/api/sessions").json()) == 2  # the refused one left no record
    finally:
        client.__exit__(None, None, None)


def test_therapist_create_command(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    secret = tmp_path / "pw"
    secret.write_text("a long enough password\n")
    assert main(["therapist", "create", "dana", "--password-file", str(secret), "--database", url]) == 0
    assert main(["therapist", "create", "dana", "--password-file", str(secret), "--database", url]) == 2
    assert "exists already" in capsys.readouterr().err
    # a reset names an account that exists: it never creates one
    assert main(["therapist", "create", "nobody", "--reset-password", "--password-file", str(secret), "--database", url]) == 2
    assert "no therapist 'nobody'" in capsys.readouterr().err
    short = tmp_path / "short"
    short.write_text("short\n")
    assert main(["therapist", "create", "eve", "--password-file", str(short), "--database", url]) == 2
    app = create_app(Settings(database_url=url))
    with TestClient(app) as client:
        assert client.post("/api/login", json={"username": "dana", "password": "a long enough password"}).status_code == 200
        assert client.post("/api/login", json={"username": "eve", "password": "short"}).status_code == 401
        assert client.post("/api/login", json={"username": "nobody", "password": "a long enough password"}).status_code == 401
    from game.store import Store
    from sqlalchemy import select
    from game.store.models import Therapist

    store = Store(url)
    with store.transaction() as db:
        digest = db.scalar(select(Therapist.password_hash).where(Therapist.username == "dana"))
    store.close()
    assert digest.startswith("$argon2id$") and "a long enough password" not in digest


# ---------------------------------------------------------------------------------- compare
def _compare(client, **body):
    return client.post("/api/compare", json={"profile_a": "typical", "profile_b": "proprio-delayed", "seed": 0, **body})


def test_compare_needs_alogin(app):
    with TestClient(app) as client:
        assert _compare(client, level="around-the-block").status_code == 401


def test_bad_compare_bodies_are_422_naming_the_field_and_record_nothing(ana):
    assert _error(_compare(ana, level="around-the-block", profile_b="no-such-profile")).startswith("profile_b")
    assert _error(_compare(ana, level="around-the-block", profile_a={"name": "x", "visual_delay_s": 9.0})).startswith("profile_a.visual_delay_s")
    assert _error(_compare(ana, level="around-the-block", seed="three")).startswith("seed")
    assert _error(_compare(ana, level="around-the-block", seed=1.5)).startswith("seed")
    assert _error(_compare(ana, level="around-the-block", seed=-1)).startswith("seed")
    assert _error(_compare(ana, level="no-such-level")).startswith("level")
    assert _error(_compare(ana)).startswith("level")
    assert _error(_compare(ana, level="around-the-block", session=1)).startswith("level")
    assert "colour" in _error(_compare(ana, level="around-the-block", colour="red"))
    assert ana.get("/api/sessions").json() == []


def test_compare_typical_with_proprio_delayed_around_the_block(ana):
    response = _compare(ana, level="around-the-block", seed=0)
    assert response.status_code == 200, response.text
    data = response.json()
    a, b = data["a"], data["b"]
    assert a["profile"]["name"] == "typical" and b["profile"]["name"] == "proprio-delayed"
    assert a["outcome"] == "reached" and a["reached"] and a["collisions"] == 0 and a["stars"] >= 1
    assert b["collisions"] >= 1 and len(b["bumps"]) == b["collisions"]
    for side in (a, b):
        assert side["time_to_target_s"] is None or side["time_to_target_s"] > 0
        assert side["path_length_m"] > 0.1
        assert 2 <= len(side["trajectory"]) <= 402 and len(side["trajectory"][0]) == 4
        assert side["trajectory"][0][0] == 0.0
    assert data["summary"]["collisions"] == [a["collisions"], b["collisions"]]
    assert data["level"]["name"] == "around-the-block" and data["items"]
    import base64

    assert base64.b64decode(data["picture"])[:8] == b"\x89PNG\r\n\x1a\n"
    assert ana.get("/api/sessions").json() == []  # a comparison records nothing
    # the same comparison again: the same numbers (deterministic for a seed)
    again = _compare(ana, level="around-the-block", seed=0, picture=False).json()
    assert again["a"]["trajectory"] == a["trajectory"] and again["picture"] is None


def _arm_at_the_end(profile: str, seed: int = 0):
    """The engine's own arm after the comparison's script (go at t = 0, until reached or the time
    limit) on grasp-the-toy: (shoulder, elbow) rad, the elbow's and the palm's points."""
    from game.levels import builtin_level
    from game.profiles import builtin_profile
    from game.session import PlaySession

    session = PlaySession(builtin_level("grasp-the-toy"), builtin_profile(profile), seed)
    session.apply({"go": True})
    while session.state == "running":
        session.step()
    body = session.sim.body
    return body.joints(), body.elbow(), body.hand()


def test_compare_on_the_arm_carries_each_sides_end_posture_from_the_engine(ana):
    """An arm level's comparison says where each arm ended (its joints, elbow and palm: the
    engine's, not the start posture) and its joints along the path; an e-puck's has no arm."""
    import math

    data = _compare(ana, level="grasp-the-toy", seed=0, picture=False).json()
    assert data["arm"]["upper_m"] == 0.32 and data["arm"]["forearm_m"] == 0.33  # the engine's geometry, to draw with
    for key, profile in (("a", "typical"), ("b", "proprio-delayed")):
        side = data[key]
        (q1, q2), elbow, hand = _arm_at_the_end(profile)
        end = side["arm"]["end"]
        assert end["shoulder_deg"] == pytest.approx(math.degrees(q1), abs=0.01), key
        assert end["elbow_deg"] == pytest.approx(math.degrees(q2), abs=0.01), key
        assert math.dist(end["elbow"], elbow) < 1e-3 and math.dist(end["hand"], hand) < 1e-3, (key, end)
        assert math.dist(end["hand"], side["trajectory"][-1][1:3]) < 1e-3  # where the drawn path ends
        assert math.dist(end["hand"], (0.0818, 0.1778)) > 0.2  # not the start posture's palm
        joints = side["arm"]["joints_deg"]
        assert len(joints) == len(side["trajectory"]) and joints[-1] == [end["shoulder_deg"], end["elbow_deg"]]
        assert joints[0] == pytest.approx([-10.0, 145.0], abs=0.05)  # the start posture
    puck = _compare(ana, level="around-the-block", seed=0, picture=False).json()
    assert "arm" not in puck and "arm" not in puck["a"] and "arm" not in puck["b"]


def test_compare_on_a_sessions_layout(app, ana):
    session = ana.post("/api/sessions", json={"level": "free-play", "seed": 1}).json()
    sid = session["id"]
    placed = ana.post(f"/api/sessions/{sid}/commands", json={"place": {"kind": "target", "x": 0.45, "y": 0.1}})
    assert placed.status_code == 200, placed.text
    live = _compare(ana, session=sid, profile_b="visual-delayed").json()
    assert live["layout"] == "session" and [i["kind"] for i in live["items"]].count("target") == 1
    assert live["a"]["reached"]
    # a finished session: its last layout
    ana.post(f"/api/sessions/{sid}/end")
    ended = _compare(ana, session=sid, profile_b="visual-delayed", picture=False).json()
    assert ended["items"] == live["items"] and ended["a"]["trajectory"] == live["a"]["trajectory"]
    assert len(ana.get("/api/sessions").json()) == 1
    # someone else's session is 404, like one that does not exist
    ben = login(app, "ben", enter=False)
    try:
        assert _compare(ben, session=sid).status_code == 404
        assert _compare(ben, session=99999).status_code == 404
    finally:
        ben.close()


def test_a_level_kept_from_before_the_arm_rules_opens_and_starting_it_says_to_edit_it(ana):
    """A therapist's level saved before the arm's reach rule (its toy past the shoulder's range)
    was a 500 to open and reset the connection to start: it opens as kept, and a new session on
    it is a 422 naming the rule and asking for an edit; nothing starts."""
    from game.levels import builtin_level, recorded_level

    old = {key: value for key, value in builtin_level("grasp-the-toy").to_json().items() if key != "rules"}
    old = {**old, "name": "old-arm", "items": [{"kind": "target", "x": 0.45, "y": 0.1}]}
    ana.app.state.store.save_level(recorded_level(old), therapist="ana")
    shown = ana.get("/api/levels/old-arm")
    assert shown.status_code == 200 and shown.json()["rules"] == 1
    listed = ana.get("/api/levels").json()
    assert "old-arm" in [level["name"] for level in listed["custom"]] and "shoulder turns" in listed["needs_edit"]["old-arm"]
    started = ana.post("/api/sessions", json={"level": "old-arm"})
    assert started.status_code == 422, started.text
    assert "shoulder turns" in started.text and "edit it" in started.text
    assert ana.get("/api/sessions/live").json() == []  # nothing started


def _old_level(name: str, items: list[dict]) -> dict:
    """An arm level as a store kept it before the current rules (no ``rules`` key)."""
    from game.levels import builtin_level

    old = {key: value for key, value in builtin_level("grasp-the-toy").to_json().items() if key != "rules"}
    return {**old, "name": name, "items": items}


def test_mending_a_level_from_before_the_rules_leaves_out_what_they_refuse(ana):
    """The page's way to edit a level kept from before the current rules: the block the arm
    grasping the toy would touch is left out (and named), the rest kept, and the level plays."""
    from game.levels import recorded_level

    toy = {"kind": "target", "x": -0.05, "y": 0.57, "radius": 0.03}
    cup = {"kind": "circle", "x": 0.3, "y": 0.45, "radius": 0.04}
    block = {"kind": "box", "x": -0.05, "y": 0.51, "width": 0.04, "height": 0.04}
    ana.app.state.store.save_level(recorded_level(_old_level("old-block", [toy, block, cup])), therapist="ana")
    assert "old-block" in ana.get("/api/levels").json()["needs_edit"]
    assert ana.post("/api/sessions", json={"level": "old-block"}).status_code == 422

    mended = ana.post("/api/levels/old-block/mend")
    assert mended.status_code == 200, mended.text
    body = mended.json()
    assert len(body["left_out"]) == 1 and body["left_out"][0].startswith("box at (-0.05, 0.51)") and "too near item 1" in body["left_out"][0]
    assert [item["kind"] for item in body["level"]["items"]] == ["target", "circle"] and body["level"]["rules"] == 2
    assert "old-block" not in ana.get("/api/levels").json()["needs_edit"]
    kept = ana.get("/api/levels/old-block").json()
    assert kept["items"] == body["level"]["items"]
    started = ana.post("/api/sessions", json={"level": "old-block"})
    assert started.status_code == 201, started.text
    # the block listed before the toy it crowds: the toy stays, the block goes (it was "make it anew")
    ana.app.state.store.save_level(recorded_level(_old_level("block-first", [block, toy, cup])), therapist="ana")
    first = ana.post("/api/levels/block-first/mend")
    assert first.status_code == 200, first.text
    assert [item["kind"] for item in first.json()["level"]["items"]] == ["target", "circle"]
    assert first.json()["left_out"][0].startswith("box at (-0.05, 0.51), 0.04 x 0.04 m, left out for the toy after it")


def test_a_level_whose_last_toy_is_refused_cannot_be_mended_and_is_left_as_it_was(ana):
    from game.levels import recorded_level

    ana.app.state.store.save_level(recorded_level(_old_level("old-arm", [{"kind": "target", "x": 0.45, "y": 0.1}])), therapist="ana")
    before = ana.get("/api/levels/old-arm").json()
    refused = ana.post("/api/levels/old-arm/mend")
    assert refused.status_code == 422 and "shoulder turns" in refused.text and "make it anew" in refused.text
    assert ana.get("/api/levels/old-arm").json() == before
    assert ana.post("/api/levels/grasp-the-toy/mend").status_code == 422  # a built-in follows the rules already
    assert ana.post("/api/levels/nothing-here/mend").status_code == 404


def test_a_sessions_layout_is_kept_as_a_level(app, ana):
    """The page's "Keep the layout as level": a live session's layout as it is now, under the
    current rules, replacing a level of that name; someone else's session is 404."""
    sid = ana.post("/api/sessions", json={"level": "free-play", "seed": 1}).json()["id"]
    placed = ana.post(f"/api/sessions/{sid}/commands", json={"place": {"kind": "box", "x": 0.45, "y": 0.1, "width": 0.1, "height": 0.05}})
    assert placed.status_code == 200, placed.text
    kept = ana.post("/api/levels/keep", json={"session": sid, "name": "my-box", "title": "A box"})
    assert kept.status_code == 201, kept.text
    level = ana.get("/api/levels/my-box").json()
    assert level["title"] == "A box" and level["rules"] == 2
    assert {"kind": "box", "x": 0.45, "y": 0.1} .items() <= level["items"][-1].items()
    again = ana.post("/api/levels/keep", json={"session": sid, "name": "my-box", "title": "Renamed"})
    assert again.status_code == 201 and ana.get("/api/levels/my-box").json()["title"] == "Renamed"
    assert [lv["name"] for lv in ana.get("/api/levels").json()["custom"]].count("my-box") == 1
    for bad, words in [({"name": "Bad Name"}, "name"), ({"name": "free-play"}, "built-in"), ({"name": "x", "title": "a\u202eb"}, "direction")]:
        refused = ana.post("/api/levels/keep", json={"session": sid, **bad})
        assert refused.status_code == 422 and words in refused.text, refused.text
    ben = login(app, "ben", enter=False)
    try:
        assert ben.post("/api/levels/keep", json={"session": sid, "name": "mine"}).status_code == 404
        assert ben.get("/api/levels").json()["custom"] == []
    finally:
        ben.close()


def test_a_nickname_or_title_with_a_direction_override_is_refused(ana):
    """U+202E reversed the text after it in the page's table cell."""
    refused = ana.post("/api/children", json={"code": "C-9004", "nickname": "Sky\u202eyks"})
    assert refused.status_code == 422 and "overrides the text's direction" in refused.json()["error"]
    assert ana.get("/api/children").json() == []
    assert ana.post("/api/children", json={"code": "C-9005", "nickname": "سما"}).status_code == 201  # right-to-left text itself is fine


def test_a_nul_in_a_name_looked_up_is_bad_input_not_a_store_down(ana):
    """PostgreSQL refuses NUL in any text, a lookup too: that was a 503 "cannot be written"."""
    for path, body in (("/api/sessions", {"level": "my\u0000level"}), ("/api/sessions", {"profile": "p\u0000"}), ("/api/sessions", {"child": "C-\u0000"})):
        answer = ana.post(path, json=body)
        assert answer.status_code in (404, 422), (body, answer.status_code, answer.text)
    assert ana.get("/api/health").json()["status"] == "ok"


def test_a_kept_level_that_does_not_read_or_is_newer_is_listed_with_words_not_a_500(ana):
    from sqlalchemy import insert, select

    from game.store.models import LevelRecord, Therapist

    store = ana.app.state.store
    newer = {**_old_level("from-later", [{"kind": "target", "x": -0.05, "y": 0.57}]), "rules": 3}
    with store.transaction() as db:
        owner = db.scalar(select(Therapist).where(Therapist.username == "ana"))
        db.execute(insert(LevelRecord).values(name="not-an-object", therapist_id=owner.id, definition=[1, 2]))
        db.execute(insert(LevelRecord).values(name="from-later", therapist_id=owner.id, definition=newer))
    listed = ana.get("/api/levels")
    assert listed.status_code == 200, listed.text
    needs = listed.json()["needs_edit"]
    assert "not-an-object" in needs and "made by a newer bindbot (level rules 3" in needs["from-later"]


def test_an_account_name_with_a_trailing_newline_is_refused():
    """re.match's "$" matched before a final newline: "ana\\n" made a second account shown as "ana"."""
    from app.web.auth import AccountError, check_username

    check_username("ana")
    for bad in ("ana\n", "ana\r\n", "a", "Ana"):
        with pytest.raises(AccountError):
            check_username(bad)


def test_text_kept_before_the_override_rule_reads_and_plays_as_it_was_kept(ana):
    """The rule is for what a person types now: a level, a profile and a record kept with an
    override before it must still open, play, replay and compare (they were 422s)."""
    from game.levels import builtin_level, recorded_level
    from game.profiles import BUILTIN_PROFILES

    store = ana.app.state.store
    title = "Stars \u202eolleh"
    store.save_level(recorded_level({**builtin_level("reach-the-star").to_json(), "name": "rlo-level", "title": title}), therapist="ana")
    profile = BUILTIN_PROFILES["typical"].model_copy(update={"name": "rlo-profile", "title": "Slow \u202ewols"})
    store.save_profile(profile, therapist="ana")
    assert ana.get("/api/levels/rlo-level").json()["title"] == title
    assert ana.get("/api/profiles/rlo-profile").status_code == 200
    assert "rlo-level" not in ana.get("/api/levels").json()["needs_edit"]
    session = ana.post("/api/sessions", json={"level": "rlo-level", "profile": "rlo-profile", "seed": 1})
    assert session.status_code == 201, session.text
    sid = session.json()["id"]
    ana.post(f"/api/sessions/{sid}/commands", json={"go": True})
    assert ana.post(f"/api/sessions/{sid}/end").status_code == 200
    assert ana.get(f"/api/sessions/{sid}/summary.png").status_code == 200
    assert _compare(ana, session=sid, picture=False).status_code == 200
    # what is typed now is refused, naming where
    refused = ana.post("/api/levels", json={**builtin_level("reach-the-star").to_json(), "name": "new-one", "title": title})
    assert refused.status_code == 422 and "title" in refused.text and "overrides the text's direction" in refused.text
