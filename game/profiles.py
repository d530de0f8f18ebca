"""Integration profiles: how the robot's two cues are timed and shaped.

A profile is what a therapist chooses or tunes: each cue's delay, the integration window, the
cues' amplitudes and widths, and sensor noise. The built-ins follow the paper's Fig. 8:

* ``typical``: both cues on time;
* ``visual-delayed``: the visual cue arrives 1 s late, so the robot relies on the proximal,
  proprioceptive cue (the paper's model of autistic integration): until vision arrives it has
  no target percept and turns to look, then still avoids the block;
* ``proprio-delayed``: the proprioceptive cue (heading, obstacle-free space) arrives 1 s late,
  so near obstacles are noticed too late and bumped ("clumsy").

Play sessions run on the engine's "full-turn" field (72 neurons over the whole turn), so a star
placed behind the robot is in the field; the research commands keep the paper's 0-180 degrees.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Any, Literal, Union

from pydantic import Field, field_validator

from engine.cues import CueModel, CueParams
from engine.params import PROPRIO_DELAY, VISUAL_DELAY, WINDOW
from engine.arm.config import ArmConfig
from engine.simulation import FIELD_PRESETS, SensorNoise, SimConfig
from game.validation import Change, GameError, Strict, bounded, declared, text, validate

NAME_PATTERN = r"^[a-z0-9][a-z0-9-]{0,39}$"
Name = Annotated[str, Field(pattern=NAME_PATTERN, strict=True)]

# Defaults come from the engine, so a profile with no settings is exactly the engine's model.
_CUES = CueModel()
_NOISE = SensorNoise()
GAME_FIELD = FIELD_PRESETS["full-turn"]

VisualDelay = declared(VISUAL_DELAY)
ProprioDelay = declared(PROPRIO_DELAY)
Window = declared(WINDOW)
Amplitude = bounded(0.5, 20.0)
Width = bounded(2.0, 90.0, "deg")
Probability = bounded(0.0, 0.5)


class VisualCue(Strict):
    """``amplitude`` is the cue's strength, ``width_deg`` its imprecision."""

    amplitude: Amplitude = _CUES.visual.amplitude
    width_deg: Width = _CUES.visual.width_deg


class ProprioCue(Strict):
    amplitude: Amplitude = _CUES.proprio.amplitude
    width_deg: Width = _CUES.proprio.width_deg


class Noise(Strict):
    """Sensor and motor noise (the engine's SensorNoise). ``"on"`` / ``"off"`` are shorthands
    for the engine's defaults / no noise at all."""

    ir_noise_sd: bounded(0.0, 200.0) = _NOISE.ir_noise_sd
    ir_failure_prob: Probability = _NOISE.ir_failure_prob
    camera_failure_prob: Probability = _NOISE.camera_failure_prob
    camera_bearing_sd_deg: bounded(0.0, 20.0, "deg") = _NOISE.camera_bearing_sd_deg
    camera_distance_sd: Probability = _NOISE.camera_distance_sd
    motor_noise: Probability = _NOISE.motor_noise

    def engine(self) -> SensorNoise:
        return replace(SensorNoise(), **self.model_dump())


def _expand_noise(value: Any) -> Any:
    if value == "on":
        return {}
    if value == "off":
        return {name: 0.0 for name in Noise.model_fields}
    if not isinstance(value, (dict, Noise)):
        raise ValueError(f'must be "on", "off" or an object of noise settings ({", ".join(Noise.model_fields)})')
    return value


def profile_label(name: str, based_on: str | None) -> str:
    """How records and pages name a profile: "custom (from typical)" after a live change."""
    return f"{name} (from {based_on})" if based_on else name


class Profile(Strict):
    """One integration profile. Every field has the engine's default except the name."""

    name: Name = "custom"
    title: text(80) = ""
    based_on: Name | None = Field(None, description="the profile this one was changed from while playing")
    visual_delay_s: VisualDelay = VISUAL_DELAY.default
    proprio_delay_s: ProprioDelay = PROPRIO_DELAY.default
    window_s: Window = WINDOW.default
    visual_cue: VisualCue = VisualCue()
    proprio_cue: ProprioCue = ProprioCue()
    noise: Noise = Noise()

    @field_validator("noise", mode="before")
    @classmethod
    def _noise_shorthand(cls, value: Any) -> Any:
        return _expand_noise(value)

    @property
    def label(self) -> str:
        return profile_label(self.name, self.based_on)

    def cues(self) -> CueModel:
        return replace(
            _CUES,
            visual=CueParams(self.visual_cue.amplitude, self.visual_cue.width_deg),
            proprio=CueParams(self.proprio_cue.amplitude, self.proprio_cue.width_deg),
        )

    def arm_config(self) -> ArmConfig:
        """The arm's configuration for this profile: the profile's timing (delays and window);
        the arm's senses are van Beers' (engine/arm/senses.py), so the e-puck's cue shapes and
        sensor noise do not apply to it."""
        return ArmConfig(visual_delay_s=self.visual_delay_s, proprio_delay_s=self.proprio_delay_s, window_s=self.window_s)

    def sim_config(self, duration_s: float) -> SimConfig:
        """The engine's configuration for this profile. The game decides itself when a target
        counts as reached (it may collect several), so the engine never stops on its own."""
        return SimConfig(
            field=GAME_FIELD,
            visual_delay_s=self.visual_delay_s,
            proprio_delay_s=self.proprio_delay_s,
            window_s=self.window_s,
            duration_s=duration_s,
            cues=self.cues(),
            noise=self.noise.engine(),
            stop_at_target=False,
        )


class _PartialCue(Strict):
    amplitude: Amplitude | None = None
    width_deg: Width | None = None


class _PartialNoise(Strict):
    ir_noise_sd: bounded(0.0, 200.0) | None = None
    ir_failure_prob: Probability | None = None
    camera_failure_prob: Probability | None = None
    camera_bearing_sd_deg: bounded(0.0, 20.0, "deg") | None = None
    camera_distance_sd: Probability | None = None
    motor_noise: Probability | None = None


class Tune(Change):
    """A live change of some of the current profile's settings (the others stay)."""

    visual_delay_s: VisualDelay | None = None
    proprio_delay_s: ProprioDelay | None = None
    window_s: Window | None = None
    visual_cue: _PartialCue | None = None
    proprio_cue: _PartialCue | None = None
    noise: _PartialNoise | None = None

    @field_validator("noise", mode="before")
    @classmethod
    def _noise_shorthand(cls, value: Any) -> Any:
        # "on" restores every default; a partial object changes only what it names
        return (
            {name: getattr(_NOISE, name) for name in Noise.model_fields}
            if value == "on"
            else _expand_noise(value)
        )

    def apply_to(self, profile: Profile) -> Profile:
        """The profile with these changes; the result is validated as a whole."""
        merged = profile.model_dump()
        if self.model_dump(exclude_none=True):  # a change: no longer the named profile
            merged |= {"name": "custom", "title": "", "based_on": profile.based_on or profile.name}
        for key, value in self.model_dump(exclude_none=True).items():
            if isinstance(value, dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
        return Profile.model_validate(merged)


BUILTIN_PROFILES: dict[str, Profile] = {
    profile.name: profile
    for profile in (
        Profile(name="typical", title="Typical: both cues on time"),
        Profile(
            name="visual-delayed",
            title="Late vision (relies on the proximal, proprioceptive cue)",
            visual_delay_s=1.0,
        ),
        Profile(
            name="proprio-delayed",
            title="Late proprioception (clumsy with near obstacles)",
            proprio_delay_s=1.0,
        ),
    )
}


BUILTIN_NAMES = ("typical", "visual-delayed", "proprio-delayed")
# a built-in's name or a whole profile, as scripts and commands give it
ProfileRef = Union[Literal[BUILTIN_NAMES], Profile]


def resolve_profile(ref: str | Profile) -> Profile:
    return ref if isinstance(ref, Profile) else builtin_profile(ref)


def builtin_profile(name: str) -> Profile:
    try:
        return BUILTIN_PROFILES[name]
    except KeyError:
        raise GameError(
            f"profile: unknown profile {name!r} (built-ins: {', '.join(BUILTIN_PROFILES)})"
        ) from None


def parse_profile(data: Any, root: str = "profile") -> Profile:
    """A built-in profile's name or a profile as a JSON object; errors are one-line GameErrors."""
    if isinstance(data, Profile):
        return data
    if isinstance(data, str):
        try:
            return builtin_profile(data)
        except GameError as error:
            raise GameError(str(error).replace("profile:", f"{root}:", 1)) from None
    return validate(Profile, data, root)
