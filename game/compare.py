"""Comparison: the same level, layout, seed and timeline played under two profiles, side by
side. Only the profile differs, so any difference in the paths is the integration timing's."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from game.profiles import Profile
from game.script import Script, run_script
from game.session import PlayResult, Recorder
from game.validation import GameError


@dataclass
class Comparison:
    a: PlayResult
    b: PlayResult

    def summary(self) -> dict[str, Any]:
        a, b = self.a.summary(), self.b.summary()
        return {
            "level": a["level"],
            "seed": a["seed"],
            "profiles": [a["profile"], b["profile"]],
            "outcomes": [a["outcome"], b["outcome"]],
            "stars": [a["stars"], b["stars"]],
            "collisions": [a["collisions"], b["collisions"]],
            "time_to_target_s": [a["time_to_target_s"], b["time_to_target_s"]],
        }

    def to_json(self) -> dict[str, Any]:
        return {"comparison": self.summary(), "a": self.a.to_json(), "b": self.b.to_json()}


def check_comparable(script: Script) -> None:
    """A comparison's timeline must not change the profile: that would undo the comparison."""
    for index, action in enumerate(script.timeline):
        if action.profile is not None or action.tune is not None:
            key = "profile" if action.profile is not None else "tune"
            raise GameError(
                f"timeline[{index}].{key}: a comparison plays one timeline under two profiles; it cannot change the profile"
            )


def compare(
    script: Script,
    profile_a: Profile,
    profile_b: Profile,
    recorder_for: Callable[[Profile], Recorder | None] | None = None,
) -> Comparison:
    """Run ``script`` under each profile (its own profile is ignored)."""
    check_comparable(script)
    results = []
    for profile in (profile_a, profile_b):
        recorder = recorder_for(profile) if recorder_for is not None else None
        results.append(run_script(script, recorder=recorder, profile=profile))
    return Comparison(*results)
