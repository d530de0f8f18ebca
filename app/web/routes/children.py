"""A therapist's children: pseudonymous records (a code and a nickname), their progress, export
and deletion."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Response, status
from fastapi import Path as FastPath
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from app.web import jobs
from app.web.deps import JobsDep, Live, Records, User
from app.web.live import Refused
from game.script import CODE_PATTERN, Nickname  # one rule for child codes and nicknames, on the command line and here

router = APIRouter(prefix="/api/children", tags=["children"])
ChildCode = Annotated[str, FastPath(pattern=CODE_PATTERN, description="the child's code")]  # a 5,000-character one is a 422, not a 10 KB 404


class ChildBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    code: Annotated[str, Field(pattern=CODE_PATTERN, description="a pseudonymous code, e.g. C-0042; never the child's name")]
    nickname: Nickname = ""


class NicknameBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    nickname: Nickname


@router.get("")
def list_children(records: Records) -> list[dict[str, Any]]:
    return records.list_children()


@router.post("", status_code=status.HTTP_201_CREATED)
def add_child(body: ChildBody, records: Records) -> dict[str, Any]:
    return records.add_child(body.code, body.nickname)


@router.get("/{code}")
def get_child(code: ChildCode, records: Records) -> dict[str, Any]:
    return records.get_child(code)


@router.patch("/{code}")
def rename_child(code: ChildCode, body: NicknameBody, records: Records) -> dict[str, Any]:
    return records.rename_child(code, body.nickname)


@router.delete("/{code}")
def delete_child(code: ChildCode, records: Records, live: Live) -> dict[str, Any]:
    """Delete the child with every session and event of theirs (a family may ask for this).
    Refused (409) while one of the child's sessions is live: end it first."""
    records.check_child(code)  # someone else's child stays a 404
    running = [session.id for session in live.all() if session.child == code and not session.closed]
    if running:
        raise Refused(f"the child {code!r} has a live session ({', '.join(f'#{i}' for i in running)}); end it before deleting the child", status=409, sessions=running)
    return {"deleted": code, **records.delete_child(code)}


@router.get("/{code}/export")
def export_child(code: ChildCode, records: Records) -> Response:
    return Response(
        json.dumps(records.export_child(code), indent=1),
        media_type="application/json",
        headers={"Content-Disposition": f'attachment; filename="bindbot-{code}.json"'},
    )


@router.get("/{code}/progress")
def progress(code: ChildCode, records: Records) -> dict[str, Any]:
    return records.progress(code)


@router.get("/{code}/progress.png", response_class=Response)
async def progress_picture(code: ChildCode, records: Records, user: User, pool: JobsDep) -> Response:
    data = await run_in_threadpool(records.progress, code)
    return Response(await pool.run(user, jobs.progress_png, data), media_type="image/png")
