"""Play v2 on the server: attempt lengths, the child's page settings (declared once, changed
live), bumps with their place, live changes named "custom (from ...)", sessions that end
themselves when nobody plays, stickers that carry across sessions, and session plans."""

from __future__ import annotations

import json
import time

from websockets.sync.client import connect

from game.play_settings import declarations
from support import add_therapist, ask, live_server, wait_until

AHEAD = {  # a star straight ahead, close: reached in a few seconds
    "name": "straight-ahead",
    "arena": {"xmin": -0.5, "xmax": 0.5, "ymin": -0.5, "ymax": 0.5},
    "start": {"x": -0.3, "y": 0.0, "heading_deg": 0.0},
    "items": [{"kind": "target", "x": 0.0, "y": 0.0}],
}
INTO_BLOCK = "around-the-block"  # the block between the start and the star (Fig. 8)


def wait_for(predicate, timeout: float = 30.0, every: float = 0.1):
    return wait_until(predicate, timeout, every=every)


def test_built_in_levels_default_to_45_s_attempts_and_the_quick_star_needs_half(ana):
    started = ana.post("/api/sessions", json={"level": "free-play"}).json()
    level = ask(ana, started["id"], "describe")["level"]
    assert started["attempt_s"] == 45 and level["time_limit_s"] == 45
    assert level["star_time_s"] == 22.5  # free-play's own 30 s quick star would reward a long detour
    given = ana.post("/api/sessions", json={"level": "reach-the-star", "attempt_s": 20}).json()
    assert given["attempt_s"] == 20 and ask(ana, given["id"], "describe")["level"]["star_time_s"] == 10
    bad = ana.post("/api/sessions", json={"level": "reach-the-star", "attempt_s": 2})
    assert bad.status_code == 422 and "attempt_s" in bad.json()["error"] and "5..600" in bad.json()["error"]


def test_settings_are_declared_once_and_change_live(ana):
    declared = {d["name"]: d for d in ana.get("/api/play-settings").json()}
    assert declared == {d["name"]: d for d in declarations()}
    assert declared["fan"]["choices"] == ["off", "soft", "clear"] and declared["idle_s"]["default"] == 120
    assert declared["speech"]["default"] is False and all(d["live"] for d in declared.values())
    started = ana.post("/api/sessions", json={"level": "free-play", "settings": {"fan": "clear"}}).json()
    assert started["settings"]["fan"] == "clear" and started["settings"]["speech"] is False
    info = ana.get(f"/api/play/{started['code']}").json()
    assert info["settings"]["fan"] == "clear" and info["attempt_s"] == 45 and info["plan"] is None and info["stickers"] == 0
    changed = ana.put(f"/api/sessions/{started['id']}/settings", json={"speech": True, "volume": 0.2})
    assert changed.status_code == 200 and changed.json()["settings"] == {**started["settings"], "speech": True, "volume": 0.2}
    for bad, field in (({"volume": 3}, "volume"), ({"fan": "loud"}, "fan"), ({"speech": "yes"}, "speech"), ({"colour": 1}, "colour")):
        answer = ana.put(f"/api/sessions/{started['id']}/settings", json=bad)
        assert answer.status_code == 422 and field in answer.json()["error"], answer.json()
    assert ana.get(f"/api/play/{started['code']}").json()["settings"]["volume"] == 0.2  # the bad ones changed nothing


def test_watchers_are_told_when_settings_change(tmp_path):
    url = f"sqlite:///{tmp_path / 'v2.db'}"
    add_therapist(url, "ana")
    with live_server(url) as server:
        client = server.login("ana")
        started = client.post("/api/sessions", json={"level": "free-play"}).json()
        with connect(f"{server.ws_url}/ws/play/{started['code']}") as ws:
            hello = json.loads(ws.recv(timeout=5))
            assert hello["type"] == "hello" and hello["settings"]["fan"] == "soft" and hello["attempt_s"] == 45
            client.put(f"/api/sessions/{started['id']}/settings", json={"fan": "off"})
            message = wait_for(lambda: (m := json.loads(ws.recv(timeout=5)))["type"] == "settings" and m)
            assert message["settings"]["fan"] == "off"


def test_a_bump_event_says_where_it_happened(ana):
    started = ana.post("/api/sessions", json={"level": INTO_BLOCK, "profile": "proprio-delayed"}).json()  # late free space: it bumps
    ana.post(f"/api/sessions/{started['id']}/commands", json={"go": True})
    snap = wait_for(lambda: (s := ask(ana, started["id"])) and any(e["type"] == "bump" for e in s["events"]) and s, timeout=60)
    bump = next(e for e in snap["events"] if e["type"] == "bump")
    box = next(i for i in ana.app.state.live.get(started["id"]).described["level"]["items"] if i["kind"] == "box")
    # the robot's centre, one body radius (3.5 cm) and a little off the block's edge
    assert abs(bump["x"] - box["x"]) <= box["width"] / 2 + 0.06 and abs(bump["y"] - box["y"]) <= box["height"] / 2 + 0.06


def test_a_live_change_is_named_custom_from_the_profile_everywhere(ana):
    started = ana.post("/api/sessions", json={"level": "free-play", "profile": "typical"}).json()
    events = ana.post(f"/api/sessions/{started['id']}/commands", json={"tune": {"visual_delay_s": 0.5}}).json()["events"]
    assert events[0]["profile"] == "custom (from typical)"
    assert ana.get("/api/sessions/live").json()[0]["profile"] == "custom (from typical)"
    assert ask(ana, started["id"])["profile"] == "custom (from typical)"
    again = ana.post(f"/api/sessions/{started['id']}/commands", json={"tune": {"window_s": 0.3}}).json()["events"]
    assert again[0]["profile"] == "custom (from typical)"  # still from typical, not from custom
    ana.post(f"/api/sessions/{started['id']}/end")
    row = next(r for r in ana.get("/api/sessions").json() if r["id"] == started["id"])
    assert row["profile"] == "custom (from typical)" and row["state"] == "finished"


def test_a_session_nobody_plays_ends_itself_as_abandoned_with_its_events_kept(ana):
    started = ana.post("/api/sessions", json={"level": "free-play", "settings": {"idle_s": 10}}).json()
    ana.post(f"/api/sessions/{started['id']}/commands", json={"place": {"kind": "target", "x": 0.3, "y": 0.3}})
    live = ana.app.state.live.get(started["id"])
    live.last_activity -= 7.0  # 7 of its 10 idle seconds have passed: not yet
    time.sleep(1.6)
    assert ana.app.state.live.get(started["id"]) is not None
    live.last_activity -= 5.0
    wait_for(lambda: ana.app.state.live.get(started["id"]) is None, timeout=5)
    shown = ana.get(f"/api/sessions/{started['id']}").json()
    assert shown["state"] == "abandoned" and shown["summary"]["ended_because"] == "abandoned"
    assert [e["type"] for e in shown["events"]] == ["item_changed", "ended"] and shown["events"][-1]["why"] == "abandoned"


def test_a_running_robot_is_not_idle(ana):
    started = ana.post("/api/sessions", json={"level": "free-play", "settings": {"idle_s": 10}}).json()
    ana.post(f"/api/sessions/{started['id']}/commands", json={"go": True})
    live = ana.app.state.live.get(started["id"])
    wait_for(lambda: live.state == "running", timeout=5)
    live.last_activity -= 100.0
    time.sleep(2.5)
    assert ana.app.state.live.get(started["id"]) is not None


def test_stickers_carry_across_a_childs_sessions_and_progress_ignores_unfinished_ones(ana):
    assert ana.post("/api/children", json={"code": "kid1", "nickname": "Fox"}).status_code == 201
    first = ana.post("/api/sessions", json={"level": AHEAD, "child": "kid1"}).json()
    ana.post(f"/api/sessions/{first['id']}/commands", json={"go": True})
    wait_for(lambda: ask(ana, first["id"])["state"] == "reached", timeout=60)
    ana.post(f"/api/sessions/{first['id']}/end")
    second = ana.post("/api/sessions", json={"level": AHEAD, "child": "kid1"}).json()
    assert ana.get(f"/api/play/{second['code']}").json()["stickers"] == 1
    progress = ana.get("/api/children/kid1/progress").json()
    assert progress["finished"] == 1 and progress["stars_total"] == first_stars(ana, first["id"])
    assert ana.get("/api/children/kid1/progress.png").status_code == 200


def first_stars(client, session_id: int) -> int:
    return client.get(f"/api/sessions/{session_id}").json()["stars"]


def test_deleting_a_child_with_a_live_session_says_what_to_do(ana):
    ana.post("/api/children", json={"code": "kid2"})
    ana.post("/api/sessions", json={"level": "free-play", "child": "kid2"})
    answer = ana.delete("/api/children/kid2")
    assert answer.status_code == 409 and "live session" in answer.json()["error"] and "end" in answer.json()["error"]
    assert answer.json()["sessions"] == [s["id"] for s in ana.get("/api/sessions/live").json()]
    taken = ana.post("/api/children", json={"code": "kid2"})
    assert taken.status_code == 409 and taken.json()["field"] == "code"


def test_a_two_level_plan_moves_on_under_one_code(tmp_path):
    url = f"sqlite:///{tmp_path / 'plan.db'}"
    add_therapist(url, "ana")
    with live_server(url) as server:
        client = server.login("ana")
        plan = [{"level": AHEAD, "profile": "typical", "attempt_s": 30}, {"level": "reach-the-star", "profile": "visual-delayed"}]
        bad = client.post("/api/sessions", json={"plan": plan, "level": "free-play"})
        assert bad.status_code == 422 and "plan" in bad.json()["error"]
        started = client.post("/api/sessions", json={"plan": plan}).json()
        assert started["plan"]["step"] == 1 and started["plan"]["of"] == 2 and started["attempt_s"] == 30
        code = started["code"]
        with connect(f"{server.ws_url}/ws/play/{code}") as child, connect(
            f"{server.ws_url}/ws/sessions/{started['id']}", additional_headers={"Cookie": cookie(client)}
        ) as owner:
            assert json.loads(child.recv(timeout=5))["plan"] == {"step": 1, "of": 2}
            child.send(json.dumps({"next": True}))
            refused = wait_for(lambda: (m := json.loads(child.recv(timeout=5)))["type"] != "frame" and m)
            assert refused["type"] == "refused" and "finish this level" in refused["reason"]
            child.send(json.dumps({"go": True}))
            wait_for(lambda: (m := json.loads(child.recv(timeout=5)))["type"] == "frame" and m["state"] == "reached", timeout=60, every=0)
            child.send(json.dumps({"ref": 7, "command": {"next": True}}))
            said = []  # every message but frames, to the end of the socket: the ack came only sometimes
            while not said or said[-1]["type"] != "closed":
                message = json.loads(child.recv(timeout=5))
                if message["type"] != "frame":
                    said.append(message)
            told = next(m for m in said if m["type"] == "next")
            assert told["step"] == 2 and told["of"] == 2 and told["session"] is None
            acked = [m for m in said if m["type"] == "ack"]
            assert len(acked) == 1 and acked[0]["ref"] == 7 and acked[0]["next"] == {"step": 2, "of": 2}, said
            to_owner = wait_for(lambda: (m := json.loads(owner.recv(timeout=5)))["type"] == "next" and m, every=0)
            assert to_owner["session"] != started["id"]
            assert said[-1]["why"] == "next"
        info = client.get(f"/api/play/{code}").json()  # the same code now plays step 2
        assert info["plan"] == {"step": 2, "of": 2} and info["level"]["name"] == "reach-the-star" and info["attempt_s"] == 45
        second = to_owner["session"]
        client.post(f"/api/sessions/{second}/end")
        shown = client.get(f"/api/plans/{started['plan']['id']}").json()
        assert [s["session_id"] for s in shown["steps"]] == [started["id"], second]
        assert [s["state"] for s in shown["steps"]] == ["finished", "finished"] and shown["done"] is True
        assert shown["steps"][0]["outcome"] == "reached" and shown["stars"] >= 1
        assert shown["steps"][1]["profile"] == "visual-delayed"
        first_record = client.get(f"/api/sessions/{started['id']}").json()
        assert first_record["summary"]["ended_because"] == "next" and first_record["plan"] == {"id": started["plan"]["id"], "step": 1, "of": 2}
        assert client.post(f"/api/sessions/{second}/next").status_code == 404  # ended
        assert client.get("/api/plans/00000000-0000-0000-0000-000000000000").status_code == 404


def cookie(client) -> str:
    return "; ".join(f"{name}={value}" for name, value in client.cookies.items())


def test_errors_are_sentences_naming_the_field_without_regular_expressions(ana):
    answer = ana.post("/api/children", json={"code": "a b"}).json()
    assert answer["field"] == "code" and "^" not in answer["error"] and "letters" in answer["error"], answer
    assert ana.post("/api/sessions", json={"level": "nope"}).json()["field"] == "level"
    assert ana.put("/api/sessions/1/settings", json={"fan": "loud"}).json()["field"] in ("fan", None)
    logged_out = ana.post("/api/logout")  # then a 401 has the same shape
    answer = ana.get("/api/children")
    assert answer.status_code == 401 and answer.json()["error"] == "log in first", (logged_out.status_code, answer.json())


def test_compare_and_its_picture_leave_out_the_toys_collected_on_the_way(ana):
    from game.compare import compare
    from game.profiles import builtin_profile
    from game.script import parse_script

    answer = ana.post("/api/compare", json={"level": "three-toys", "profile_a": "typical", "profile_b": "typical", "picture": False}).json()
    assert answer["a"]["reached"] and len(answer["a"]["collected"]) == 2  # three toys: two on the way, the last ends it
    script = parse_script({"level": "three-toys", "profile": "typical", "seed": 0, "timeline": [{"t": 0, "go": True}]})
    comparison = compare(script, builtin_profile("typical"), builtin_profile("typical"))
    assert len(comparison.a.scene.targets) == 1  # what the picture draws: the last toy only


def test_two_next_presses_at_once_move_a_plan_on_once(ana):
    plan = [{"level": AHEAD, "attempt_s": 30}, {"level": "reach-the-star"}]
    started = ana.post("/api/sessions", json={"plan": plan}).json()
    ana.post(f"/api/sessions/{started['id']}/commands", json={"go": True})
    wait_for(lambda: ask(ana, started["id"])["state"] == "reached", timeout=60)
    live_sessions, records = ana.app.state.live, ana.app.state.store.for_therapist("ana")
    live = live_sessions.get(started["id"])

    async def both():
        import asyncio

        from app.web import plans

        return await asyncio.gather(*(plans.advance(live_sessions, records, live) for _ in range(3)), return_exceptions=True)

    outcomes = ana.portal.call(both)
    moved = [o for o in outcomes if not isinstance(o, Exception)]
    assert len(moved) == 1 and all("already moving on" in str(o) for o in outcomes if isinstance(o, Exception)), outcomes
    lives = ana.get("/api/sessions/live").json()
    assert [(s["plan"]["step"], s["code"]) for s in lives] == [(2, started["code"])]
    shown = ana.get(f"/api/plans/{started['plan']['id']}").json()
    assert len([s for s in ana.get("/api/sessions").json() if s["plan"]]) == 2 and shown["steps"][1]["session_id"] == moved[0].id


def test_a_plan_moves_on_at_the_live_session_limit(database_url):
    """Moving a plan on ends one session and starts one, so it takes no new place: at the
    therapist's limit ▶▶ still works (it was refused as if it added a session)."""
    from app.web.live import Limits
    from app.web.main import Settings, create_app
    from support import login

    add_therapist(database_url, "ana")
    app = create_app(Settings(database_url=database_url, limits=Limits(max_live_per_therapist=2)))
    client = login(app, "ana")
    try:
        plan = [{"level": AHEAD, "profile": "typical", "attempt_s": 30}, {"level": "free-play", "profile": "typical"}]
        started = client.post("/api/sessions", json={"plan": plan}).json()
        assert client.post("/api/sessions", json={"level": "free-play"}).status_code == 201  # the limit reached
        assert client.post("/api/sessions", json={"level": "free-play"}).status_code == 429
        assert client.post(f"/api/sessions/{started['id']}/commands", json={"go": True}).status_code == 200
        wait_for(lambda: ask(client, started["id"])["state"] == "reached", timeout=60)
        moved = client.post(f"/api/sessions/{started['id']}/next")
        assert moved.status_code == 200, moved.text
        assert len(client.get("/api/sessions/live").json()) == 2  # still at the limit: one ended, one started
        assert client.post("/api/sessions", json={"level": "free-play"}).status_code == 429
    finally:
        client.__exit__(None, None, None)
