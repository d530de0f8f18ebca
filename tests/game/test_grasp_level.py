"""The arm's level, "grasp the toy" (issue 13): played headless like the e-puck's levels, under
each profile, recorded, and replayed point for point."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.cli.main import main
from game.levels import builtin_level, parse_level
from game.profiles import BUILTIN_PROFILES
from game.replay import replay, timeline_from_events
from game.script import parse_script, run_script
from game.session import PlaySession
from game.validation import GameError

ROOT = Path(__file__).resolve().parents[2]
GRASP = {
    "level": "grasp-the-toy",
    "profile": "typical",
    "seed": 2,
    "timeline": [
        {"t": 0.0, "move": {"id": 1, "x": 0.05, "y": 0.55}},
        {"t": 0.0, "place": {"kind": "box", "x": -0.3, "y": 0.3}},
        {"t": 0.5, "go": True},
    ],
    "until": "reached",
}


def test_the_level_is_the_arm_at_a_table():
    level = builtin_level("grasp-the-toy")
    assert level.body == "arm" and [item.kind for item in level.items] == ["target", "circle"]
    session = PlaySession(level, BUILTIN_PROFILES["typical"], seed=1)
    described = session.describe()
    assert described["body"] == "arm" and described["arm"]["upper_m"] == 0.32
    assert len(described["field_angles_deg"]) == len(described["arm"]["azimuths_deg"]) == 81
    frame = session.snapshot()
    assert set(frame["arm"]) == {"shoulder_deg", "elbow_deg", "elbow", "hand", "goal", "field_by_azimuth", "field_by_distance", "steering"}
    assert frame["robot"]["x"] == pytest.approx(frame["arm"]["hand"][0], abs=1e-3)  # the palm is the pose
    assert len(frame["arm"]["field_by_distance"]) == 57 and frame["arm"]["goal"] is None
    with pytest.raises(GameError, match="body"):
        parse_level({**level.to_json(), "body": "crane"})


def test_the_frame_carries_the_palms_steering_field():
    """The steering field's axis comes once (the hello's arm), its activation, input and decision
    with each frame: 72 values each, the decision the agent's own."""
    session = PlaySession(builtin_level("grasp-the-toy"), BUILTIN_PROFILES["typical"], seed=1)
    steering = session.sim.agent.steering
    assert session.describe()["arm"]["steering_angles_deg"] == [float(a) for a in steering.space.angles_deg] == [5.0 * j for j in range(72)]
    before = session.snapshot()["arm"]["steering"]
    assert before["decision_deg"] is None and len(before["u"]) == len(before["input"]) == 72
    session.go()
    session.advance(60)
    view = session.snapshot()["arm"]["steering"]
    assert steering.decision_deg is not None and view["decision_deg"] == pytest.approx(steering.decision_deg, abs=0.005)
    assert np.allclose(view["u"], steering.field.u, atol=0.005) and np.allclose(view["input"], steering.input, atol=0.005)
    assert max(view["u"]) > 0.0 and view["u"] != before["u"]  # a peak formed


@pytest.mark.parametrize("seed", [1, 2])
def test_the_arm_grasps_the_toy_and_a_visual_delay_answers_later(seed):
    results = {}
    for profile in ("typical", "visual-delayed", "proprio-delayed"):
        results[profile] = run_script(parse_script({**GRASP, "profile": profile, "seed": seed}))
        assert results[profile].outcome == "reached" and results[profile].collisions == 0, (profile, results[profile].summary())
    response = {p: next(e["run_t"] for e in r.events if e["type"] == "response") for p, r in results.items()}
    assert response["visual-delayed"] >= response["typical"] + 0.9  # the toy is seen 1 s late
    grasped = {p: r.summary()["time_to_target_s"] for p, r in results.items()}
    assert grasped["visual-delayed"] > grasped["typical"]


@pytest.mark.parametrize("seed", [1, 2])
def test_a_block_beside_the_palms_way_is_passed_without_a_bump(seed):
    """A block centred 6 cm left of the palm's straight way to the toy: the steering field takes it
    round (6.6-6.8 s on seeds 1-3, no bump); without its free space the forearm hits the block
    (an outside review's ablation: a bump on every seed)."""
    script = {**GRASP, "seed": seed, "timeline": [{"t": 0.0, "place": {"kind": "box", "x": -0.04, "y": 0.34}}, {"t": 0.0, "go": True}]}
    result = run_script(parse_script(script))
    assert result.outcome == "reached" and result.collisions == 0, result.summary()


def test_a_busy_grasp_session_replays_point_for_point():
    """Moving the toy while the arm reaches, stopping, tuning the delays live, a reset."""
    script = parse_script(
        {
            "level": "grasp-the-toy",
            "profile": "typical",
            "seed": 7,
            "until": "timeout",
            "timeline": [
                {"t": 0.2, "go": True},
                {"t": 1.5, "move": {"id": 1, "x": 0.1, "y": 0.5}},
                {"t": 2.0, "tune": {"visual_delay_s": 0.4, "window_s": 0.3}},
                {"t": 2.5, "stop": True},
                {"t": 2.8, "go": True},
                {"t": 9.0, "reset": True},
                {"t": 9.0, "profile": "proprio-delayed"},
                {"t": 9.1, "go": True},
                {"t": 12.0, "stop": True},
            ],
        }
    )
    original = run_script(script)
    timeline = timeline_from_events(original.events)
    assert timeline == original.timeline and len(timeline) == 9
    again = replay(builtin_level("grasp-the-toy"), BUILTIN_PROFILES["typical"], 7, timeline, original.steps)
    assert np.array_equal(again.trajectory, original.trajectory)
    assert np.array_equal(again.u, original.u)
    assert again.events == original.events and again.trajectory_sha256 == original.trajectory_sha256
    assert any(e["type"] == "reached" for e in original.events)


def test_bindbot_play_runs_the_grasp_script_headless_and_replays_it(tmp_path, database_url, capsys, monkeypatch):
    script = tmp_path / "grasp.json"
    script.write_text(json.dumps(GRASP))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "BINDBOT_DATABASE_URL": database_url}
    result = subprocess.run([sys.executable, "-m", "app.cli", "play", str(script), "--out", str(tmp_path / "play")],
                            capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    line = json.loads(result.stdout)
    record = json.loads((tmp_path / "play" / "result.json").read_text())
    assert line["outcome"] == record["outcome"] == "reached" and record["level"] == "grasp-the-toy"
    assert (tmp_path / "play" / "result.png").read_bytes()[:4] == b"\x89PNG"
    monkeypatch.setenv("BINDBOT_DATABASE_URL", database_url)
    code = main(["sessions", "replay", str(line["session_id"]), "--out", str(tmp_path / "again")])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["identical"] is True
    again = json.loads((tmp_path / "again" / "result.json").read_text())
    assert again["trajectory"] == record["trajectory"]  # point for point


def test_pieces_keep_off_the_arm_and_toys_within_its_reach():
    """The server's rules (the child's page keeps off the arm too, and lets the server refuse the
    rest): nothing on the arm, at its start or where it is now, no toy the palm cannot be put on
    within the joints' ranges, and room for the hand to grasp; the errors name what is wrong."""
    session = PlaySession(builtin_level("grasp-the-toy"), BUILTIN_PROFILES["typical"], seed=1)
    refused = {
        "upper arm at its start": {"kind": "circle", "x": 0.2, "y": -0.03},
        "forearm at its start": {"kind": "box", "x": 0.2, "y": 0.06},
        "0.85 m from the shoulder (0, 0); put it 0.20..0.65 m from it": {"kind": "target", "x": 0.55, "y": 0.65},
        "175 degrees round the shoulder (0, 0), 90 straight ahead; put it within 10..170 degrees": {"kind": "target", "x": -0.5, "y": 0.044},
        # in front of the shoulder to its right the shoulder's -20 degrees stops the arm (an
        # outside review played it: the arm pushed at its limit until the time ran out)
        "the shoulder turns -20..160 degrees, so the palm gets no nearer than 13.2 cm": {"kind": "target", "x": 0.3, "y": 0.1},
        # a block against the toy (item 1, at (-0.05, 0.57)): the hand could never close on it
        "too near item 1 (target): the arm's hand grasping the toy would touch it": {"kind": "box", "x": -0.05, "y": 0.605},
        "too near item 1 (target): the arm's hand grasping the toy would be 1.0 cm from it": {"kind": "box", "x": -0.05, "y": 0.65},
        # and a toy against the cup (item 2, at (0.3, 0.45))
        "too near item 2 (circle): the arm's forearm grasping the toy would touch it": {"kind": "target", "x": 0.3, "y": 0.52},
    }
    for words, item in refused.items():
        (event,) = session.apply({"place": item})
        assert event.type == "refused" and words in event.data["reason"], event.data
    session.go()
    session.advance(100)  # the arm is on its way: its forearm now crosses the middle of the table
    elbow, palm = session.snapshot()["arm"]["elbow"], session.snapshot()["arm"]["hand"]
    middle = {"kind": "circle", "x": (elbow[0] + palm[0]) / 2, "y": (elbow[1] + palm[1]) / 2, "radius": 0.03}
    (event,) = session.apply({"place": middle})
    assert event.type == "refused" and "where it is now" in event.data["reason"]
    assert len(session.layout.items) == 2  # nothing changed


def test_an_arm_level_lies_on_the_table_and_starts_from_the_arms_posture():
    level = builtin_level("grasp-the-toy").to_json()
    with pytest.raises(GameError, match="arena: an arm's arena must lie on the table"):
        parse_level({**level, "arena": {"xmin": -2, "ymin": -0.1, "xmax": 2, "ymax": 2}})
    with pytest.raises(GameError, match="start: an arm starts with its palm at"):
        parse_level({**level, "start": {"x": 0.0, "y": 0.0}})
    palm = level["start"]
    with pytest.raises(GameError, match=r"start: .* its forearm at 135 degrees .*; leave start out"):
        parse_level({**level, "start": {**palm, "heading_deg": 0.0}})  # the palm's place, a heading the arm has not
    # the table is seen with the arm on it: an arena without the shoulder showed a forearm from nowhere
    with pytest.raises(GameError, match=r"arena: the arm's shoulder at its start \(0, 0\) must lie on it"):
        parse_level({**level, "arena": {"xmin": -0.2, "ymin": 0.1, "xmax": 0.15, "ymax": 0.7}, "items": []})
    without = {key: value for key, value in level.items() if key != "start"}
    assert parse_level(without).start == builtin_level("grasp-the-toy").start  # the palm's start


def test_a_record_made_before_the_arm_rules_replays_as_it_was_played():
    """A level or a record kept before the arm's reach and grasp-room rules (no "rules" in its
    level) replays under the rules it was played under: a toy past the shoulder's range and a
    block placed against it, both taken then and refused now, are taken again, float for float.
    (A re-attack found such records failing to replay, or replaying to another outcome.)"""
    from game.levels import RULES, recorded_level
    from game.replay import replay, replay_record

    old = {key: value for key, value in builtin_level("grasp-the-toy").to_json().items() if key != "rules"}
    old["items"] = [{"kind": "target", "x": 0.3, "y": 0.1, "radius": 0.03}]
    with pytest.raises(GameError, match="shoulder turns"):
        parse_level(old)  # a new level is made under today's rules
    with pytest.raises(GameError, match="shoulder turns"):
        parse_level({**old, "rules": 1})  # and cannot ask for the old ones (a fetched level sent back is made anew)
    assert parse_level({**old, "rules": 1, "items": []}).rules == RULES
    level = recorded_level(old)
    assert level.rules == 1 and RULES == 2
    timeline = [{"t": 0.0, "place": {"kind": "box", "x": 0.3, "y": 0.17}}, {"t": 0.0, "go": True}]
    played = replay(level, BUILTIN_PROFILES["typical"], 1, timeline, 150)
    assert not [e for e in played.events if e["type"] == "refused"]  # taken, as it was then
    again = replay_record({"replay": {"level": old, "profile": "typical", "seed": 1, "timeline": timeline, "steps": 150}})
    assert np.array_equal(np.asarray(played.trajectory), np.asarray(again.trajectory))
    # today's rules refuse that block
    session = PlaySession(parse_level({**old, "items": [{"kind": "target", "x": -0.05, "y": 0.57}]}), BUILTIN_PROFILES["typical"], 1)
    (event,) = session.apply({"place": {"kind": "box", "x": -0.05, "y": 0.605}})
    assert event.type == "refused"
