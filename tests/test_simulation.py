"""The closed loop: reset/step contract, determinism, reaching and avoiding."""

import math

import numpy as np
import pytest

from engine.scene import Box, Scene, Start, Target
from engine.simulation import SensorNoise, SimConfig, Simulation

# Fig. 8's layout: target at the upper right, visible from the start, one block in the way
# (the straight path would clip the block's corner by 2.4 cm).
BLOCKED = Scene(start=Start(0.0, 0.0, 45.0), targets=(Target(0.6, 0.6),), boxes=(Box(0.37, 0.29, 0.06, 0.06),))
OPEN = Scene(targets=(Target(0.55, 0.45),))


def run(scene: Scene, seed: int = 0, **config) -> Simulation:
    sim = Simulation(SimConfig(**config), scene)
    sim.reset(seed=seed)
    while True:
        _, _, terminated, truncated, _ = sim.step()
        if terminated or truncated:
            return sim


def straight_path_hits_block() -> bool:
    """Geometry check of the BLOCKED layout: the start-target segment passes closer to the block
    than the robot's radius."""
    box = BLOCKED.boxes[0]
    for s in np.linspace(0, 1, 400):
        x, y = 0.6 * s, 0.6 * s
        dx = max(abs(x - box.x) - box.width / 2, 0)
        dy = max(abs(y - box.y) - box.height / 2, 0)
        if math.hypot(dx, dy) < SimConfig().robot.body_radius:
            return True
    return False


def test_reset_step_contract():
    sim = Simulation(SimConfig(duration_s=1.0), OPEN)
    observation, info = sim.reset(seed=3)
    assert observation["t"] == 0.0 and observation["u"].shape == (36,)
    assert info["bumps"] == 0
    for _ in range(49):
        _, reward, terminated, truncated, _ = sim.step()
        assert not truncated
    _, reward, terminated, truncated, info = sim.step()
    assert truncated and not terminated and reward == 0.0
    arrays = sim.trace.arrays()
    assert arrays["u"].shape == (51, 36) and arrays["visual"].shape == (51, 36) and arrays["proprio"].shape == (51, 36)
    assert arrays["pose"].shape == (51, 3)
    with pytest.raises(ValueError, match="options"):
        sim.reset(options={"bogus": 1})


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_reaches_open_target(seed):
    sim = run(OPEN, seed=seed, duration_s=60.0)
    assert sim.reached_at is not None
    assert sim.world.bumps == 0
    assert [e["type"] for e in sim.events][-1] == "reached"


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_avoids_obstacle_in_the_way_without_delay(seed):
    assert straight_path_hits_block()
    sim = run(BLOCKED, seed=seed, duration_s=40.0)
    assert sim.reached_at is not None
    assert sim.world.bumps == 0
    # it went around: the path left the straight line by more than the block's near corner
    pose = sim.trace.arrays()["pose"]
    offset = np.abs(pose[:, 0] - pose[:, 1]) / math.sqrt(2)
    assert offset.max() > 0.04


def test_same_seed_same_run_different_seed_different_run():
    a = run(BLOCKED, seed=7, duration_s=6.0).trace.arrays()
    b = run(BLOCKED, seed=7, duration_s=6.0).trace.arrays()
    c = run(BLOCKED, seed=8, duration_s=6.0).trace.arrays()
    for key in ("pose", "u", "visual", "proprio"):
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["pose"], c["pose"])


def test_without_noise_seeds_do_not_matter():
    a = run(BLOCKED, seed=1, duration_s=4.0, noise=SensorNoise.none()).trace.arrays()
    b = run(BLOCKED, seed=2, duration_s=4.0, noise=SensorNoise.none()).trace.arrays()
    np.testing.assert_array_equal(a["pose"], b["pose"])


def test_delays_change_while_running():
    sim = Simulation(SimConfig(duration_s=10.0), BLOCKED)
    sim.reset(seed=0)
    for _ in range(10):
        sim.step()
    sim.set_delays(visual_s=0.8)
    assert sim.visual_line.delay_s == 0.8 and sim.config.visual_delay_s == 0.8
    sim.set_window(0.3)
    assert sim.config.window_s == 0.3
    with pytest.raises(ValueError):
        sim.set_delays(proprio_s=-1.0)
