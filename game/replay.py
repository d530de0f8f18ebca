"""Replay: a recorded session (level, profile, seed, the timeline of its commands and how many
steps it ran) played again to the identical trajectory.

The timeline is what the session itself recorded: the commands that changed something, each
with the step boundary it was applied at (``t = step * dt``). A fresh session on the same level,
profile and seed that gets the same commands at the same steps computes the same floats, since
the engine is deterministic for a seed and a sequence of operations.
"""

from __future__ import annotations

from typing import Any

from game.commands import Command, TimedCommand
from game.levels import Level, recorded_level
from game.profiles import Profile, parse_profile
from game.script import step_of
from game.session import PlayResult, PlaySession, Recorder
from game.validation import GameError, validate


def timeline_from_events(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The commands a session recorded in its events (``{"t": .., <command>}``, in order)."""
    return [{"t": event["t"], **event["command"]} for event in events if "command" in event]


def replay(
    level: Level,
    profile: Profile,
    seed: int,
    timeline: list[dict[str, Any]],
    steps: int,
    recorder: Recorder | None = None,
) -> PlayResult:
    """Run ``timeline`` on a fresh session for exactly ``steps`` steps, then close it."""
    session = PlaySession(level, profile, seed, recorder)
    actions: list[tuple[int, Command]] = []
    for index, entry in enumerate(timeline):
        action = validate(TimedCommand, entry, f"timeline[{index}]")
        actions.append((step_of(action.t, session.dt), action.command()))
    next_action = 0
    while True:
        while next_action < len(actions) and actions[next_action][0] <= session.steps:
            session.apply(actions[next_action][1])
            next_action += 1
        if session.steps >= steps:
            break
        session.step()
    session.close()
    return session.result()


def replay_record(record: dict[str, Any]) -> PlayResult:
    """Replay a stored session as ``Store.export_session`` gives it (its ``replay`` part)."""
    try:
        spec = record["replay"]
        level = recorded_level(spec["level"], "replay.level")
        try:
            profile = parse_profile(spec["profile"], "replay.profile")
        except GameError as error:  # the first version's cue fields (near_amplitude, ...)
            raise GameError(f"{error} (the session was recorded by an older bindbot whose profile fields this one does not read: it cannot be replayed)") from None
        return replay(level, profile, int(spec["seed"]), spec["timeline"], int(spec["steps"]))
    except KeyError as error:
        raise GameError(f"replay: the record lacks {error.args[0]!r}") from None


def rebuild(session: PlaySession, commands: int) -> PlaySession:
    """``session`` as it would be had it taken only the first ``commands`` of the commands it
    was given (``applied``: the refused ones too, whose events were recorded): a fresh session on
    its level, first profile and seed, given those commands at their steps and stepped to the
    same step. This is how a live session takes back a command whose record could not be
    written (a pymunk space cannot be copied, and the engine is deterministic, so doing it again
    is exact, events and their seqs included). The recorder is handed over afterwards: it sees
    none of the rebuild."""
    fresh = PlaySession(session.level, session.initial_profile, session.seed)
    timeline = session.applied[:commands]
    actions = [(step_of(entry["t"], fresh.dt), {k: v for k, v in entry.items() if k != "t"}) for entry in timeline]
    next_action = 0
    while True:
        while next_action < len(actions) and actions[next_action][0] <= fresh.steps:
            fresh.apply(actions[next_action][1])
            next_action += 1
        if fresh.steps >= session.steps:
            break
        fresh.step()
    fresh.recorder = session.recorder
    return fresh
