"""Parameters declared once, with their range and whether they may change while running.

Like nengo's ``Param``: a declaration is data, and every front end reads it — the engine's
checks, the game's profiles, the command line, the web page's sliders (sent in the session's
hello message) and the viser console — instead of repeating a range of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Param:
    """A number with a closed range ``low..high``, a unit, and whether it may change live;
    ``integer``: whole numbers only (the model would cut 36.7 to 36)."""

    name: str
    default: float
    low: float
    high: float
    unit: str = ""
    live: bool = False
    doc: str = ""
    integer: bool = False

    def __post_init__(self) -> None:
        if not self.low <= self.default <= self.high:
            raise ValueError(f"{self.name}: default {self.default} outside {self.low}..{self.high}")

    def check(self, value: Any) -> float:
        """``value`` as a float, or a ValueError naming the parameter and its range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{self.name}: must be a number, got {value!r}")
        number = float(value)
        if not (math.isfinite(number) and self.low <= number <= self.high) or (self.integer and not number.is_integer()):
            what = "be a whole number in" if self.integer else "lie in"
            raise ValueError(f"{self.name}: must {what} {self.low:g}..{self.high:g}{self._unit}, got {value!r}")
        return number

    @property
    def _unit(self) -> str:
        return f" {self.unit}" if self.unit else ""

    def as_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "default": self.default,
            "min": self.low,
            "max": self.high,
            "unit": self.unit,
            "live": self.live,
            "doc": self.doc,
        }


VISUAL_DELAY = Param(
    "visual_delay_s", 0.0, 0.0, 3.0, "s", live=True, doc="processing delay of the visual cue (the target's direction)"
)
PROPRIO_DELAY = Param(
    "proprio_delay_s",
    0.0,
    0.0,
    3.0,
    "s",
    live=True,
    doc="processing delay of the proprioceptive cue (own heading and the obstacle-free space)",
)
WINDOW = Param(
    "window_s",
    0.5,
    0.05,
    2.0,
    "s",
    live=True,
    doc="integration window: the period at which the field's percept is read out into a motor decision",
)

# The robot's heading at the start of a run (degrees, anticlockwise from +x): one range for
# ``bindbot run --start``, a sweep's ``scene.start`` and a game level's ``start.heading_deg``.
# A turn or two either way, as a person writes one; 1e308 was taken.
START_HEADING = Param("heading_deg", 0.0, -360.0, 360.0, "deg", doc="the robot's heading at the start")

# The timing of integration: what the product is about. Every front end takes these ranges.
TIMING: dict[str, Param] = {p.name: p for p in (VISUAL_DELAY, PROPRIO_DELAY, WINDOW)}

# The longest delay a delay line keeps history for.
MAX_DELAY_S = max(VISUAL_DELAY.high, PROPRIO_DELAY.high)


def timing_json() -> dict[str, dict[str, Any]]:
    """The timing declarations as JSON, for the pages and the console."""
    return {name: param.as_json() for name, param in TIMING.items()}


# ---------------------------------------------------------------------------------------------
# The model's other numeric parameters, by their dotted path in SimConfig (engine/config_paths.py),
# with the range a parameter sweep may set them to (engine/sweep/spec.py checks every grid value
# against it before anything runs). The dataclasses check little themselves (EPuckParams and
# SensorNoise nothing): a value outside these ranges failed only inside a sweep's workers, or
# worse (a negative mass trips a C assertion in pymunk and kills the worker process). A range is
# the physically meaningful one, or, where that is open-ended, a generous one around the default;
# a bound that is there because the value scales the work says so. ``integer``: whole numbers only.


@dataclass(frozen=True)
class Range:
    """Where a parameter may be set; its default is the configuration's own (``declared``)."""

    low: float
    high: float
    unit: str = ""
    doc: str = ""
    integer: bool = False


RANGES: dict[str, Range] = {
    # A trial takes duration_s / dt steps, and building one settles the field for 20 tau_s / dt
    # steps (engine/agent.py agree_activation): dt 1e-7 kept the sweep's pre-run check busy
    # for ever, 1e-5 made each trial 2000 times as long. 1 ms is 20 times the default's
    # work, finer than any delay or window a sweep sets (windows from 50 ms), and 0.1 s is the
    # coarsest the model takes.
    "dt": Range(0.001, 0.1, "s", "the time step (a trial's work is duration_s / dt steps)"),
    "field.size": Range(2, 720, "", "the field's number of neurons", integer=True),
    "field.start_deg": Range(-360.0, 360.0, "deg", "the heading of the field's first neuron"),
    "field.step_deg": Range(0.1, 180.0, "deg", "the heading between two neurons"),
    # up to ten times the paper's 0.1 s: a field slower than the longest window (2 s) cannot
    # decide within it, and the settling at each trial's start is 20 tau_s / dt steps
    "field.tau_s": Range(0.001, 1.0, "s", "the field's time constant (above dt)"),
    "field.h": Range(-100.0, 0.0, "", "the resting level (negative: no output without input)"),
    "field.excitation": Range(0.0, 100.0, "", "the interaction kernel's amplitude"),
    "field.excitation_width_deg": Range(0.1, 180.0, "deg", "the interaction kernel's width"),
    "field.global_inhibition": Range(-100.0, 0.0, "", "per supra-threshold cell, added to every cell"),
    "field.output.beta": Range(0.01, 10_000.0, "", "the steepness of a sigmoid output"),
    "field.noise": Range(0.0, 100.0, "", "the field's noise strength"),
    "cues.visual.amplitude": Range(0.0, 100.0, "", "the visual cue's strength (0: no cue)"),
    "cues.visual.width_deg": Range(0.1, 180.0, "deg", "the visual cue's imprecision"),
    "cues.proprio.amplitude": Range(0.0, 100.0, "", "the proprioceptive cue's strength (0: no cue)"),
    "cues.proprio.width_deg": Range(0.1, 180.0, "deg", "the proprioceptive cue's imprecision"),
    "cues.free_space.depth": Range(0.0, 100.0, "", "how far a blocked heading is pushed down"),
    "cues.free_space.sensor_aperture_deg": Range(1.0, 179.0, "deg", "an IR sensor's cone (less than a half turn)"),
    "cues.free_space.edge_deg": Range(0.1, 90.0, "deg", "the soft edge of a blocked sector"),
    "cues.free_space.robot_radius_m": Range(0.001, 0.5, "m", "the robot's radius the free space keeps clear"),
    "boost.tau_s": Range(0.001, 10.0, "s", "the boost's time constant"),
    "boost.ceiling": Range(0.0, 100.0, "", "the boost's largest lift"),
    "exploration.amplitude": Range(0.0, 100.0, "", "the exploration input's strength"),
    "exploration.width_deg": Range(0.1, 180.0, "deg", "the exploration input's width"),
    "exploration.lead_deg": Range(1.0, 179.0, "deg", "how far ahead the exploration input leads"),
    "exploration.move_s": Range(0.0, 600.0, "s", "how long the robot moves before it scans again"),
    "motor.turn_gain": Range(0.01, 100.0, "1/s", "the motor mapping's turn gain"),
    "motor.top_speed": Range(0.001, 2.0, "m/s", "the forward speed at full activation"),
    "robot.body_radius": Range(0.005, 0.5, "m", "the e-puck's body radius"),
    "robot.wheel_base": Range(0.005, 1.0, "m", "the distance between the wheels"),
    "robot.wheel_radius": Range(0.001, 0.5, "m", "the wheel radius (the odometry divides by it)"),
    "robot.max_wheel_speed": Range(0.001, 2.0, "m/s", "each wheel's speed limit"),
    "robot.mass": Range(0.001, 100.0, "kg", "the robot's mass (pymunk needs it positive)"),
    "robot.motor_noise": Range(0.0, 1.0, "", "relative sd of each wheel's speed"),
    "robot.ground_friction": Range(0.0, 10.0, "", "the tyres' ground friction coefficient"),
    "robot.lateral_friction": Range(0.0, 10.0, "", "the wheels' sideways grip"),
    "robot.contact_friction": Range(0.0, 10.0, "", "friction between the body and walls"),
    "robot.encoder_steps_per_rev": Range(1, 100_000, "", "wheel encoder steps per turn", integer=True),
    "noise.ir_noise_sd": Range(0.0, 1000.0, "", "IR reading noise, raw units"),
    "noise.ir_failure_prob": Range(0.0, 1.0, "", "the probability an IR reading fails"),
    "noise.camera_failure_prob": Range(0.0, 1.0, "", "the probability a camera reading fails"),
    "noise.camera_bearing_sd_deg": Range(0.0, 180.0, "deg", "camera bearing noise"),
    "noise.camera_distance_sd": Range(0.0, 10.0, "", "relative camera distance noise"),
    "noise.motor_noise": Range(0.0, 1.0, "", "relative sd of each wheel's speed"),
    "camera_fov_deg": Range(1.0, 360.0, "deg", "the camera's field of view"),
    "ir_range_m": Range(0.001, 0.119, "m", "an IR reading nearer than this detects an obstacle (below the sensor's 0.12 m reach)"),
    "target_memory_s": Range(0.0, 600.0, "s", "how long an unseen target's direction is remembered"),
    # a trial that never reaches its target runs this long: at most an hour (a sweep's
    # top-level duration_s has the same range), at least one step of the finest dt
    "duration_s": Range(0.001, 3600.0, "s", "a trial's time limit"),
}


def declared(config: Any) -> dict[str, Param]:
    """Every numeric parameter of the model, the timing ones included, as a Param: its range from
    ``RANGES`` (or ``TIMING``), its default read from ``config`` (a default ``SimConfig``), so
    each default stays declared once, in its dataclass. What a sweep's grid may name."""
    from engine.config_paths import get_value

    return {
        **{name: Param(name, get_value(config, name), r.low, r.high, r.unit, doc=r.doc, integer=r.integer) for name, r in RANGES.items()},
        **TIMING,
    }
