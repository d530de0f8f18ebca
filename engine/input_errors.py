"""One line for a bad input: the one builder of the error messages of every JSON input (field
specs, sweep files, and the game's levels, profiles, scripts and commands).

``describe(error, root)`` turns a pydantic ValidationError into ``root.path: what is wrong (got
value)``, naming the field the person wrote, not the models' internals.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from typing import Any

from pydantic import ValidationError

# Parts pydantic puts into an error's location that mean nothing to the person who wrote the
# JSON: member types and model class names of unions.
_LOCATION_NOISE = {"str", "int", "float", "bool", "none", "list", "dict"}
# Errors that only say "this union member does not fit"; the member that does fit has the
# error worth reporting.
_MISMATCH = {
    "string_type",
    "literal_error",
    "model_type",
    "model_attributes_type",
    "dict_type",
    "none_required",
    "list_type",
}
# What a place takes, by the error of the union member that did not fit there.
_KINDS = {
    "string_type": "a string",
    "model_type": "an object",
    "model_attributes_type": "an object",
    "dict_type": "an object",
    "list_type": "a list",
    "none_required": "null",
    "int_type": "an integer",
    "float_type": "a number",
    "bool_type": "true or false",
}
_NAMES_A_FIELD = re.compile(r"^[A-Za-z_$][\w$.]*(\[\d+\])*(\.[A-Za-z_$][\w$]*(\[\d+\])*)*( - [\w$]+)?: ")


def shown(value: Any, limit: int = 60) -> str:
    """A value as the error quotes it: its repr, cut short with "..." inside its quotes."""
    text = repr(value)
    if len(text) <= limit:
        return text
    quote = text[-1] if text[-1] in "'\"" else ""
    return text[: limit - 3 - len(quote)] + "..." + quote


def _is_noise(part: str, tags: Collection[str]) -> bool:
    return (
        part in tags
        or part.lower() in _LOCATION_NOISE
        or part[:1].isupper()
        or part.startswith(("literal[", "function-", "list[", "dict[", "tuple[", "union[", "constrained-"))
    )


def location(parts: tuple[Any, ...], root: str, tags: Collection[str] = ()) -> str:
    """('timeline', 3, 'place', 'x') -> 'root.timeline[3].place.x'. ``tags``: the discriminator
    values of tagged unions, which pydantic puts into locations too."""
    text = root
    previous = None
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
        elif not _is_noise(str(part), tags) and part != previous:  # a union tagged by its own key names it twice
            text += f".{part}" if text else str(part)
        previous = part
    return text


def describe(error: ValidationError, root: str, tags: Collection[str] = ()) -> str:
    """The first problem of a validation error as one line: ``root.path: message (got value)``."""
    return describe_errors(error.errors(include_url=False), root, tags)


def describe_errors(errors: list[Any] | tuple[Any, ...], root: str = "", tags: Collection[str] = ()) -> str:
    """The same line from pydantic's list of errors (what FastAPI's RequestValidationError holds)."""
    if not errors:
        return f"{root}: invalid" if root else "invalid input"
    first = next((e for e in errors if e["type"] not in _MISMATCH), None)
    if first is None:
        # every union member refused it: the one that got furthest in is the one the person
        # meant (a level written out whose body is wrong, not a level's name)
        depth = lambda e: sum(1 for part in e["loc"] if isinstance(part, int) or not _is_noise(str(part), tags))
        first = max(errors, key=depth)  # the first of the deepest
        where = location(tuple(first["loc"]), root, tags)
        # refused by every member at the same place: say what the place takes ("a string or an object")
        kinds = list(dict.fromkeys(_KINDS.get(e["type"], "") for e in errors if location(tuple(e["loc"]), root, tags) == where))
        if len(kinds) > 1 and all(kinds):
            got = "" if isinstance(first.get("input"), (dict, list)) else f" (got {shown(first['input'])})"
            return f"{where}: must be {' or '.join(kinds)}{got}" if where else f"must be {' or '.join(kinds)}{got}"
    where = location(tuple(first["loc"]), root, tags)
    if first["type"] == "union_tag_invalid":  # a tagged union's tag names no member: name the tag's field
        ctx = first.get("ctx") or {}
        field = str(ctx.get("discriminator", "")).strip("'")
        return f"{where}.{field}: must be one of {ctx.get('expected_tags')} (got {ctx.get('tag')!r})"
    message = plain_message(first)
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
        # cross-field checks name their own field ("items[2]: ..."): join it to the path
        if _NAMES_A_FIELD.match(message):
            return f"{where}.{message}" if where else message
    if first["type"] not in ("missing", "extra_forbidden") and not isinstance(first.get("input"), (dict, list)):
        message += f" (got {shown(first['input'])})"
    return f"{where}: {message}" if where else message


_CLASS_WORDS = {"a-z": "lowercase letters", "A-Z": "capital letters", "A-Za-z": "letters", "a-zA-Z": "letters", "0-9": "digits"}
_SIMPLE_PATTERN = re.compile(r"^\^\[([^\]]+)\]\[([^\]]+)\]\{(\d+),(\d+)\}\$$")


def _chars(char_class: str) -> str:
    """'A-Za-z0-9_-' -> 'letters, digits, _ and -'."""
    words, rest = [], char_class
    for span in ("A-Za-z", "a-zA-Z", "a-z", "A-Z", "0-9"):
        if span in rest:
            rest = rest.replace(span, "")
            if _CLASS_WORDS[span] not in words:
                words.append(_CLASS_WORDS[span])
    words += list(dict.fromkeys(rest))
    return ", ".join(words[:-1]) + f" and {words[-1]}" if len(words) > 1 else "".join(words)


def _number(value: Any) -> Any:
    """A bound as a person writes it: 100000, not 100000.0."""
    return f"{value:g}" if isinstance(value, float) else value


def plain_message(error: Any) -> str:
    """pydantic's message, in words a therapist reads without knowing regular expressions."""
    kind, message = error["type"], error["msg"]
    if kind == "string_pattern_mismatch":
        pattern = (error.get("ctx") or {}).get("pattern", "")
        simple = _SIMPLE_PATTERN.match(pattern)
        if simple:
            first, rest, fewest, most = simple.groups()
            length = f"at most {int(most) + 1}" if fewest == "0" else f"{int(fewest) + 1} to {int(most) + 1}"
            return f"use {_chars(rest)} only, starting with {_chars(first).replace(' and ', ' or ')}, {length} characters"
        return "is not in the expected form"
    ctx = error.get("ctx") or {}
    words = {
        "missing": "is required",
        "extra_forbidden": "is not a known field",
        "string_too_long": f"must be at most {ctx.get('max_length')} characters",
        "string_too_short": "must not be empty" if ctx.get("min_length") == 1 else f"must be at least {ctx.get('min_length')} characters",
        "too_long": f"must have at most {ctx.get('max_length')} entries",
        "too_short": "must not be empty" if ctx.get("min_length") == 1 else f"must have at least {ctx.get('min_length')} entries",
        "greater_than_equal": f"must be {_number(ctx.get('ge'))} or more",
        "less_than_equal": f"must be {_number(ctx.get('le'))} or less",
        "greater_than": f"must be more than {_number(ctx.get('gt'))}",
        "less_than": f"must be less than {_number(ctx.get('lt'))}",
    }
    if kind in words:
        return words[kind]
    # pydantic's stock phrases, in the words of the rest of the messages
    for stock, plain in (("Input should be a valid ", "must be a "), ("Input should be ", "must be "), ("String should ", "must ")):
        if message.startswith(stock):
            message = plain + message[len(stock):]
            break
    return re.sub(r"\bbe a (?=[aeiou])", "be an ", message)  # "must be an integer"
