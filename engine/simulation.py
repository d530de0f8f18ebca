"""The closed loop, owned by one object in Gymnasium's shape: ``reset(seed=, options=)`` and
``step()``.

Each fixed time step (``dt``, 20 ms by default):

1. sense: the camera gives the target's bearing (turned into a direction of the start frame with
   the odometry heading, and remembered for ``target_memory_s`` once out of view); the infrared
   sensors give obstacle distances; odometry gives the heading;
2. each sample enters its cue's delay line and comes out ``delay`` seconds later;
3. the delayed samples become the visual and proprioceptive inputs of the field, which takes one
   Euler step;
4. at every integration-window boundary the field's peak is read out as the motor decision, held
   until the next boundary; a boundary without a peak starts a search (engine/search.py);
5. the heading dynamics turn the decision (attractor) and the delayed obstacle readings
   (repellers, braking) into wheel speeds; the physics world advances one step.

Headings are in the arena's frame, degrees counter-clockwise from +x; the paper's experiments
start the robot at the origin facing +x, so there this is the robot's starting frame.

The proprioceptive delay delays everything the robot learns from its infrared sensors — the
field's obstacle-free directions and the repellers alike — so a late proprioceptive percept
means late obstacle avoidance. The low-level heading servo reads the odometry directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field, fields, replace
from collections.abc import Callable
from typing import Any

import numpy as np

from engine.controller import ControllerParams, HeadingController
from engine.cues import CueModel, ProprioSample, VisualSample
from engine.delay_line import MAX_DELAY_S, DelayLine
from engine.field import Field
from engine.heading_space import HeadingSpace
from engine.kernels import GaussKernel, interaction_matrix
from engine.measures import output_at
from engine.output import OutputFunction
from engine.robot import EPuckParams, Pose
from engine.scene import Scene
from engine.search import Search, SearchParams
from engine.sensors import Camera, IRSensors, Odometry
from engine.world import World


@dataclass(frozen=True)
class FieldParams:
    """The heading field (the paper's: 36 neurons, 0-180 degrees, Heaviside)."""

    size: int = 36
    start_deg: float = 0.0
    step_deg: float = 5.0
    tau_s: float = 0.1
    h: float = -3.0
    excitation: float = 6.0  # amplitude of the Gaussian interaction kernel
    excitation_width_deg: float = 10.0
    global_inhibition: float = -0.5  # per supra-threshold cell, added to every cell
    output: OutputFunction = OutputFunction("heaviside")
    noise: float = 0.0

    @property
    def space(self) -> HeadingSpace:
        return HeadingSpace(self.size, self.start_deg, self.step_deg)

    def weights(self) -> np.ndarray:
        kernel = GaussKernel(self.space.cells(self.excitation_width_deg), self.excitation)
        return interaction_matrix(kernel, self.size, circular=False, global_strength=self.global_inhibition)


@dataclass(frozen=True)
class SensorNoise:
    """Sensor and motor noise and detection failures (the paper's robot behaved differently from
    the same start because of them)."""

    ir_noise_sd: float = 10.0  # raw units (Enki)
    ir_failure_prob: float = 0.02
    camera_failure_prob: float = 0.02
    camera_bearing_sd_deg: float = 1.0
    camera_distance_sd: float = 0.1  # relative
    motor_noise: float = 0.05  # relative sd of each wheel's speed

    @classmethod
    def none(cls) -> SensorNoise:
        return cls(**{f.name: 0.0 for f in fields(cls)})


@dataclass(frozen=True)
class SimConfig:
    dt: float = 0.02
    field: FieldParams = FieldParams()
    cues: CueModel = CueModel()
    controller: ControllerParams = ControllerParams()
    search: SearchParams = SearchParams()
    robot: EPuckParams = EPuckParams()
    noise: SensorNoise = SensorNoise()
    camera_fov_deg: float = 60.0
    target_memory_s: float = 3.0
    visual_delay_s: float = 0.0
    proprio_delay_s: float = 0.0
    window_s: float = 0.5
    duration_s: float = 60.0
    stop_at_target: bool = True

    def __post_init__(self) -> None:
        for name in ("visual_delay_s", "proprio_delay_s"):
            value = getattr(self, name)
            if not 0.0 <= value <= MAX_DELAY_S:
                raise ValueError(f"{name}: must lie in 0..{MAX_DELAY_S} s, got {value}")
        if not 0.0 < self.window_s <= 5.0:
            raise ValueError(f"window_s: must lie in (0, 5] s, got {self.window_s}")
        if not 0.0 < self.dt <= 0.1:
            raise ValueError(f"dt: must lie in (0, 0.1] s, got {self.dt}")
        if not self.dt < self.field.tau_s:
            raise ValueError(f"dt: must be smaller than the field's tau ({self.field.tau_s} s), got {self.dt}")
        if not self.duration_s > 0:
            raise ValueError(f"duration_s: must be > 0, got {self.duration_s}")


@dataclass
class Trace:
    """Everything recorded per step; arrays on demand."""

    t: list[float] = dataclass_field(default_factory=list)
    pose: list[tuple[float, float, float]] = dataclass_field(default_factory=list)
    u: list[np.ndarray] = dataclass_field(default_factory=list)
    visual: list[np.ndarray] = dataclass_field(default_factory=list)
    proprio: list[np.ndarray] = dataclass_field(default_factory=list)
    decision: list[float] = dataclass_field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.array(self.t),
            "pose": np.array(self.pose).reshape(-1, 3),
            "u": np.array(self.u),
            "visual": np.array(self.visual),
            "proprio": np.array(self.proprio),
            "decision": np.array(self.decision),
        }


class Simulation:
    """One e-puck, its field and its world.

    ``reset(seed=..., options=...)`` builds everything afresh; options may hold ``scene``
    (a :class:`Scene`), ``visual_delay_s``, ``proprio_delay_s``, ``window_s``, ``duration_s``.
    ``step()`` advances one ``dt`` and returns ``(observation, reward, terminated, truncated,
    info)``; reward is 1 on the step the target is reached. Same seed, same options: the same
    run, step for step.
    """

    def __init__(self, config: SimConfig = SimConfig(), scene: Scene | None = None, record: bool = True) -> None:
        self.config = config
        self.scene = scene if scene is not None else Scene()
        self.record = record
        self.space = config.field.space
        self._weights = config.field.weights()
        self.world: World | None = None

    # ------------------------------------------------------------------ Gymnasium-style API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        options = dict(options or {})
        if "scene" in options:
            self.scene = options.pop("scene")
        overrides = {k: options.pop(k) for k in ("visual_delay_s", "proprio_delay_s", "window_s", "duration_s") if k in options}
        if options:
            raise ValueError(f"options: unknown key(s) {sorted(options)}")
        if overrides:
            self.config = replace(self.config, **overrides)
        cfg = self.config
        self.seed = seed
        root = np.random.SeedSequence(seed)
        world_seed, sensor_seed, field_seed = root.spawn(3)
        self.rng = np.random.default_rng(sensor_seed)
        robot = replace(cfg.robot, motor_noise=cfg.noise.motor_noise)
        self.world = World(bounds=self.scene.bounds, dt=cfg.dt, params=robot, rng=np.random.default_rng(world_seed))
        self.scene.build(self.world)
        start = self.scene.start
        self.world.place_robot(start.x, start.y, start.heading)
        self.odometry = Odometry.for_epuck(robot)
        self.odometry.reset(Pose(start.x, start.y, start.heading))
        self.ir = IRSensors(noise_sd=cfg.noise.ir_noise_sd, failure_prob=cfg.noise.ir_failure_prob)
        self.camera = Camera(
            fov_deg=cfg.camera_fov_deg,
            failure_prob=cfg.noise.camera_failure_prob,
            bearing_noise_deg=cfg.noise.camera_bearing_sd_deg,
            distance_noise=cfg.noise.camera_distance_sd,
        )
        self.field = Field(
            self._weights,
            h=cfg.field.h,
            tau=cfg.field.tau_s,
            dt=cfg.dt,
            output=cfg.field.output,
            noise=cfg.field.noise,
            rng=np.random.default_rng(field_seed),
        )
        self.controller = HeadingController(cfg.controller, robot)
        self.visual_line: DelayLine[VisualSample | None] = DelayLine(cfg.dt, cfg.visual_delay_s)
        self.proprio_line: DelayLine[ProprioSample] = DelayLine(cfg.dt, cfg.proprio_delay_s)
        self._window_steps = max(1, int(round(cfg.window_s / cfg.dt)))
        self._steps = 0
        self._memory: VisualSample | None = None
        self._memory_age = math.inf
        self._perceived_distance: float | None = None
        self.search = Search(cfg.search, self.rng, (self.space.start_deg, self.space.end_deg))
        self.decision_deg: float | None = None
        self.visual_input = np.zeros(self.space.size)
        self.proprio_input = np.zeros(self.space.size)
        self.command = HeadingController.stop()
        self.events: list[dict[str, Any]] = []
        self._bumps_seen = 0
        self.reached_at: float | None = None
        self.first_output_at: float | None = None
        self.cue_onset_s = 0.0
        self.trace = Trace()
        self._record_step()
        return self.observation(), self.info()

    def step(self, action: Any = None) -> tuple[dict, float, bool, bool, dict]:
        """Advance one time step. ``action`` is unused: the field and the controller drive."""
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        cfg = self.config
        world = self.world
        estimate = self.odometry.pose  # unchanged until the world has moved, at the end of the step
        odometry_heading = estimate.heading
        heading_deg = math.degrees(odometry_heading)

        # 1-2. sense, then each cue through its own delay line
        self.visual_line.push(self._see(odometry_heading))
        distances = self.ir.detect(world, self.rng)
        self.proprio_line.push(ProprioSample(heading_deg, tuple(heading_deg + a for a in self.ir.angles_deg), distances))
        visual = self.visual_line.read()
        proprio = self.proprio_line.read()

        # 3. integrate
        self.visual_input = cfg.cues.visual_input(self.space, visual)
        if visual is not None:
            self._perceived_distance = visual.distance_m
        self.proprio_input = cfg.cues.proprio_input(self.space, proprio, self._perceived_distance)
        u = self.field.step(self.visual_input + self.proprio_input)
        self._steps += 1
        now = self._steps * cfg.dt
        if self.first_output_at is None:
            cued = self._target_direction_deg()
            if cued is not None and output_at(u, self.space, cued):
                self.first_output_at = now
                self._event("output", direction_deg=cued, response_time_s=now - self.cue_onset_s)

        # 4. the window: read the percept out into a motor decision
        if self._steps % self._window_steps == 0:
            self.decision_deg = self.space.peak_heading(u)

        # 5. act
        if self.reached_at is not None and cfg.stop_at_target:
            self.command = HeadingController.stop()
        else:
            # no decision at the last window boundary (none yet before the first): search
            scan_rate = None
            self.search.visit(estimate.x, estimate.y)
            if self.decision_deg is None and self._steps >= self._window_steps:
                seen = None if visual is None else visual.target_deg
                scan_rate = self.search.turn_rate(cfg.dt, estimate.x, estimate.y, heading_deg, seen)
            else:
                self.search.stop()
            attractor = self.decision_deg
            if attractor is None and self.search.active:
                attractor = heading_deg  # exploring: straight on
            self.command = self.controller.command(heading_deg, attractor, proprio, scan_rate=scan_rate)
        world.set_wheel_speeds(self.command.left, self.command.right)
        world.step()
        self.odometry.update(*world.wheel_travel())

        reward = 0.0
        if world.bumps > self._bumps_seen:  # (bump_events is a copy: taken only when there is news)
            for t, key in world.bump_events[self._bumps_seen :]:
                self._event("bump", at=t, item=key)
            self._bumps_seen = world.bumps
        if self.reached_at is None:
            target = world.target_reached()
            if target is not None:
                self.reached_at = now
                reward = 1.0
                self._event("reached", item=target)
        terminated = self.reached_at is not None and cfg.stop_at_target
        truncated = not terminated and now >= cfg.duration_s - 1e-9
        if truncated:
            self._event("timeout")
        self._record_step()
        return self.observation(), reward, terminated, truncated, self.info()

    def run(self, on_step: Callable[[], object] | None = None) -> None:
        """Step until the target is reached or time is up; ``on_step`` after every step."""
        while True:
            _, _, terminated, truncated, _ = self.step()
            if on_step is not None:
                on_step()
            if terminated or truncated:
                return

    # ------------------------------------------------------------------ live changes
    def set_delays(self, visual_s: float | None = None, proprio_s: float | None = None) -> None:
        """Change a cue's delay while running (the lines keep 3 s of history)."""
        changes = {}
        if visual_s is not None:
            self.visual_line.delay_s = visual_s
            changes["visual_delay_s"] = visual_s
        if proprio_s is not None:
            self.proprio_line.delay_s = proprio_s
            changes["proprio_delay_s"] = proprio_s
        self.config = replace(self.config, **changes)

    def set_window(self, window_s: float) -> None:
        self.config = replace(self.config, window_s=window_s)
        self._window_steps = max(1, int(round(window_s / self.config.dt)))

    def set_cues(self, cues: CueModel) -> None:
        """Change the cues' amplitudes and widths while running (used from the next step)."""
        self.config = replace(self.config, cues=cues)

    # ------------------------------------------------------------------ readouts
    @property
    def time(self) -> float:
        return self._steps * self.config.dt

    @property
    def response_time_s(self) -> float | None:
        return None if self.first_output_at is None else self.first_output_at - self.cue_onset_s

    def observation(self) -> dict[str, Any]:
        pose = self.world.robot_pose
        return {
            "t": self.time,
            "pose": (pose.x, pose.y, pose.heading),
            "u": self.field.u,
            "visual": self.visual_input,
            "proprio": self.proprio_input,
            "decision_deg": self.decision_deg,
        }

    def info(self) -> dict[str, Any]:
        return {
            "bumps": self.world.bumps,
            "reached_at": self.reached_at,
            "response_time_s": self.response_time_s,
            "in_contact": self.world.in_contact,
        }

    # ------------------------------------------------------------------ internals
    def _see(self, odometry_heading: float) -> VisualSample | None:
        seen = self.camera.observe(self.world, self.rng)
        if seen is not None:
            bearing, distance = seen
            self._memory = VisualSample(math.degrees(odometry_heading + bearing), distance)
            self._memory_age = 0.0
            return self._memory
        self._memory_age += self.config.dt
        return self._memory if self._memory_age <= self.config.target_memory_s else None

    def _target_direction_deg(self) -> float | None:
        """True direction of the nearest target from the robot, in the field's frame."""
        targets = self.world.targets
        if not targets:
            return None
        pose = self.world.robot_pose
        nearest = min(targets, key=lambda t: (t.x - pose.x) ** 2 + (t.y - pose.y) ** 2)
        return math.degrees(math.atan2(nearest.y - pose.y, nearest.x - pose.x))

    def _event(self, kind: str, at: float | None = None, **details: Any) -> None:
        self.events.append({"t": round(self.time if at is None else at, 6), "type": kind, **details})

    def _record_step(self) -> None:
        if not self.record:
            return
        pose = self.world.robot_pose
        trace = self.trace
        trace.t.append(self.time)
        trace.pose.append((pose.x, pose.y, pose.heading))
        trace.u.append(self.field.u.copy())
        trace.visual.append(self.visual_input)
        trace.proprio.append(self.proprio_input)
        trace.decision.append(math.nan if self.decision_deg is None else self.decision_deg)
