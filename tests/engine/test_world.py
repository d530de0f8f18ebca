"""Tests of engine.world: driving, contacts and bumps, items, queries, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.robot import EPuckParams, Pose, wrap_angle
from engine.world import World

P = EPuckParams()
R = P.body_radius
VMAX = P.max_wheel_speed
FLUSH_TOL = 1e-3  # m: "flush" = within 1 mm of touching (the collision slop is 0.2 mm)
# Chipmunk moves the bodies, then detects and resolves contacts, so a robot can overlap an
# obstacle by up to one step of travel for a moment before the solver pushes it back out.
OVERLAP_TOL = VMAX * 0.02 + 2e-4


def run(world: World, seconds: float) -> list[Pose]:
    poses = []
    for _ in range(int(round(seconds / world.dt))):
        world.step()
        poses.append(world.robot_pose)
    return poses


# --------------------------------------------------------------------------- driving


def test_straight_driving_covers_v_t() -> None:
    w = World((-2, -2, 2, 2))
    w.place_robot(-1.0, 0.0, 0.0)
    v, t = 0.1, 5.0
    w.set_wheel_speeds(v, v)
    run(w, t)
    p = w.robot_pose
    assert p.x - (-1.0) == pytest.approx(v * t, rel=0.02)
    assert abs(p.y) < 1e-9 and abs(p.heading) < 1e-9


def test_straight_driving_follows_heading() -> None:
    w = World((-2, -2, 2, 2))
    heading = math.radians(30.0)
    w.place_robot(0.0, 0.0, heading)
    w.set_wheel_speeds(VMAX, VMAX)
    run(w, 4.0)
    p = w.robot_pose
    assert math.hypot(p.x, p.y) == pytest.approx(VMAX * 4.0, rel=0.02)
    assert math.atan2(p.y, p.x) == pytest.approx(heading, abs=1e-6)


def test_wheel_speeds_are_clipped() -> None:
    w = World((-2, -2, 2, 2))
    w.set_wheel_speeds(1.0, -5.0)
    assert w.wheel_speeds == (VMAX, -VMAX)
    w.set_wheel_speeds(3.0, 3.0)
    run(w, 2.0)
    assert w.robot_pose.x == pytest.approx(2.0 * VMAX, rel=0.02)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_turn_in_place_gives_expected_heading_change(sign: float) -> None:
    w = World((-1, -1, 1, 1))
    u = 0.05
    omega = sign * 2 * u / P.wheel_base  # counter-clockwise when the right wheel runs forward
    w.set_wheel_speeds(-sign * u, sign * u)
    t = 1.0
    run(w, t)
    w.stop()
    run(w, 0.1)  # Chipmunk integrates positions before solving velocities: one step of latency
    p = w.robot_pose
    assert p.heading == pytest.approx(omega * t, rel=0.01)
    assert math.hypot(p.x, p.y) < 1e-6  # turned on the spot


def test_arc_has_differential_drive_radius() -> None:
    w = World((-1, -1, 1, 1), substeps=2)
    vl, vr = 0.05, 0.10
    radius = 0.5 * P.wheel_base * (vl + vr) / (vr - vl)  # centre on the robot's left, (0, R)
    w.set_wheel_speeds(vl, vr)
    poses = run(w, 2.0)
    for p in poses[5:]:
        assert math.hypot(p.x, p.y - radius) == pytest.approx(radius, rel=0.02)
    assert poses[-1].heading == pytest.approx((vr - vl) / P.wheel_base * 2.0, rel=0.02)


def test_wheel_travel_measures_actual_motion() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    w.set_wheel_speeds(0.1, 0.1)
    run(w, 1.0)
    left, right = w.wheel_travel()
    assert left == pytest.approx(w.robot_pose.x, rel=1e-9)
    assert right == pytest.approx(w.robot_pose.x, rel=1e-9)
    assert w.wheel_travel() == (0.0, 0.0)  # counted since the last call
    # Turning in place: the wheels roll in opposite directions by heading * base / 2.
    w.stop()
    run(w, 0.1)
    w.wheel_travel()
    w.set_wheel_speeds(-0.05, 0.05)
    h0 = w.robot_pose.heading
    run(w, 0.5)
    w.stop()
    run(w, 0.1)
    left, right = w.wheel_travel()
    dh = w.robot_pose.heading - h0
    assert right == pytest.approx(dh * P.wheel_base / 2, rel=1e-6)
    assert left == pytest.approx(-dh * P.wheel_base / 2, rel=1e-6)
    # Pushing against a wall: the command says 0.128 m/s, the wheels (odometry) see ~nothing.
    w.place_robot(0.5 - R, 0.0, 0.0)
    w.set_wheel_speeds(VMAX, VMAX)
    run(w, 1.0)
    left, right = w.wheel_travel()
    assert abs(left) < 1e-3 and abs(right) < 1e-3


# --------------------------------------------------------------------------- contacts


def _drive_into(w: World, seconds: float) -> list[Pose]:
    w.set_wheel_speeds(VMAX, VMAX)
    return run(w, seconds)


def test_full_speed_into_wall_stops_flush_with_one_bump() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    w.place_robot(0.0, 0.0, 0.0)
    poses = _drive_into(w, 8.0)  # reaches the wall after ~3.6 s, then pushes for ~4.4 s
    stop_x = 0.5 - R
    assert max(p.x for p in poses) <= stop_x + OVERLAP_TOL  # never passes into the wall
    assert w.robot_pose.x == pytest.approx(stop_x, abs=FLUSH_TOL)  # stopped flush against it
    assert w.bumps == 1
    (t, key), = w.bump_events
    assert key == "wall"
    assert t == pytest.approx((stop_x - 0.0) / VMAX, abs=0.1)
    assert w.in_contact
    # ...and it can turn away and leave again.
    w.set_wheel_speeds(-VMAX, VMAX)
    run(w, math.pi / P.max_angular_speed)
    w.set_wheel_speeds(VMAX, VMAX)
    run(w, 1.0)
    assert w.robot_pose.x < stop_x - 0.1
    assert not w.in_contact
    assert w.bumps == 1


@pytest.mark.parametrize(
    "kind, add",
    [
        ("box", lambda w: w.add_box(0.3, 0.0, 0.1, 0.2)),  # face at x = 0.25
        ("thin box", lambda w: w.add_box(0.255, 0.0, 0.01, 0.2)),  # 1 cm thick, face at 0.25
        ("circle", lambda w: w.add_circle(0.3, 0.0, 0.05)),  # surface at x = 0.25
        ("circle off-centre", lambda w: w.add_circle(0.3, 0.02, 0.05)),
    ],
)
def test_full_speed_into_obstacle_stops_against_it(kind: str, add) -> None:
    w = World((-1, -1, 1, 1))
    item = add(w)
    w.place_robot(0.0, 0.0, 0.0)
    poses = _drive_into(w, 6.0)
    if kind == "circle off-centre":  # contact point off the axis: stop where the bodies touch
        stop_x = 0.3 - math.sqrt((R + 0.05) ** 2 - 0.02**2)
    else:
        stop_x = 0.25 - R
    assert max(p.x for p in poses) <= stop_x + OVERLAP_TOL
    assert w.robot_pose.x == pytest.approx(stop_x, abs=FLUSH_TOL)
    assert abs(w.robot_pose.y) < 2e-3  # did not slide around it
    assert w.bumps == 1
    assert w.bump_events[0][1] == item
    assert w.in_contact
    # Back away and leave.
    w.set_wheel_speeds(-VMAX, -VMAX)
    run(w, 1.0)
    assert not w.in_contact and w.robot_pose.x < stop_x - 0.1


def test_glancing_wall_contact_slides_without_sticking() -> None:
    w = World((-1, -1, 1, 1))
    w.place_robot(0.93, -0.5, math.radians(75.0))  # meets the right wall 15 deg off parallel
    poses = _drive_into(w, 3.0)
    assert max(p.x for p in poses) <= 1.0 - R + OVERLAP_TOL
    assert w.bumps == 1
    assert poses[-1].y - poses[-26].y > 0.02  # still moving along the wall


def test_separate_contacts_are_separate_bumps() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    w.place_robot(0.3, 0.0, 0.0)
    for n in (1, 2, 3):
        _drive_into(w, 2.0)
        w.set_wheel_speeds(-VMAX, -VMAX)
        run(w, 0.5)
        assert w.bumps == n
    assert [k for _, k in w.bump_events] == ["wall"] * 3
    assert not w.in_contact


@pytest.mark.parametrize("debounce, one_bump", [(0.1, True), (0.0, False)])
def test_jittering_contact_is_one_bump(debounce: float, one_bump: bool) -> None:
    # A controller dithering against a wall: 2 steps pushing, 2 steps backing off slightly.
    # The contact really breaks and re-forms every 4 steps; with the default debounce that is
    # one bump, without it a dozen (which shows the debounce is what keeps it at one).
    w = World((-0.5, -0.5, 0.5, 0.5), bump_debounce_s=debounce)
    w.place_robot(0.5 - R - 0.01, 0.0, 0.0)
    for k in range(100):
        w.set_wheel_speeds(*((VMAX, VMAX) if k % 4 < 2 else (-0.02, -0.02)))
        w.step()
    assert (w.bumps == 1) if one_bump else (w.bumps > 5)


def test_corner_counts_one_bump_per_contact() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    w.place_robot(0.2, 0.2, math.radians(45.0))
    _drive_into(w, 5.0)  # wedges into the corner, touching two wall segments
    assert w.bumps == 1
    p = w.robot_pose
    assert p.x == pytest.approx(0.5 - R, abs=FLUSH_TOL)
    assert p.y == pytest.approx(0.5 - R, abs=FLUSH_TOL)


def test_bump_on_two_obstacles_counts_each() -> None:
    w = World((-1, -1, 1, 1))
    a = w.add_box(0.3, 0.0, 0.1, 0.1)
    b = w.add_circle(-0.3, 0.0, 0.05)
    _drive_into(w, 4.0)
    w.set_wheel_speeds(-VMAX, -VMAX)
    run(w, 6.0)
    assert [k for _, k in w.bump_events] == [a, b]


def test_targets_are_not_solid() -> None:
    w = World((-1, -1, 1, 1))
    t = w.add_target(0.2, 0.0, 0.03)
    assert w.target_reached() is None
    reached = None
    w.set_wheel_speeds(VMAX, VMAX)
    for _ in range(int(4.0 / w.dt)):
        w.step()
        reached = reached or w.target_reached()
    assert reached == t
    assert w.robot_pose.x > 0.4  # drove straight through it
    assert w.bumps == 0 and not w.in_contact


def test_target_reached_distance_and_tolerance() -> None:
    w = World((-1, -1, 1, 1))
    t = w.add_target(0.2, 0.0, 0.03)
    w.place_robot(0.2 - (R + 0.03) - 0.005, 0.0, 0.0)
    assert w.target_reached() is None
    assert w.target_reached(tolerance=0.01) == t
    w.place_robot(0.2 - (R + 0.03) + 0.001, 0.0, 0.0)
    assert w.target_reached() == t


def test_removing_a_touched_obstacle_ends_contact() -> None:
    w = World((-1, -1, 1, 1))
    box = w.add_box(0.3, 0.0, 0.1, 0.1)
    _drive_into(w, 3.0)
    assert w.in_contact
    w.remove_item(box)
    assert not w.in_contact
    run(w, 1.0)
    assert w.robot_pose.x > 0.3  # the way is free now
    assert box not in w.items
    with pytest.raises(KeyError):
        w.move_item(box, 0.0, 0.0)


# --------------------------------------------------------------------------- items and queries


def test_items_describe_the_world_read_only() -> None:
    w = World((-1, -1, 1, 1))
    b = w.add_box(0.1, 0.2, 0.3, 0.4, angle=0.5)
    c = w.add_circle(-0.1, -0.2, 0.05)
    t = w.add_target(0.5, 0.5)
    items = w.items
    assert [items[i].kind for i in (b, c, t)] == ["box", "circle", "target"]
    assert (items[b].x, items[b].y, items[b].size, items[b].angle) == (0.1, 0.2, (0.3, 0.4), 0.5)
    assert items[c].radius == 0.05 and items[t].radius == 0.03
    assert [x.id for x in w.targets] == [t]
    with pytest.raises(TypeError):
        items[b] = items[c]  # type: ignore[index]
    w.move_item(c, 0.6, -0.6)
    assert (w.items[c].x, w.items[c].y) == (0.6, -0.6)
    w.remove_item(t)
    assert t not in w.items and w.targets == ()


def test_ray_distances_see_walls_and_obstacles_not_robot_or_targets() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    angles = np.radians([0.0, 90.0, 180.0, -90.0])
    d = w.ray_distances((0.0, 0.0), angles, 1.0)  # from the robot's own centre
    np.testing.assert_allclose(d, [0.5, 0.5, 0.5, 0.5], atol=1e-12)
    np.testing.assert_array_equal(w.ray_distances((0.0, 0.0), angles, 0.3), [0.3] * 4)
    w.add_target(0.2, 0.0)
    box = w.add_box(0.3, 0.0, 0.1, 0.1)
    circle = w.add_circle(0.0, 0.3, 0.05)
    d = w.ray_distances((0.0, 0.0), angles, 1.0)
    np.testing.assert_allclose(d, [0.25, 0.25, 0.5, 0.5], atol=1e-12)
    w.move_item(box, 0.35, 0.0)
    w.remove_item(circle)
    np.testing.assert_allclose(w.ray_distances((0.0, 0.0), angles, 1.0), [0.3, 0.5, 0.5, 0.5], atol=1e-12)


def test_fast_and_public_ray_paths_agree() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    w.add_box(0.2, 0.1, 0.1, 0.15, angle=0.3)
    w.add_circle(-0.2, -0.1, 0.07)
    w.add_target(0.0, 0.3)
    rng = np.random.default_rng(3)
    assert w._fast  # the fast path is in use with this pymunk
    for _ in range(50):
        ox, oy = rng.uniform(-0.45, 0.45, 2)
        angles = rng.uniform(-math.pi, math.pi, 8).tolist()
        fast = w._rays_fast(ox, oy, angles, 0.3)
        public = w._rays_public(ox, oy, angles, 0.3)
        np.testing.assert_allclose(fast, public, rtol=0, atol=1e-12)


def test_fast_and_public_step_paths_agree() -> None:
    """World.step drives Chipmunk directly unless pymunk has work queued; with the fast path
    switched off (pymunk's properties and Space.step) the run must be the same to the bit:
    driving into a block (contacts, a bump) and with an item removed in the middle."""
    poses, bumps = [], []
    for fast in (True, False):
        w = World((-0.5, -0.5, 0.5, 0.5))
        block = w.add_box(0.2, 0.0, 0.05, 0.3)
        w.add_circle(-0.2, 0.2, 0.05)
        assert w._fast
        w._fast = fast
        path = []
        for k in range(300):
            w.set_wheel_speeds(0.1, 0.1 if k < 150 else 0.05)
            if k == 200:
                w.remove_item(block)
            w.step()
            pose = w.robot_pose
            path.append((pose.x, pose.y, pose.heading))
        poses.append(path)
        bumps.append(w.bumps)
    assert bumps[0] == bumps[1] >= 1
    assert poses[0] == poses[1]


def test_line_of_sight() -> None:
    w = World((-1, -1, 1, 1))
    w.add_target(0.5, 0.0)
    assert w.line_of_sight((-0.5, 0.0), (0.5, 0.0))  # through the robot and a target
    box = w.add_box(0.2, 0.0, 0.05, 0.05)
    assert not w.line_of_sight((-0.5, 0.0), (0.5, 0.0))
    assert w.line_of_sight((-0.5, 0.2), (0.5, 0.2))
    w.remove_item(box)
    assert w.line_of_sight((-0.5, 0.0), (0.5, 0.0))
    assert not w.line_of_sight((0.0, 0.0), (1.5, 0.0))  # through a wall


# --------------------------------------------------------------------------- determinism


def _scripted(seed: int, motor_noise: float = 0.05) -> list[Pose]:
    w = World(
        (-0.5, -0.5, 0.5, 0.5),
        params=EPuckParams(motor_noise=motor_noise),
        rng=np.random.default_rng(seed),
    )
    w.add_box(0.25, 0.1, 0.1, 0.1)
    w.add_circle(-0.2, 0.25, 0.05)
    poses = []
    for k in range(600):
        if k % 100 == 0:
            w.set_wheel_speeds(VMAX * math.cos(k), VMAX * math.sin(k + 1.0))
        w.step()
        poses.append(w.robot_pose)
    return poses


def test_identical_operations_give_identical_poses() -> None:
    assert _scripted(7) == _scripted(7)


def test_different_seed_with_motor_noise_gives_different_poses() -> None:
    a, b = _scripted(7), _scripted(8)
    assert a[-1] != b[-1]
    assert math.hypot(a[-1].x - b[-1].x, a[-1].y - b[-1].y) > 1e-4


def test_seed_is_irrelevant_without_motor_noise() -> None:
    assert _scripted(7, motor_noise=0.0) == _scripted(8, motor_noise=0.0)


def test_motor_noise_has_the_requested_size() -> None:
    w = World(params=EPuckParams(motor_noise=0.1), rng=np.random.default_rng(0))
    w.set_wheel_speeds(0.1, 0.1)
    rel = []
    for _ in range(2000):
        w.step()
        rel.extend(v / 0.1 - 1.0 for v in w.actual_wheel_speeds)
    assert np.std(rel) == pytest.approx(0.1, rel=0.1)
    assert abs(np.mean(rel)) < 0.01


def test_time_and_wrap_angle() -> None:
    w = World(dt=0.02)
    run(w, 1.0)
    assert w.time == pytest.approx(1.0, abs=1e-12) and w.steps == 50
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-0.5) == pytest.approx(-0.5)
