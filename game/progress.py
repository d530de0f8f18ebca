"""A child's progress over sessions, from the summaries the records keep."""

from __future__ import annotations

from typing import Any


# a session record's states (game/store/models.py): running, then finished or abandoned (it
# ended), or interrupted (cut off: the process recording it died)
SESSION_STATES = ("running", "finished", "abandoned", "interrupted")
ENDED_STATES = ("finished", "abandoned")


def child_progress(child: dict[str, Any], sessions: list[dict[str, Any]]) -> dict[str, Any]:
    """Per session (oldest first) and per level: stars, bumps, time to the goal. Sessions that
    were cut off are listed but do not count towards the totals."""
    rows = []
    for session in sessions:
        summary = session.get("summary") or {}
        rows.append(
            {
                "id": session["id"],
                "started_at": session["started_at"],
                "level": session["level"],
                "profile": session["profile"],
                "state": session["state"],
                "outcome": session["outcome"],
                "stars": session["stars"],
                "collisions": session["collisions"],
                "time_to_target_s": summary.get("time_to_target_s"),
            }
        )
    finished = [row for row in rows if row["state"] in ENDED_STATES]
    levels: dict[str, dict[str, Any]] = {}
    for row in finished:
        level = levels.setdefault(
            row["level"],
            {
                "sessions": 0,
                "reached": 0,
                "best_stars": 0,
                "last_stars": 0,
                "fewest_bumps": None,
                "best_time_s": None,
            },
        )
        level["sessions"] += 1
        level["reached"] += row["outcome"] == "reached"
        level["best_stars"] = max(level["best_stars"], row["stars"] or 0)
        level["last_stars"] = row["stars"] or 0
        bumps = row["collisions"] or 0
        level["fewest_bumps"] = bumps if level["fewest_bumps"] is None else min(level["fewest_bumps"], bumps)
        if row["time_to_target_s"] is not None:
            best = level["best_time_s"]
            level["best_time_s"] = (
                row["time_to_target_s"] if best is None else min(best, row["time_to_target_s"])
            )
    return {
        "child": child,
        "sessions": rows,
        "finished": len(finished),
        "stars_total": sum(row["stars"] or 0 for row in finished),
        "by_level": levels,
    }
