"""The paper's "time to generate the output potential" for a target ahead, with delayed cues.

As in the paper's simulations behind Figs. 1 and 4, the robot stands turned towards the object
(it is "always located in front of the subject at the moment of grasping"): both cues point at
its direction, the visual one as the camera sees it, the proprioceptive one as the robot's own
heading. The object's distance sets each cue's weight (``CueModel.amplitudes``); each cue passes
through its own delay line; the field (the closed loop's, same parameters) runs until it
produces an output at the object's direction. No motor decision happens before that, so the
body and the world play no part and many conditions are stepped as one batch of fields.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from engine.cues import ProprioSample, VisualSample
from engine.delay_line import DelayLine
from engine.field import Field
from engine.measures import output_at
from engine.simulation import SimConfig

MAX_RESPONSE_S = 3.0


def response_times(
    config: SimConfig,
    distance_m: float,
    direction_deg: float,
    delays: Sequence[tuple[float, float]],
    record: bool = False,
) -> tuple[list[float | None], np.ndarray | None]:
    """Response time (s, None if no output within 3 s) for each (visual, proprio) delay pair;
    with ``record`` also u over time, shaped (steps + 1, len(delays), size)."""
    space = config.field.space
    dt = config.dt
    field = Field(
        config.field.weights(),
        h=config.field.h,
        tau=config.field.tau_s,
        dt=dt,
        output=config.field.output,
        batch_shape=(len(delays),),
    )
    visual_lines = [DelayLine[VisualSample](dt, visual) for visual, _ in delays]
    proprio_lines = [DelayLine[ProprioSample](dt, proprio) for _, proprio in delays]
    seen = VisualSample(direction_deg, distance_m)
    felt = ProprioSample(direction_deg, (), ())
    cues = config.cues
    # the samples never change: each input is one fixed profile, present once its line delivers
    visual_input = cues.visual_input(space, seen)
    proprio_input = cues.proprio_input(space, felt, distance_m)
    stimulus = np.zeros(field.shape)
    times: list[float | None] = [None] * len(delays)
    history = [field.u.copy()] if record else None
    for step in range(1, int(round(MAX_RESPONSE_S / dt)) + 1):
        for i, (visual_line, proprio_line) in enumerate(zip(visual_lines, proprio_lines)):
            visual_line.push(seen)
            proprio_line.push(felt)
            stimulus[i] = (visual_input if visual_line.read() is not None else 0.0) + (
                proprio_input if proprio_line.read() is not None else 0.0
            )
        u = field.step(stimulus)
        if history is not None:
            history.append(u.copy())
        for i in range(len(delays)):
            if times[i] is None and output_at(u[i], space, direction_deg):
                times[i] = round(step * dt, 6)
        if all(t is not None for t in times) and not record:
            break
    return times, (np.array(history) if history is not None else None)
