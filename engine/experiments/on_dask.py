"""Experiment runs as Dask tasks, each result on disk as soon as it arrives: what the robustness
and hidden-seed runs are made of. The cluster and the submission loop are the sweep engine's
(engine/sweep/runner.py); a killed run resumes from the parts it left.

The parts' folder says which run made them (``run.json``: the run's tag, which names what sets
its results, the number of jobs and a digest of the engine's code): parts of another run
(another --trials, --seed or --count, or another version of the model) are not this run's
results, and are removed before it starts."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from engine.progress import progress_bar

RUN_FILE = "run.json"
log = logging.getLogger(__name__)


def run_jobs(
    parts: Path,
    jobs: Sequence[Any],
    function: Callable[[Any], dict],
    tag: str,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    label: str = "runs",
) -> tuple[list[dict], str]:
    """``function(job)`` for every job without a part file in ``parts`` (``job.index`` names it),
    on a Dask cluster; returns every job's result, in job order, and where they ran. ``tag``
    names the run: what decides its results (parts another tag made are removed first)."""
    from engine.sweep.runner import cluster, dask_map, warm_up

    _only_this_runs(parts, {"tag": tag, "jobs": len(jobs), "code": code_digest()})
    done = {int(p.stem.split("-")[1]) for p in parts.glob("job-*.json")}
    todo = [j for j in jobs if j.index not in done]
    bar = progress_bar(len(todo), progress, label, unit="run")

    def arrived(job: Any, result: dict) -> None:
        path = parts / f"job-{job.index:05d}.json"
        temporary = path.with_suffix(".tmp")
        temporary.write_text(json.dumps(result))
        os.replace(temporary, path)
        bar.update(1)

    with cluster(scheduler, workers) as (client, where, _):
        client.run(warm_up)
        try:
            dask_map(client, function, todo, [f"{tag}-{j.index}" for j in todo], arrived, describe=str)
        finally:
            bar.close()
    return [json.loads((parts / f"job-{j.index:05d}.json").read_text()) for j in jobs], where


def code_digest() -> str:
    """The engine's source (every .py under engine/), hashed: what a part's results also depend on."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def _only_this_runs(parts: Path, run: dict[str, Any]) -> None:
    record = parts / RUN_FILE
    if parts.exists():
        try:
            held = json.loads(record.read_text())
        except (OSError, ValueError):
            held = None  # none (made before parts said their run), or unreadable: not known to be this run's
        if held != run:
            made_by = held.get("tag") if isinstance(held, dict) else "an unknown run"
            log.warning("bindbot: %s held the parts of another run (%s, not %s); starting afresh", parts, made_by, run["tag"])
            shutil.rmtree(parts)
    parts.mkdir(parents=True, exist_ok=True)
    if not record.exists():
        temporary = record.with_suffix(".tmp")
        temporary.write_text(json.dumps(run))
        os.replace(temporary, record)
