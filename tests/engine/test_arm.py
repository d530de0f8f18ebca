"""The arm at a table (issue 13): its geometry and senses, the pymunk body, the agent, and the two
experiments' verdicts on reduced trials for three seeds, with their controls."""

import math

import numpy as np
import pytest

from engine.arm.agent import ArmAgent
from engine.arm.body import ArmBody, BodyParams
from engine.arm.config import ArmConfig
from engine.arm.geometry import ArmGeometry, polar
from engine.arm.senses import REFERENCE_POINT, JointNoise, SenseModel
from engine.arm.table import DISTAL, DISTAL_PAST_PROXIMAL_OBSTACLE, TableLayout, Thing
from engine.experiments import reach_delays, reach_integration
from engine.experiments.trials import CONTROLS

R, N = "reproduced", "not reproduced"
SEEDS = [0, 1, 2]


def test_inverse_kinematics_puts_the_palm_where_asked():
    g = ArmGeometry()
    for x, y in [(-0.2, 0.3), (0.1, 0.5), (-0.05, 0.57), (0.2, 0.35)]:
        assert g.hand(*g.inverse(x, y)) == pytest.approx((x, y), abs=1e-9)
    near, far = g.distance_range()
    hx, hy = g.hand(*g.inverse(0.0, 2.0))  # out of reach: the nearest reachable point on its ray
    assert math.hypot(hx, hy) == pytest.approx(far, abs=1e-6)


def test_joint_noise_makes_proprioception_long_in_azimuth_as_van_beers_found():
    """0.85 degrees per joint (van Beers et al. 1998), carried by the arm's geometry; vision's
    ellipse is that one turned (long in depth); the swap control exchanges them."""
    g, senses = ArmGeometry(), SenseModel.van_beers()
    sd_a, sd_d = senses.proprio.sd_polar(*REFERENCE_POINT, g)
    assert sd_a > sd_d
    assert senses.vision.sd_polar(*REFERENCE_POINT, g) == pytest.approx((sd_d, sd_a))
    rng = np.random.default_rng(3)
    points = np.array([senses.felt_hand(*REFERENCE_POINT, rng) for _ in range(4000)])
    assert np.cov(points.T) == pytest.approx(JointNoise().covariance(*REFERENCE_POINT, g), rel=0.1, abs=2e-7)
    swapped = senses.swapped()
    assert swapped.vision == senses.proprio and swapped.proprio == senses.vision


def test_the_body_counts_a_bump_and_stops_at_the_block():
    layout = DISTAL_PAST_PROXIMAL_OBSTACLE
    body = ArmBody(layout, SenseModel.van_beers())
    body.reset(seed=1)
    g, cup, block = layout.geometry, layout.cup, layout.blocks[0]
    for _ in range(200):  # drive the palm straight at the cup, through the block, blind
        q = body.joints()
        hx, hy = body.hand()
        v = np.array([cup.x - hx, cup.y - hy])
        v *= 0.2 / max(np.linalg.norm(v), 1e-9)
        body.step(tuple(np.linalg.solve(g.jacobian(*q), v)))
    assert len(body.bumps) >= 1
    assert math.dist(body.hand(), (cup.x, cup.y)) > 0.15  # it did not pass through
    x, y = body.bump_points[0]  # where it touched: on the block's outline
    assert abs(x - block.x) <= 0.031 and abs(y - block.y) <= 0.031


def test_the_body_grasps_when_the_palm_stops_at_the_cup_and_reset_keeps_the_rng():
    body = ArmBody(DISTAL, SenseModel.van_beers(), BodyParams())
    first, _ = body.reset(seed=5)
    again, _ = body.reset(seed=5)
    assert first.joints_rad == again.joints_rad  # the same seed, the same noise
    kept, _ = body.reset()  # seed=None keeps the stream going
    assert kept.joints_rad != first.joints_rad
    assert body._grasping() is None
    cup = DISTAL.cup
    q = DISTAL.geometry.inverse(cup.x, cup.y)
    body._upper.angle, body._fore.angle = q[0], q[0] + q[1]
    body._fore.position = DISTAL.geometry.elbow(q[0])
    _, reward, terminated, _, info = body.step((0.0, 0.0))
    assert reward == 1.0 and terminated and info["grasped"]


def test_bad_layouts_are_refused_with_a_clear_error():
    with pytest.raises(ValueError, match="out of the arm's reach"):
        TableLayout.from_json({"cup": {"x": 0.0, "y": 0.69}})
    with pytest.raises(ValueError, match="shoulder turns -20..160 degrees, so the palm gets no nearer than 13.2 cm"):
        TableLayout.from_json({"cup": {"x": 0.3, "y": 0.1}})  # within the distances, past the shoulder's range
    with pytest.raises(ValueError, match="off the table"):
        TableLayout.from_json({"cup": {"x": 0.0, "y": 0.5}, "blocks": [{"x": 3, "y": 0.1}]})
    with pytest.raises(ValueError, match="colour is not a known field"):
        TableLayout.from_json({"cup": {"x": 0.0, "y": 0.5}, "colour": "red"})
    # a task the arm cannot do: the first obstacle layout had the forearm overlap the block at the grasp
    with pytest.raises(ValueError, match="-1.9 cm from the arm at its grasp posture"):
        TableLayout.from_json({"cup": {"x": -0.05, "y": 0.57}, "blocks": [{"x": 0.03, "y": 0.34}]})
    with pytest.raises(ValueError, match="cover the cup"):
        TableLayout.from_json({"cup": {"x": 0.0, "y": 0.5}, "blocks": [{"x": 0.0, "y": 0.5}]})
    assert TableLayout.from_json(DISTAL_PAST_PROXIMAL_OBSTACLE.to_json()).blocks == DISTAL_PAST_PROXIMAL_OBSTACLE.blocks


def test_sensing_reaches_the_motors_only_through_the_field():
    """With a 1 s visual delay the arm holds still for at least the delay: the cup it sees does
    nothing until the delayed sample reaches the field."""
    config = ArmConfig(visual_delay_s=1.0)
    body, agent = ArmBody(DISTAL, config.senses, config.body), ArmAgent(config)
    observation, _ = body.reset(seed=2)
    agent.reset()
    start = body.hand()
    while body.t < 1.0:
        observation, *_ = body.step(agent.act(observation))
    assert body.hand() == pytest.approx(start, abs=1e-3)
    for _ in range(100):
        observation, *_ = body.step(agent.act(observation))
    assert math.dist(body.hand(), start) > 0.05


@pytest.mark.parametrize("perturbed", ["rays", "joints"])
def test_the_felt_arm_and_its_rays_reach_the_steering_field_only_through_the_proprioceptive_delay(perturbed):
    """Two runs alike but for one observation at 1.2 s, where the rays are told of a block beside
    every ray, or the felt joints are 5 degrees off: the palm's steering field gets the same
    input, step for step, until the proprioceptive delay (0.5 s) has passed, and a different one
    then. (A ray or a felt joint read undelayed, beside the field's timing, fails this.)"""
    config = ArmConfig(proprio_delay_s=0.5)
    at, delay = round(1.2 / config.dt), round(0.5 / config.dt)
    inputs = []
    for perturb in (False, True):
        body, agent = ArmBody(DISTAL_PAST_PROXIMAL_OBSTACLE, config.senses, config.body), ArmAgent(config)
        observation, _ = body.reset(seed=3)
        agent.reset()
        run = []
        for k in range(at + delay + 3):
            if perturb and k == at:
                if perturbed == "rays":
                    observation = observation._replace(proximity_m=tuple(0.02 for _ in observation.proximity_m))
                else:
                    observation = observation._replace(joints_rad=tuple(q + math.radians(5.0) for q in observation.joints_rad))
            command = agent.act(observation)
            run.append(agent.steering.input.copy())
            observation, *_ = body.step(command)
        inputs.append(run)
    differs = [k for k in range(len(inputs[0])) if not np.array_equal(inputs[0][k], inputs[1][k])]
    assert differs and differs[0] == at + delay, (differs[:3], at + delay)


INTEGRATION_TRIALS = 100  # localisations per condition (the experiment's default is 200)
# the verdicts the model gives, seed for seed, on the reduced trials: the orientation and prism
# findings hold on every seed; the two "both" findings are underpowered at this size and come
# out as they come (docs/experiments.md: 4 of 5 and 3 of 5 seeds at 200)
BOTH_VERDICTS = {0: (N, N), 1: (N, R), 2: (N, N)}


@pytest.fixture(scope="module", params=SEEDS, ids=[f"seed{s}" for s in SEEDS])
def integration(request):
    data = reach_integration.run(trials=INTEGRATION_TRIALS, seed=request.param)
    return request.param, data, {f.id: f for f in reach_integration.findings(data)}


def test_reach_integration_verdicts(integration):
    seed, data, found = integration
    assert set(data["conditions"]) == {"vision", "proprio", "both"}
    for c in data["conditions"].values():
        assert set(c) >= {"sd_azimuth_cm", "sd_depth_cm", "mean_xy_cm"} and c["missing"] == 0
    assert set(data["prism"]) == {"left", "right"} and all("offset_from_line_cm" in p for p in data["prism"].values())
    for fid in ("vision-long-in-depth", "proprio-long-in-azimuth", "prism-left-off-line", "prism-right-off-line"):
        assert found[f"reach-integration.{fid}"].verdict == R, (fid, found[f"reach-integration.{fid}"].measured)
    both = (found["reach-integration.both-azimuth"].verdict, found["reach-integration.both-depth"].verdict)
    assert both == BOTH_VERDICTS[seed]
    # whatever the power, "both" is never more variable than the worse sense
    for axis in ("sd_azimuth_cm", "sd_depth_cm"):
        c = data["conditions"]
        assert c["both"][axis] < max(c["vision"][axis], c["proprio"][axis])


def test_reach_integration_label_swap_flips_the_ellipse_and_prism_findings():
    data = reach_integration.run(trials=INTEGRATION_TRIALS, seed=0, variant=CONTROLS["label-swap"])
    found = {f.id: f.verdict for f in reach_integration.findings(data)}
    for fid in ("vision-long-in-depth", "proprio-long-in-azimuth", "prism-left-off-line", "prism-right-off-line"):
        assert found[f"reach-integration.{fid}"] == N, fid
    # the swapped senses' ellipses turn round: vision now long in azimuth
    assert data["conditions"]["vision"]["sd_azimuth_cm"] > data["conditions"]["vision"]["sd_depth_cm"]


# "a visual delay grasps later past the block" on 6 trials per condition (20 in the experiment):
# the delay adds 0.1-1.3 s to a reach of about 8.6 s, so the paired interval excludes 0 on some
# seeds only; a regression table, as BOTH_VERDICTS
VISUAL_LATE = {0: N, 1: R, 2: R}


@pytest.mark.parametrize("seed", SEEDS)
def test_reach_delays_verdicts_and_the_no_delay_control(seed):
    data = reach_delays.run(trials=6, seed=seed)
    assert set(data["layouts"]) == {"distal", "distal_past_proximal_obstacle"}
    for layout in data["layouts"].values():
        for c in layout["conditions"].values():
            assert set(c) >= {"grasp_rate", "collision_rate", "mean_time_s"}
    found = {f.id: f.verdict for f in reach_delays.findings(data)}
    # the distal cup is grasped under every condition; past the block the arm gets round it in
    # every condition: the block is within the rays' range from the start, so even a percept 1 s
    # late holds it before the palm moves (docs/model.md section 13): no collision to find
    assert found == {"reach-delays.distal-grasped": R, "reach-delays.obstacle-proprio-collides": N, "reach-delays.obstacle-visual-late": VISUAL_LATE[seed]}
    obstacle = data["layouts"]["distal_past_proximal_obstacle"]["conditions"]
    assert all(c["grasp_rate"] == 1.0 and c["collision_rate"] == 0.0 for c in obstacle.values())
    assert obstacle["visual"]["mean_time_s"] > obstacle["none"]["mean_time_s"]
    distal = data["layouts"]["distal"]["conditions"]
    assert distal["visual"]["mean_time_s"] > distal["none"]["mean_time_s"] + 0.5  # the visual delay starts the reach late
    if seed == 1:
        controlled = {control: reach_delays.run(trials=6, seed=seed, variant=CONTROLS[control]) for control in ("no-delay", "label-swap")}
        for control, data in controlled.items():
            assert {f.id: f.verdict for f in reach_delays.findings(data)}["reach-delays.obstacle-visual-late"] == N, control
        no_delay = controlled["no-delay"]["layouts"]["distal"]["conditions"]
        assert no_delay["visual"]["mean_time_s"] == pytest.approx(no_delay["none"]["mean_time_s"])  # no delay line: no lag


def test_the_steering_field_is_where_the_arm_avoids_the_block(monkeypatch):
    """Ablation: without the free space in the palm's steering field the arm with no delay runs
    into the block on every trial; with it, it gets round on every trial."""
    from engine.arm.reach import reach
    from engine.arm.steering import PalmSteering

    runs = [reach(ArmConfig(), DISTAL_PAST_PROXIMAL_OBSTACLE, seed) for seed in (1000, 1001, 1002)]
    assert all(r.grasped and not r.collided for r in runs)
    monkeypatch.setattr(PalmSteering, "obstacle_input", lambda self, joints, rays: np.zeros(self.space.size))
    runs = [reach(ArmConfig(), DISTAL_PAST_PROXIMAL_OBSTACLE, seed) for seed in (1000, 1001, 1002)]
    assert all(r.collided for r in runs)


def test_each_rays_free_space_is_its_parts_collision_cone_mapped_to_the_palms_directions():
    from engine.arm.body import SENSOR_RAYS
    from engine.arm.geometry import FOREARM_RADIUS_M, HAND_RADIUS_M
    from engine.arm.steering import PalmSteering, SteeringParams, collision_half_width_deg

    geometry = ArmGeometry()
    steering = PalmSteering(0.02, geometry)
    space, params = steering.space, SteeringParams()
    angles = space.angles_deg
    joints = (math.radians(10.0), math.radians(100.0))
    forearm_deg = math.degrees(sum(joints))
    hand_ray = next(i for i, (f, a) in enumerate(SENSOR_RAYS) if f >= 1.0 and a == 0.0)  # straight ahead
    # a hit 1 cm beyond the hand's 4 cm: blocked within 11.25 + asin(0.04 / 0.05) = 64.4 degrees
    # of the ray, free beyond (Bicho's range would be 45.0)
    assert collision_half_width_deg(0.01, HAND_RADIUS_M, 22.5) == pytest.approx(11.25 + math.degrees(math.asin(0.8)))
    rays = tuple(0.01 if i == hand_ray else math.inf for i in range(len(SENSOR_RAYS)))
    dips = steering.obstacle_input(joints, rays)
    off = np.abs((angles - forearm_deg + 180.0) % 360.0 - 180.0)
    assert np.all(dips[off <= 60.0] == -params.depth) and np.all(dips[off >= 90.0] > -0.01)
    assert not steering.obstacle_input(joints, (math.inf,) * len(SENSOR_RAYS)).any()
    # a forearm ray: the palm directions blocked are those that move its point on the forearm
    # within the forearm's cone round the ray (the palm's velocity through J_point J_hand^-1)
    fraction, relative = SENSOR_RAYS[0]
    assert fraction < 1.0
    dips = steering.obstacle_input(joints, tuple(0.03 if i == 0 else math.inf for i in range(len(SENSOR_RAYS))))
    palm = np.stack([np.cos(np.radians(angles)), np.sin(np.radians(angles))])
    moved = geometry.point_jacobian(*joints, fraction) @ np.linalg.solve(geometry.jacobian(*joints), palm)
    moved_off = np.abs((np.degrees(np.arctan2(moved[1], moved[0])) - math.degrees(sum(joints) + relative) + 180.0) % 360.0 - 180.0)
    half = collision_half_width_deg(0.03, FOREARM_RADIUS_M, 22.5)
    assert np.all(dips[moved_off <= half - 5.0] == -params.depth)
    assert np.all(dips[moved_off >= half + 20.0] > -0.01)
    assert 0 < int((dips == -params.depth).sum()) < space.size // 2  # a cone, not a half-turn


def test_a_reach_is_the_same_for_the_same_seed():
    from engine.experiments.arm_trial import reach_trial

    from engine.experiments.trials import MODEL

    assert reach_trial(MODEL, "distal", "visual", 0.5, 11, True) == reach_trial(MODEL, "distal", "visual", 0.5, 11, True)


def test_polar_is_the_fields_frame():
    assert polar(0.0, 0.5) == pytest.approx((90.0, 0.5))


def test_reach_delays_distal_grasped_shows_what_its_label_says():
    """Review r6 #15: the statistic was labelled "lowest Wilson 95 % lower bound of the grasp
    rate" and showed the rate (1, with the bound 0.439 as the interval's low end). It is the
    worst condition's grasp rate, with its Wilson interval; the verdict is on the lower bounds."""
    from engine.experiments.trials import CONDITIONS
    from engine.stats import wilson

    n = 5
    grasped = {"none": [True] * 5, "visual": [True, True, True, True, False], "proprio": [True] * 5}
    trial = lambda condition: {"per_trial": {"grasped": grasped[condition], "collided": [False] * n, "time_s": [4.0] * n}, "mean_time_s": 4.0}
    data = {"trials": n, "duration_s": 20.0,
            "layouts": {layout: {"conditions": {c: trial(c) for c in CONDITIONS}} for layout in ("distal", "distal_past_proximal_obstacle")}}
    finding = {f.id: f for f in reach_delays.findings(data)}["reach-delays.distal-grasped"]
    stat = finding.statistic
    low, high = wilson(4, 5)
    assert (stat.value, stat.low, stat.high, stat.n) == (0.8, low, high, 5)
    assert stat.name == "lowest grasp rate of the conditions (visual; Wilson)", stat.name
    assert stat.text().startswith(f"lowest grasp rate of the conditions (visual; Wilson) = 0.8, 95 % CI [{low:.3g}, ")
    assert finding.verdict == "reproduced" if low > 0.5 else finding.verdict == "not reproduced"
