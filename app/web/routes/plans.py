"""Session plans: how one went (each step's session, outcome and stars). A plan is started
with ``POST /api/sessions`` and a ``plan``; ``POST /api/sessions/{id}/next`` moves it on."""

from __future__ import annotations

import uuid
from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as FastPath

from app.web.deps import Records

router = APIRouter(prefix="/api/plans", tags=["plans"])
PlanId = Annotated[uuid.UUID, FastPath(description="the plan's id")]


@router.get("/{plan_id}")
def show_plan(plan_id: PlanId, records: Records) -> dict[str, Any]:
    return records.plan(str(plan_id))
