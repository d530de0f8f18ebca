"""A built-in game level as a sweep's scenario: the level's layout, the game's field and the
typical profile's settings (the grid changes what it sweeps), the robot sent off at once and
stopped at the first target it reaches, within the level's time limit. Only the e-puck's levels:
a level for the arm (``body: arm``, grasp-the-toy) is refused, not run with the e-puck."""

from __future__ import annotations

from dataclasses import replace

from engine.sweep.scenario import Scenario
from engine.sweep.spec import SweepError
from game.levels import Layout, builtin_levels
from game.profiles import builtin_profile


def level_scenario(name: str) -> Scenario:
    levels = builtin_levels()
    if name not in levels:
        raise SweepError(f"unknown level {name!r} (built-ins: {', '.join(levels)})")  # the caller names the field
    level = levels[name]
    if level.body != "epuck":
        # a sweep's trials are the e-puck's closed loop (engine/sweep/tasks.py); the arm has its
        # own simulation and measures, which the sweep does not run
        epuck = ", ".join(n for n, lv in levels.items() if lv.body == "epuck")
        raise SweepError(f"{name!r} is a level for the arm (body: {level.body}); a sweep runs the e-puck, on {epuck}")
    config = replace(builtin_profile("typical").sim_config(level.time_limit_s), stop_at_target=True)
    return Scenario(f"the game level '{name}' ({level.title})", Layout(level).scene(), config)
