"""Shared pieces of input validation: bounded numbers whose errors name their range, and the
one-line description of a pydantic error (``where.field: what is wrong (got value)``)."""

from __future__ import annotations

import re
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, StrictBool, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from engine.input_errors import describe as describe_input_error
from engine.input_errors import shown
from engine.params import Param


class GameError(ValueError):
    """Input the game cannot use; the message is one line that names the offending field."""


class Strict(BaseModel):
    """Base of every input model: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Change(Strict):
    """Base of a partial change (the settings it names change, the others stay). One that names
    none would change nothing yet be recorded as a change, and a null would be dropped unseen:
    both are errors."""

    @model_validator(mode="before")
    @classmethod
    def _names_something(cls, data: Any) -> Any:
        if isinstance(data, dict):
            nulls = [key for key, value in data.items() if value is None]
            if nulls:
                raise ValueError(f"{nulls[0]}: must not be null (leave it out to keep what it is)")
            if not data:
                raise ValueError(f"needs at least one of {', '.join(cls.model_fields)}")
        return data


def _only_true(value: bool) -> bool:
    if value is not True:
        raise PydanticCustomError("only_true", "must be true (leave it out otherwise)")
    return value


# A command's flag ({"go": true}): only the JSON literal true. pydantic's Literal[True] takes 1
# and 1.0 too, even in strict mode.
Flag = Annotated[StrictBool, AfterValidator(_only_true), Field(json_schema_extra={"const": True})]


# C0 and C1 controls and Unicode's own line and paragraph separators; text with lines keeps tab,
# newline and carriage return (a description typed on Windows)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")
_CONTROL_OR_BREAK = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def text(max_length: int, *, lines: bool = False) -> Any:
    """A person's free text (a nickname, a title; ``lines``: a description, which may have
    line breaks and tabs): no control characters, which no page shows and PostgreSQL refuses
    (a NUL) in a text column."""
    banned = _CONTROL if lines else _CONTROL_OR_BREAK

    def check(value: str) -> str:
        if banned.search(value):
            raise PydanticCustomError("control_character", "must not contain control characters" + ("" if lines else " or line breaks"))
        return value

    # the schema says the same to editors; the check is ours, for its message
    return Annotated[str, Field(max_length=max_length, json_schema_extra={"pattern": f"^[^{banned.pattern[1:-1]}]*$"}), AfterValidator(check)]


# The embeddings and overrides (U+202A..U+202E): one reverses the text after it, in a table cell
# as anywhere. Refused in what a person types now (``no_override``, ``refuse_overrides`` at the
# edges that take new text), never in what was kept or recorded before the rule, which must read
# as it was kept. Isolates (U+2066..U+2069) end at their paragraph and are taken.
_OVERRIDE = re.compile(r"[\u202a-\u202e]")
OVERRIDE_MESSAGE = "must not contain a character that overrides the text's direction (a right-to-left or left-to-right override or embedding)"


def no_override(value: str) -> str:
    if _OVERRIDE.search(value):
        raise PydanticCustomError("direction_override", OVERRIDE_MESSAGE)
    return value


def refuse_overrides(data: Any, root: str) -> None:
    """A GameError naming the first text in ``data`` (a JSON value) that holds an override."""
    if isinstance(data, str):
        if _OVERRIDE.search(data):
            raise GameError(f"{root}: {OVERRIDE_MESSAGE}")
    elif isinstance(data, dict):
        for key, value in data.items():
            refuse_overrides(value, f"{root}.{key}")
    elif isinstance(data, list):
        for index, value in enumerate(data):
            refuse_overrides(value, f"{root}[{index}]")


def _fmt(value: float) -> str:
    return f"{value:g}"


def bounded(lo: float, hi: float, unit: str = "") -> Any:
    """A float in [lo, hi]; an out-of-range value gets "must lie in lo..hi unit".

    pydantic's own ge/le errors name only the bound that was crossed; a child's therapist
    editing a profile needs the whole allowed range, so the check is ours. The JSON schema
    still carries minimum/maximum.
    """
    suffix = f" {unit}" if unit else ""

    def check(value: float) -> float:
        if not lo <= value <= hi:
            raise PydanticCustomError(
                "out_of_range", "must lie in {range}", {"range": f"{_fmt(lo)}..{_fmt(hi)}{suffix}"}
            )
        return value

    return Annotated[
        float,
        Field(strict=True, allow_inf_nan=False, json_schema_extra={"minimum": lo, "maximum": hi}),
        AfterValidator(check),
    ]


def declared(param: Param) -> Any:
    """A float within an engine parameter's declared range (engine/params.py)."""
    return bounded(param.low, param.high, param.unit)


def bounded_int(lo: int, hi: int) -> Any:
    def check(value: int) -> int:
        if not lo <= value <= hi:
            raise PydanticCustomError("out_of_range", "must lie in {range}", {"range": f"{lo}..{hi}"})
        return value

    return Annotated[
        int, Field(strict=True, json_schema_extra={"minimum": lo, "maximum": hi}), AfterValidator(check)
    ]


# Discriminator tags of the game's tagged unions (item kinds), which pydantic puts into locations.
_TAGS = {"target", "box", "circle"}


def describe(error: ValidationError, root: str) -> str:
    """The first problem of a validation error as one line: ``root.path: message (got value)``."""
    return describe_input_error(error, root, _TAGS)


def validate(model: type[BaseModel], data: Any, root: str) -> Any:
    """``model.model_validate(data)`` with any error turned into a one-line GameError."""
    if not isinstance(data, dict):
        raise GameError(f"{root}: must be a JSON object, got {type(data).__name__} {shown(data, 40)}")
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise GameError(describe(error, root)) from None
