"""Tests of engine.sensors: the IR curve and ring, the camera, odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.robot import EPuckParams, Pose
from engine.sensors import (
    IR_ANGLES_DEG,
    IR_RANGE_M,
    Camera,
    _detected_distance,
    IRSensors,
    Odometry,
    ir_distance,
    ir_response,
    world_bearing,
)
from engine.world import World

P = EPuckParams()
R = P.body_radius


def enki(x_cm: float) -> float:
    """Enki's formula written out independently of the module."""
    return 3731 * (0.7 - 0.3**2) / (x_cm**2 - 2 * 0.3 * x_cm + 0.7)


# --------------------------------------------------------------------------- IR curve


def test_ir_response_is_enkis_curve() -> None:
    d = np.array([0.0, 0.003, 0.01, 0.02, 0.04, 0.07, 0.1, 0.119])
    np.testing.assert_allclose(ir_response(d), [enki(x * 100) for x in d], rtol=1e-12)
    assert float(ir_response(0.04)) == pytest.approx(159.16, abs=0.01)
    assert float(ir_response(-0.01)) == pytest.approx(enki(0.0))  # overlap counts as contact


def test_ir_response_against_webots_table() -> None:
    # 4 cm agrees with Webots within 15 %; at 7 cm Enki's curve is 25 % under Webots' 67
    # (documented in engine/sensors.py), so that point is held to the same order only.
    assert float(ir_response(0.04)) == pytest.approx(158, rel=0.15)
    assert float(ir_response(0.07)) == pytest.approx(67, rel=0.30)


def test_ir_response_range_and_shape() -> None:
    assert float(ir_response(IR_RANGE_M)) == 0.0
    assert float(ir_response(0.5)) == 0.0
    assert float(ir_response(0.1199)) > 15.0  # nonzero right up to the range
    d = np.linspace(0.003, 0.1199, 200)
    assert np.all(np.diff(ir_response(d)) < 0)  # decreasing beyond the peak at 3 mm
    assert ir_response(np.zeros((2, 3))).shape == (2, 3)


def test_ir_distance_inverts_the_curve() -> None:
    d = np.linspace(0.003, 0.119, 50)
    np.testing.assert_allclose(ir_distance(ir_response(d)), d, rtol=1e-9, atol=1e-12)
    assert float(ir_distance(0.0)) == IR_RANGE_M  # nothing detected -> range, not inf
    assert float(ir_distance(10.0)) == IR_RANGE_M  # below F(range) ~ 16.5 -> range
    assert float(ir_distance(5000.0)) == pytest.approx(0.003)  # above the peak -> x0
    assert np.all(np.isfinite(ir_distance(np.array([0.0, 1.0, 100.0, 4000.0]))))


# --------------------------------------------------------------------------- IR ring


def expected_readings(gap: float, heading: float = 0.0) -> np.ndarray:
    """Readings of the ring for a robot `gap` metres (surface) from a wall straight ahead (the
    wall normal along `heading`): each ray meets the wall at (R + gap) / cos(angle)."""
    out = []
    for a in np.radians(IR_ANGLES_DEG):
        c = math.cos(a)
        out.append(float(ir_response((R + gap) / c - R)) if c > 1e-9 else 0.0)
    return np.array(out)


@pytest.mark.parametrize("gap", [0.005, 0.01, 0.02, 0.04, 0.07, 0.1, 0.15])
def test_ir_readings_follow_the_curve(gap: float) -> None:
    w = World((-1, -1, 1, 1))  # only the right wall is within range
    w.place_robot(1.0 - R - gap, 0.0, 0.0)
    raw = IRSensors(noise_sd=0.0).read(w, np.random.default_rng(0))
    assert raw.shape == (8,)
    np.testing.assert_allclose(raw, expected_readings(gap), rtol=1e-9, atol=1e-9)
    if gap < IR_RANGE_M:
        assert raw[0] > 0 and raw[7] > 0 and raw[0] == pytest.approx(raw[7])


def test_ir_ring_orientation() -> None:
    w = World((-1, -1, 1, 1))
    # Wall at the robot's left (+y) when heading +x: the 90-degree sensor (index 5) sees it,
    # the -90-degree one (index 2) does not.
    w.place_robot(0.0, 1.0 - R - 0.02, 0.0)
    ir = IRSensors(noise_sd=0.0)
    raw = ir.read(w, np.random.default_rng(0))
    assert raw[5] == pytest.approx(float(ir_response(0.02)))
    # The 18-degree ray meets the wall (R + 2 cm) / sin(18 deg) - R = 15 cm out: out of range.
    assert raw[2] == 0.0 and raw[6] > 0 and raw[7] == raw[1] == raw[0] == 0.0
    # Turned to face the same wall, the front pair sees it.
    w.place_robot(0.0, 1.0 - R - 0.02, math.pi / 2)
    raw = ir.read(w, np.random.default_rng(0))
    np.testing.assert_allclose(raw, expected_readings(0.02), rtol=1e-9)


def test_ir_sees_obstacles_not_targets() -> None:
    w = World((-1, -1, 1, 1))
    ir = IRSensors(noise_sd=0.0)
    w.add_target(0.08, 0.0, 0.03)
    assert np.all(ir.read(w, np.random.default_rng(0)) == 0.0)
    box = w.add_box(R + 0.03 + 0.05, 0.0, 0.1, 0.3)  # face 3 cm ahead of the body
    raw = ir.read(w, np.random.default_rng(0))
    assert raw[0] == pytest.approx(float(ir_response((R + 0.03) / math.cos(math.radians(18)) - R)))
    w.remove_item(box)
    w.add_circle(-(R + 0.02 + 0.1), 0.0, 0.1)  # behind: a circle 2 cm from the body
    raw = ir.read(w, np.random.default_rng(0))
    assert raw[3] > 0 and raw[4] > 0 and raw[0] == raw[7] == 0.0


def test_ir_noise_has_the_requested_sd() -> None:
    w = World((-1, -1, 1, 1))
    gap = 0.03
    w.place_robot(1.0 - R - gap, 0.0, 0.0)
    ir = IRSensors(noise_sd=10.0)
    rng = np.random.default_rng(1)
    reads = np.array([ir.read(w, rng) for _ in range(3000)])
    front = reads[:, 0]
    expected = expected_readings(gap)[0]
    assert expected > 100  # far from the clip at 0
    assert np.std(front) == pytest.approx(10.0, rel=0.08)
    assert np.mean(front) == pytest.approx(expected, abs=1.0)
    assert np.all(reads >= 0.0)
    # Out of range: noise around 0, clipped at 0.
    back = reads[:, 3]
    assert back.min() == 0.0 and 0.3 < np.mean(back > 0) < 0.7


def test_ir_failure_probability() -> None:
    w = World((-1, -1, 1, 1))
    w.place_robot(1.0 - R - 0.01, 0.0, 0.0)
    rng = np.random.default_rng(2)
    assert np.all(IRSensors(failure_prob=1.0).read(w, rng) == 0.0)
    ir = IRSensors(noise_sd=0.0, failure_prob=0.5)
    front = np.array([ir.read(w, rng)[0] for _ in range(2000)])
    assert np.mean(front == 0.0) == pytest.approx(0.5, abs=0.05)
    assert np.all(front[front > 0] == pytest.approx(expected_readings(0.01)[0]))


def test_detect_is_the_thresholded_reading_also_on_its_shortcut() -> None:
    """detect() skips the noise loop when nothing is in range and no draw of the block reaches
    the threshold: it must give what thresholding read()'s values gives, read for read, with
    noise that sometimes does reach it and with the noise changed in the middle of a block."""
    w = World((-1, -1, 1, 1))
    w.add_box(0.0, 0.5, 0.2, 0.2)
    detector, reader = IRSensors(noise_sd=20.0), IRSensors(noise_sd=20.0)
    rng_d, rng_r, places = np.random.default_rng(5), np.random.default_rng(5), np.random.default_rng(6)
    threshold, shortcuts, detections = 50.0, 0, 0
    for k in range(1200):
        if k == 400:
            detector.noise_sd = reader.noise_sd = 5.0
        if k == 800:
            detector.failure_prob = reader.failure_prob = 0.3
        near = k % 3 == 0  # a third of the reads beside the box, the rest in the open
        y = 0.5 - 0.1 - R - 0.02 if near else -0.5
        w.place_robot(float(places.uniform(-0.1, 0.1)), y, float(places.uniform(0, 6.3)))
        got = detector.detect(w, rng_d, threshold)
        raw = reader.read(w, rng_r)
        want = (math.inf,) * 8
        if raw.max() >= threshold:
            want = tuple(_detected_distance(float(v), threshold) for v in raw)
        assert got == want, k
        shortcuts += not near and raw.max() < threshold
        detections += not near and raw.max() >= threshold
    assert shortcuts > 300 and detections > 5  # both ways through detect() were taken


def test_ir_distances_helper() -> None:
    w = World((-1, -1, 1, 1))
    w.place_robot(1.0 - R - 0.05, 0.0, 0.0)
    d = IRSensors().distances(w)
    assert d[0] == pytest.approx((R + 0.05) / math.cos(math.radians(18)) - R)
    assert d[3] == IR_RANGE_M


# --------------------------------------------------------------------------- camera


def test_camera_bearing_in_field_of_view() -> None:
    w = World((-2, -2, 2, 2))
    cam = Camera(fov_deg=60.0)
    rng = np.random.default_rng(0)
    t = w.add_target(math.cos(math.radians(20)), math.sin(math.radians(20)))
    assert cam.read(w, rng) == pytest.approx(math.radians(20))  # left = positive
    w.move_item(t, math.cos(math.radians(-25)), math.sin(math.radians(-25)))
    assert cam.read(w, rng) == pytest.approx(math.radians(-25))
    w.move_item(t, math.cos(math.radians(40)), math.sin(math.radians(40)))
    assert cam.read(w, rng) is None  # outside +-30 degrees
    w.move_item(t, -1.0, 0.0)
    assert cam.read(w, rng) is None  # behind
    assert Camera(fov_deg=360.0).read(w, rng) == pytest.approx(math.pi)


def test_camera_bearing_is_relative_to_heading() -> None:
    w = World((-2, -2, 2, 2))
    w.place_robot(0.5, 0.5, math.radians(100.0))
    w.add_target(0.5, 1.5)  # straight up: 10 degrees to the robot's right
    assert Camera().read(w, np.random.default_rng(0)) == pytest.approx(math.radians(-10))
    assert world_bearing(Pose(0.5, 0.5, math.radians(100.0)), 0.5, 1.5) == pytest.approx(math.radians(-10))


def test_camera_occluded_by_obstacles() -> None:
    w = World((-2, -2, 2, 2))
    cam = Camera()
    rng = np.random.default_rng(0)
    w.add_target(1.0, 0.0)
    box = w.add_box(0.5, 0.0, 0.1, 0.1)
    assert cam.read(w, rng) is None
    w.move_item(box, 0.5, 0.3)
    assert cam.read(w, rng) == pytest.approx(0.0)
    w.add_circle(0.7, 0.0, 0.02)
    assert cam.read(w, rng) is None


def test_camera_picks_nearest_visible_target_and_respects_range() -> None:
    w = World((-2, -2, 2, 2))
    far = w.add_target(1.5, 0.2)
    near = w.add_target(0.8, -0.1)
    seen = Camera().visible_target(w)
    assert seen is not None and seen[0] == near
    assert seen[1] == pytest.approx(math.atan2(-0.1, 0.8)) and seen[2] == pytest.approx(math.hypot(0.8, 0.1))
    w.add_box(0.6, -0.075, 0.05, 0.05)  # hides the near one
    seen = Camera().visible_target(w)
    assert seen is not None and seen[0] == far
    assert Camera(range_m=1.0).visible_target(w) is None


def test_camera_failures_and_noise() -> None:
    w = World((-2, -2, 2, 2))
    w.add_target(1.0, 0.0)
    rng = np.random.default_rng(5)
    assert all(Camera(failure_prob=1.0).read(w, rng) is None for _ in range(20))
    cam = Camera(failure_prob=0.3)
    lost = np.mean([cam.read(w, rng) is None for _ in range(2000)])
    assert lost == pytest.approx(0.3, abs=0.04)
    noisy = Camera(bearing_noise_deg=2.0)
    b = np.degrees([noisy.read(w, rng) for _ in range(2000)])
    assert np.std(b) == pytest.approx(2.0, rel=0.1) and abs(np.mean(b)) < 0.2


# --------------------------------------------------------------------------- odometry


def test_odometry_kinematics() -> None:
    odo = Odometry(wheel_base=0.05)
    odo.update(0.1, 0.1)
    assert odo.pose == Pose(0.1, 0.0, 0.0)
    odo.update(-0.025 * math.pi / 2, 0.025 * math.pi / 2)  # quarter turn left in place
    assert odo.pose.heading == pytest.approx(math.pi / 2)
    odo.update(0.2, 0.2)
    assert (odo.pose.x, odo.pose.y) == pytest.approx((0.1, 0.2))
    odo.reset(Pose(1.0, 2.0, 3.0))
    assert odo.pose == Pose(1.0, 2.0, 3.0)


def test_odometry_integrates_arcs_at_the_mid_heading() -> None:
    # A quarter circle of radius rho in 90 one-degree updates ends at (rho, rho), heading pi/2;
    # advancing along the start-of-update heading instead would be off by ~rho * 0.9 %.
    b, rho = 0.05, 0.2
    odo = Odometry(wheel_base=b)
    dth = math.radians(1.0)
    for _ in range(90):
        odo.update((rho - b / 2) * dth, (rho + b / 2) * dth)
    p = odo.pose
    assert p.heading == pytest.approx(math.pi / 2)
    assert (p.x, p.y) == pytest.approx((rho, rho), abs=1e-4 * rho)


def test_odometry_quantisation_does_not_drift() -> None:
    res = P.encoder_resolution
    assert res == pytest.approx(2 * math.pi * 0.0205 / 1000)
    odo = Odometry.for_epuck(P)
    for _ in range(1000):  # 0.1 step per update: each update alone would round to 0
        odo.update(0.1 * res, 0.1 * res)
    assert odo.pose.x == pytest.approx(100 * res, abs=res)


def test_odometry_tracks_the_true_pose_without_collisions() -> None:
    w = World((-1, -1, 1, 1))
    w.place_robot(-0.3, -0.2, 0.2)
    odo = Odometry.for_epuck(P, pose=w.robot_pose)
    u = 0.04

    def drive(left: float, right: float, seconds: float) -> None:
        w.set_wheel_speeds(left, right)
        for _ in range(int(round(seconds / w.dt))):
            w.step()
            odo.update(*w.wheel_travel())

    h0 = w.robot_pose.heading
    drive(-u, u, (math.pi / 2) / (2 * u / P.wheel_base))  # ~90 degree turn in place
    drive(0.0, 0.0, 0.1)
    true = w.robot_pose
    assert true.heading - h0 == pytest.approx(math.pi / 2, abs=math.radians(3))
    assert odo.pose.heading == pytest.approx(true.heading, abs=math.radians(1))
    drive(0.1, 0.1, 3.0)  # straight run of 30 cm
    drive(0.06, 0.1, 2.0)  # and an arc
    drive(0.0, 0.0, 0.1)
    true, est = w.robot_pose, odo.pose
    assert w.bumps == 0
    assert est.heading == pytest.approx(true.heading, abs=math.radians(1))
    assert math.hypot(est.x - true.x, est.y - true.y) < 0.005


def test_odometry_sees_collisions() -> None:
    w = World((-0.5, -0.5, 0.5, 0.5))
    odo = Odometry.for_epuck(P, pose=w.robot_pose)
    w.set_wheel_speeds(P.max_wheel_speed, P.max_wheel_speed)
    for _ in range(300):  # 6 s at full speed, but the wall stops it after 0.46 m
        w.step()
        odo.update(*w.wheel_travel())
    assert w.bumps == 1
    assert odo.pose.x == pytest.approx(w.robot_pose.x, abs=0.002)
    assert odo.pose.x < 0.5
