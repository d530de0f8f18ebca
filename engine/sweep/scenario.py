"""Where a sweep's trials run: a scene and the configuration its trials start from.

The engine knows the paper's layouts and free scenes; a game level is resolved by whoever
knows the game (the command line passes ``game.sweeps.level_scenario``), so the engine imports
nothing from the game. A resolver raises SweepError with what is wrong with the level; the error's
path (``FILE.scenario.level``) is put in front here.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, replace

from engine.scene import Box, Scene, Start, Target, scene_around
from engine.simulation import SimConfig
from engine.sweep.spec import ExperimentScenario, LevelScenario, SceneScenario, SweepError, SweepSpec

VALIDATION_DEFAULT_TARGET_DEG = 30.0
SCENE_TIME_LIMIT_S = 60.0


@dataclass(frozen=True)
class Scenario:
    label: str  # for the report: what the trials ran on
    scene: Scene
    config: SimConfig  # what every trial starts from, before the grid's values


LevelResolver = Callable[[str], Scenario]


def resolve(spec: SweepSpec, level_resolver: LevelResolver | None = None) -> Scenario:
    """The spec's scenario, with its time limit overridden by ``duration_s`` if given."""
    s = spec.scenario
    if isinstance(s, ExperimentScenario):
        scenario = _experiment(s)
    elif isinstance(s, LevelScenario):
        if level_resolver is None:
            raise SweepError(f"{spec.at('scenario.level')}: game levels need the game (run the sweep through bindbot)")
        try:
            scenario = level_resolver(s.level)
        except SweepError as error:
            raise SweepError(f"{spec.at('scenario.level')}: {error}") from None
    else:
        scenario = _scene(s, spec)
    if spec.duration_s is not None:
        scenario = replace(scenario, config=replace(scenario.config, duration_s=spec.duration_s))
    return scenario


def _experiment(s: ExperimentScenario) -> Scenario:
    if s.experiment == "obstacle":
        from engine.experiments import obstacle

        return Scenario("the paper's Fig. 8 layout (engine/experiments/obstacle.py)", obstacle.SCENE, obstacle.CONFIG)
    from engine.experiments import validation

    target = VALIDATION_DEFAULT_TARGET_DEG if s.target_deg is None else s.target_deg
    return Scenario(
        f"the paper's validation layout, target at {target:g} degrees (engine/experiments/validation.py)",
        validation.scene_for(target),
        validation.CONFIG,
    )


_OBSTACLE_NUMBER = re.compile(r"^obstacle #(\d+): ")


def _scene(s: SceneScenario, spec: SweepSpec) -> Scenario:
    d = s.scene
    try:
        scene = scene_around(Start(*d.start), Target(*d.target), tuple(Box(*o) for o in d.obstacles))
    except ValueError as error:
        # scene_around counts from 1 ("obstacle #2: overlaps the start"); the file's path is obstacles[1]
        message = str(error)
        numbered = _OBSTACLE_NUMBER.match(message)
        if numbered:
            where = f"scenario.scene.obstacles[{int(numbered.group(1)) - 1}]"
            message = message[numbered.end():]
        else:
            where = "scenario.scene"
        raise SweepError(f"{spec.at(where)}: {message}") from None
    return Scenario("a scene of its own (start, target, obstacles)", scene, SimConfig(duration_s=SCENE_TIME_LIMIT_S))
