"""Integration profiles: the built-ins and a therapist's own."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, status
from fastapi import Path as FastPath

from app.web.deps import Records
from game.profiles import BUILTIN_NAMES, BUILTIN_PROFILES, NAME_PATTERN, Profile
from game.validation import GameError, refuse_overrides

StoredName = Annotated[str, FastPath(pattern=NAME_PATTERN, description="a built-in's name or one of yours")]
router = APIRouter(prefix="/api/profiles", tags=["profiles"])


@router.get("")
def list_profiles(records: Records) -> dict[str, list[dict[str, Any]]]:
    return {
        "builtin": [BUILTIN_PROFILES[name].model_dump(mode="json") for name in BUILTIN_NAMES],
        "custom": records.list_profiles(),
    }


@router.post("", status_code=status.HTTP_201_CREATED)
def save_profile(profile: Profile, records: Records) -> dict[str, Any]:
    """Store (or replace) a custom profile under its name. A built-in's name is refused."""
    if profile.name in BUILTIN_PROFILES:
        raise GameError(f"body.name: {profile.name!r} is a built-in profile; choose another name")
    refuse_overrides(profile.model_dump(mode="json"), "body")  # new text; one kept before the rule reads as kept
    records.save_profile(profile)
    return profile.model_dump(mode="json")


@router.get("/{name}")
def get_profile(name: StoredName, records: Records) -> dict[str, Any]:
    if name in BUILTIN_PROFILES:
        return BUILTIN_PROFILES[name].model_dump(mode="json")
    return records.load_profile(name).model_dump(mode="json")
