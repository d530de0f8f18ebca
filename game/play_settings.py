"""What a therapist sets for the child's page: spoken labels, sounds and their volume, the
attention fan's strength, the idle time after which a session ends itself, and an attempt's
length. Declared once here (range, default, whether it may change live); the REST API checks
against these declarations and the therapist's page builds its controls from
:func:`declarations`."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, StrictBool

from engine.params import Param
from game.levels import Level
from game.validation import Change, Strict, declared

VOLUME = Param("volume", 0.5, 0.0, 1.0, live=True, doc="loudness of the page's sounds")
IDLE = Param(
    "idle_s", 120.0, 10.0, 3600.0, "s", live=True,
    doc="a session with no command and no driving for this long ends itself as abandoned",
)
ATTEMPT = Param(
    "attempt_s", 45.0, 5.0, 600.0, "s", live=False,
    doc="the length of one attempt (the robot's driving time); built-in levels default to 45 s",
)
FAN_CHOICES = ("off", "soft", "clear")
Fan = Literal["off", "soft", "clear"]


class PlaySettings(Strict):
    speech: StrictBool = Field(False, description="speak short labels with the browser's speech synthesis")
    sound: StrictBool = Field(True, description="calm sounds for place, refuse, bump and reach")
    volume: declared(VOLUME) = VOLUME.default
    fan: Fan = Field("soft", description="the attention fan's strength in the arena")
    idle_s: declared(IDLE) = IDLE.default

    def updated(self, change: SettingsChange) -> PlaySettings:
        return PlaySettings.model_validate({**self.model_dump(), **change.model_dump(exclude_none=True)})


class SettingsChange(Change):
    """Some of the settings (the others stay)."""

    speech: StrictBool | None = None
    sound: StrictBool | None = None
    volume: declared(VOLUME) | None = None
    fan: Fan | None = None
    idle_s: declared(IDLE) | None = None


AttemptS = Annotated[declared(ATTEMPT), Field(description=ATTEMPT.doc)]

_LABELS = {
    "speech": "Spoken labels",
    "sound": "Sounds",
    "volume": "Volume",
    "fan": "Attention fan",
    "idle_s": "End when idle after",
}


def declarations() -> list[dict[str, Any]]:
    """The settings as the therapist's page builds its controls from them (all may change live)."""
    defaults = PlaySettings()
    out: list[dict[str, Any]] = []
    for name, info in PlaySettings.model_fields.items():
        entry: dict[str, Any] = {"name": name, "label": _LABELS[name], "default": getattr(defaults, name), "live": True,
                                 "doc": info.description or ""}
        param = {"volume": VOLUME, "idle_s": IDLE}.get(name)
        if param is not None:
            entry |= {"kind": "number", "min": param.low, "max": param.high, "unit": param.unit, "doc": param.doc,
                      "step": 0.05 if name == "volume" else 10}
        elif name == "fan":
            entry |= {"kind": "choice", "choices": list(FAN_CHOICES)}
        else:
            entry |= {"kind": "bool"}
        out.append(entry)
    return out


def attempt_level(level: Level, attempt_s: float | None, *, builtin: bool) -> Level:
    """The level as a live session plays it: an attempt lasts ``attempt_s`` (default: 45 s for a
    built-in level, a therapist's own level's time limit), and the "quick" star needs the goal
    within half of that at most, so a long detour does not earn it."""
    length = attempt_s if attempt_s is not None else (ATTEMPT.default if builtin else level.time_limit_s)
    quick = min(level.quick_time_s, length / 2)
    return Level.model_validate({**level.to_json(), "time_limit_s": length, "star_time_s": quick})
