"""Cues, delay lines, the integration window and the response time."""

import math
from dataclasses import replace

import numpy as np
import pytest

from engine.cues import CueModel, CueParams, ProprioSample, VisualSample
from engine.delay_line import DelayLine
from engine.heading_space import HeadingSpace
from engine.measures import output_at, response_time
from engine.scene import Scene, Start, Target
from engine.simulation import SensorNoise, SimConfig, Simulation

SPACE = HeadingSpace()


def test_delay_line_reads_samples_delay_steps_late():
    line: DelayLine[int] = DelayLine(dt=0.02, delay_s=0.1)
    out = []
    for k in range(10):
        line.push(k)
        out.append(line.read())
    assert out == [None] * 5 + [0, 1, 2, 3, 4]


def test_delay_line_changes_while_running():
    line: DelayLine[int] = DelayLine(dt=0.02, delay_s=0.0)
    for k in range(100):
        line.push(k)
    assert line.read() == 99
    line.delay_s = 1.0  # reach back 50 steps into the kept history
    assert line.read() == 49
    line.delay_s = 0.2
    assert line.read() == 89
    with pytest.raises(ValueError, match="delay"):
        line.delay_s = 3.5
    assert line.delay_s == 0.2  # a refused change changes nothing


def test_cue_inputs_are_gaussians_over_heading():
    cues = CueModel(visual=CueParams(6.0, 10.0), proprio=CueParams(4.0, 20.0))
    visual = cues.visual_input(SPACE, VisualSample(60.0))  # unknown distance: the far amplitude
    assert visual.max() == pytest.approx(6.0)
    assert SPACE.angles_deg[np.argmax(visual)] == 60.0
    assert visual[SPACE.index_of(70.0)] == pytest.approx(6.0 * math.exp(-0.5))
    assert not cues.visual_input(SPACE, None).any()
    far = (1.0,) * 8
    proprio = cues.proprio_input(SPACE, ProprioSample(90.0, tuple(np.linspace(0, 315, 8).tolist()), far))
    assert proprio.max() == pytest.approx(4.0)
    assert proprio[SPACE.index_of(110.0)] == pytest.approx(4.0 * math.exp(-0.5))


def test_cue_weights_follow_target_distance():
    cues = CueModel()
    near_visual, near_proprio = cues.amplitudes(0.0)
    far_visual, far_proprio = cues.amplitudes(5.0)
    assert near_proprio > near_visual and far_visual > far_proprio
    half = cues.amplitudes(cues.reach_m)
    assert half[0] == pytest.approx((near_visual + cues.visual.amplitude) / 2)
    assert cues.amplitudes(None) == (cues.visual.amplitude, cues.proprio.amplitude)
    assert cues.visual_input(SPACE, VisualSample(60.0, 0.05)).max() < cues.visual_input(SPACE, VisualSample(60.0, 1.0)).max()


def test_obstacle_seen_by_ir_dips_the_proprioceptive_cue():
    cues = CueModel()
    free = cues.proprio_input(SPACE, ProprioSample(90.0, (72.0, 108.0), (1.0, 1.0)))
    blocked = cues.proprio_input(SPACE, ProprioSample(90.0, (72.0, 108.0), (1.0, 0.02)))
    assert blocked[SPACE.index_of(108)] < free[SPACE.index_of(108)] - 1.0
    assert blocked[SPACE.index_of(72)] > blocked[SPACE.index_of(108)]  # the free side stays higher


def test_response_time_measure():
    times = np.arange(5) * 0.1
    u = np.full((5, 36), -1.0)
    u[3, SPACE.index_of(90)] = 0.5
    assert response_time(times, u, SPACE, 90.0) == pytest.approx(0.3)
    assert response_time(times, u, SPACE, 30.0) is None
    assert output_at(u[3], SPACE, 92.0)


def one_cue_run(visual_delay: float, proprio_delay: float, only: str) -> float:
    """Response time with one cue switched off (amplitude 0) and the other strong enough alone;
    the robot faces the target."""
    strong, off = 6.0, 0.0
    visual, proprio = (strong, off) if only == "visual" else (off, strong)
    cues = replace(
        CueModel(),
        visual=replace(CueModel().visual, amplitude=visual),
        proprio=replace(CueModel().proprio, amplitude=proprio),
        near_visual_amplitude=visual,
        near_proprio_amplitude=proprio,
    )
    config = SimConfig(cues=cues, noise=SensorNoise.none(), visual_delay_s=visual_delay, proprio_delay_s=proprio_delay, duration_s=3.0)
    scene = Scene(start=Start(0.0, 0.0, 60.0), targets=(Target(0.5 * math.cos(math.radians(60)), 0.5 * math.sin(math.radians(60))),))
    sim = Simulation(config, scene)
    sim.reset(seed=0)
    while sim.response_time_s is None:
        _, _, terminated, truncated, _ = sim.step()
        assert not (terminated or truncated)
    return sim.response_time_s


@pytest.mark.parametrize("only", ["visual", "proprio"])
@pytest.mark.parametrize("delay", [0.1, 0.34, 0.7, 1.2])
def test_delay_shifts_response_by_delay(only, delay):
    dt = SimConfig().dt
    baseline = one_cue_run(0.0, 0.0, only)
    delayed = one_cue_run(delay, 0.0, only) if only == "visual" else one_cue_run(0.0, delay, only)
    assert delayed - baseline == pytest.approx(delay, abs=dt + 1e-9)


def test_window_sets_when_percept_becomes_decision():
    for window in (0.3, 0.5, 0.8):
        config = SimConfig(noise=SensorNoise.none(), window_s=window, duration_s=3.0)
        scene = Scene(start=Start(0.0, 0.0, 60.0), targets=(Target(0.25, 0.43),))
        sim = Simulation(config, scene)
        sim.reset(seed=0)
        decisions = []
        for _ in range(120):
            sim.step()
            decisions.append(sim.decision_deg)
        first = next(i for i, d in enumerate(decisions) if d is not None)
        steps = round(window / config.dt)
        assert (first + 1) % steps == 0  # decisions are taken at window boundaries only
        changes = [i + 1 for i in range(1, len(decisions)) if decisions[i] != decisions[i - 1]]
        assert all(c % steps == 0 for c in changes)
