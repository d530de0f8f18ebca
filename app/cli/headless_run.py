"""`bindbot run`: one headless closed-loop run written as DIR/run.json and DIR/run.png."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from engine.figures import run_figure
from engine.measures import path_length
from engine.progress import progress_bar
from engine.params import PROPRIO_DELAY, START_HEADING, VISUAL_DELAY, WINDOW
from engine.scene import Box, Scene, Start, Target, scene_around
from engine.simulation import SensorNoise, SimConfig, Simulation



@dataclass(frozen=True)
class RunRequest:
    scene: Scene
    config: SimConfig
    seed: int
    out: Path

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RunRequest:
        """Validate the command line; raises ValueError naming the bad option."""
        for option, param in (("visual_delay", VISUAL_DELAY), ("proprio_delay", PROPRIO_DELAY), ("window", WINDOW)):
            value = getattr(args, option)
            if value is not None:
                try:
                    param.check(value)
                except ValueError as error:
                    raise ValueError(f"--{option.replace('_', '-')}: {str(error).split(': ', 1)[1]}") from None
        if not 0 <= args.seed <= 2**32 - 1:
            raise ValueError(f"--seed: must lie in 0..{2**32 - 1}, got {args.seed}")
        if not 0.0 < args.duration <= 3600.0:
            raise ValueError(f"--duration: must lie in (0, 3600] s, got {args.duration}")
        numbers = [*args.target, *args.start, *(v for box in args.obstacle for v in box)]
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError("--target/--start/--obstacle: numbers must be finite")
        try:
            START_HEADING.check(args.start[2])
        except ValueError as error:
            raise ValueError(f"--start: HEADING_DEG {str(error).split(': ', 1)[1]}") from None
        for i, (_, _, width, height) in enumerate(args.obstacle):
            if not (0.0 < width <= 2.0 and 0.0 < height <= 2.0):
                raise ValueError(f"--obstacle #{i + 1}: width and height must lie in (0, 2] m, got {width} x {height}")
        try:
            scene = scene_around(Start(*args.start), Target(*args.target), tuple(Box(*box) for box in args.obstacle))
        except ValueError as error:
            raise ValueError(f"--{error}") from None
        config = SimConfig(
            visual_delay_s=args.visual_delay,
            proprio_delay_s=args.proprio_delay,
            duration_s=args.duration,
            noise=SensorNoise() if args.noise == "on" else SensorNoise.none(),
        )
        if args.window is not None:
            config = replace(config, window_s=args.window)
        return cls(scene, config, args.seed, args.out)


def run_headless(request: RunRequest, progress: bool = False) -> dict[str, Any]:
    """Run to the target or the time limit; write run.json and run.png; return a summary."""
    sim = Simulation(request.config, request.scene)
    sim.reset(seed=request.seed)
    total = int(round(request.config.duration_s / request.config.dt))
    bar = progress_bar(total, progress, "simulating", unit="step")
    sim.run(on_step=bar.update)
    bar.close()
    request.out.mkdir(parents=True, exist_ok=True)
    arrays = sim.trace.arrays()
    result = run_record(sim, arrays)
    (request.out / "run.json").write_text(json.dumps(result, indent=1))
    title = f"visual delay {sim.config.visual_delay_s:g} s, proprio delay {sim.config.proprio_delay_s:g} s"
    pose = arrays["pose"]
    bumps = [tuple(pose[min(len(pose) - 1, round(e["t"] / request.config.dt)), :2]) for e in sim.events if e["type"] == "bump"]
    run_figure(request.out / "run.png", request.scene, arrays, sim.space, title, bumps)
    return {
        "reached": result["reached"],
        "time_to_target_s": result["time_to_target_s"],
        "collisions": result["collisions"],
        "out": str(request.out),
    }


def run_record(sim: Simulation, arrays: dict) -> dict[str, Any]:
    """What run.json holds: settings, outcome, events and the full trajectory."""
    cfg = sim.config
    pose = arrays["pose"]
    return {
        "seed": sim.seed,
        "settings": {
            "visual_delay_s": cfg.visual_delay_s,
            "proprio_delay_s": cfg.proprio_delay_s,
            "window_s": cfg.window_s,
            "dt_s": cfg.dt,
            "duration_s": cfg.duration_s,
        },
        "scene": _scene_record(sim.scene),
        "reached": sim.reached_at is not None,
        "time_to_target_s": sim.reached_at,
        "response_time_s": sim.response_time_s,
        "collisions": sim.bumps,
        "path_length_m": path_length(pose),
        "events": sim.events,
        "trajectory": {
            "columns": ["t", "x", "y", "heading_deg"],
            "rows": [[round(t, 4), round(x, 5), round(y, 5), round(math.degrees(h), 3)] for t, (x, y, h) in zip(arrays["t"], pose)],
        },
    }


def _scene_record(scene: Scene) -> dict[str, Any]:
    return {
        "bounds": list(scene.bounds),
        "start": {"x": scene.start.x, "y": scene.start.y, "heading_deg": scene.start.heading_deg},
        "targets": [{"x": t.x, "y": t.y, "radius": t.radius} for t in scene.targets],
        "boxes": [{"x": b.x, "y": b.y, "width": b.width, "height": b.height} for b in scene.boxes],
    }
