"""Headless scripted play: a level, a profile, a seed, a timeline of commands at simulated
times, and an end condition, run through the same :class:`PlaySession` as live play.

    {"level": "around-the-block",                 a built-in's name or a whole level
     "profile": "typical",                         a built-in's name or a whole profile
     "seed": 1,
     "timeline": [{"t": 0.0, "place": {"kind": "box", "x": 0.2, "y": 0.3}},
                  {"t": 0.5, "go": true}],
     "until": "reached",                           or "timeout"
     "child": {"code": "C-0042", "nickname": "Robin"}}     optional, for the records

A command at time ``t`` takes effect at the first step boundary at or after ``t``; commands at
the same time keep their order. ``until: "reached"`` ends the session as soon as the goal is
met; both conditions end it once the robot is no longer driving (goal, time limit or "stop")
and no command is left, so ``"timeout"`` plays the whole timeline out.

Everything that can be checked before running is: the JSON, the level and profile, and every
place/move/remove against the layout (inside the arena, off the start, ids that exist). Only a
place onto the robot where it has driven to can still be refused during the run (a "refused"
event).
"""

from __future__ import annotations

import math
import time
from typing import Annotated, Any, Literal, Union

from pydantic import AfterValidator, ConfigDict, Field, model_validator

from engine.input_errors import shown
from engine.progress import Progress
from game.commands import TimedCommand
from game.levels import BUILTIN_ORDER, Layout, LayoutError, Level, builtin_level
from game.profiles import Profile, ProfileRef, resolve_profile
from game.session import PlayResult, PlaySession, Recorder
from game.validation import GameError, Strict, bounded_int, no_override, text, validate

MAX_TIMELINE = 10_000
CODE_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{1,31}$"
Nickname = Annotated[text(40), AfterValidator(no_override)]  # one rule for nicknames too: a script's child and the web's

LevelRef = Union[Literal[BUILTIN_ORDER], Level]


class ChildRef(Strict):
    """A child in the records: a pseudonymous code and a nickname, nothing else."""

    code: Annotated[str, Field(pattern=CODE_PATTERN, strict=True)]
    nickname: Annotated[Nickname, Field(min_length=1, strict=True)] | None = None


class Script(Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    schema_ref: str | None = Field(None, alias="$schema")
    level: LevelRef
    profile: ProfileRef = "typical"
    seed: bounded_int(0, 2**32 - 1) = 0
    timeline: Annotated[list[TimedCommand], Field(max_length=MAX_TIMELINE)] = []
    until: Literal["reached", "timeout"] = "reached"
    child: ChildRef | None = None

    @model_validator(mode="after")
    def _in_order(self) -> Script:
        for index in range(1, len(self.timeline)):
            before, now = self.timeline[index - 1].t, self.timeline[index].t
            if now < before:
                raise ValueError(
                    f"timeline[{index}].t: must not come before the previous command (t = {before:g} s), got {now:g}"
                )
        return self

    @property
    def resolved_level(self) -> Level:
        return self.level if isinstance(self.level, Level) else builtin_level(self.level)

    @property
    def resolved_profile(self) -> Profile:
        return resolve_profile(self.profile)


def parse_script(data: Any, root: str = "") -> Script:
    """Validate a script completely (see the module's docstring); errors are one-line
    GameErrors naming the field, e.g. ``timeline[2].place: box at (2, 0.1) ... reaches outside
    the arena``."""
    if isinstance(data, Script):
        script = data
    elif not isinstance(data, dict):
        raise GameError(f"{root or 'script'}: must be a JSON object, got {type(data).__name__} {shown(data, 40)}")
    else:
        script = validate(Script, data, root)
    check_timeline(script.resolved_level, script.timeline, root)
    return script


def check_timeline(level: Level, timeline: list[TimedCommand], root: str = "") -> None:
    """Dry-run the timeline's place/move/remove on the level's layout (the robot at its start)."""
    layout = Layout(level)
    prefix = f"{root}." if root else ""
    for index, action in enumerate(timeline):
        try:
            layout.apply(action)
        except LayoutError as error:
            raise GameError(f"{prefix}timeline[{index}].{action.command().key}: {error}") from None


def step_of(t: float, dt: float) -> int:
    """The first step boundary at or after ``t`` (the 1e-9 absorbs t = k * dt in floats)."""
    return max(0, math.ceil(t / dt - 1e-9))


class Pacer:
    """Holds a loop to ``factor`` times real time (1: real time), for watching or for tests that
    need a session to be in progress for a while."""

    def __init__(self, factor: float) -> None:
        if not factor > 0:
            raise GameError(f"pace: must be > 0, got {factor}")
        self.factor = factor
        self.start = time.monotonic()

    def wait(self, sim_t: float) -> None:
        ahead = sim_t / self.factor - (time.monotonic() - self.start)
        if ahead > 0.005:
            time.sleep(ahead)


def run_script(
    script: Script,
    recorder: Recorder | None = None,
    pace: float | None = None,
    profile: Profile | None = None,
    progress: Progress | None = None,
) -> PlayResult:
    """Play the script to its end condition; ``profile`` overrides the script's (comparison).
    ``progress`` counts simulated steps (``expected_steps`` is what to expect at most)."""
    session = PlaySession(script.resolved_level, profile or script.resolved_profile, script.seed, recorder)
    actions = [(step_of(action.t, session.dt), action.command()) for action in script.timeline]
    pacer = Pacer(pace) if pace is not None else None
    next_action = 0
    while True:
        if progress is not None:
            progress.update(1)
        while next_action < len(actions) and actions[next_action][0] <= session.steps:
            session.apply(actions[next_action][1])
            next_action += 1
        if script.until == "reached" and session.state == "reached":
            break
        if session.state != "running" and next_action == len(actions):
            break
        session.step()
        if pacer is not None:
            pacer.wait(session.t)
    session.close()
    return session.result()


def expected_steps(script: Script) -> int:
    """About how many steps ``run_script`` takes at most: to the last action, then one attempt
    (the bar's total; a run that reaches its goal stops short of it)."""
    level = script.resolved_level
    last = max((action.t for action in script.timeline), default=0.0)
    return step_of(last + level.time_limit_s, script.resolved_profile.sim_config(level.time_limit_s).dt) + 1
