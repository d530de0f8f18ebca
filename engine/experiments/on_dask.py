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
from engine.sweep.spec import SweepError
from engine.sweep.store import write_atomic

RUN_FILE = "run.json"
log = logging.getLogger(__name__)


def run_jobs(
    parts: Path,
    jobs: Sequence[Any],
    function: Callable[[Any], dict],
    tag: str,
    *,
    identity: Callable[[Any], dict[str, Any]],
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    label: str = "runs",
) -> tuple[list[dict], str]:
    """``function(job)`` for every job without a part file in ``parts`` (``job.index`` names it),
    on a Dask cluster; returns every job's result, in job order, and where they ran. ``tag``
    names the run: what decides its results (parts another tag made are removed first, once a
    cluster answers). ``identity(job)``: what its result must hold (a part that does not, or
    cannot be read, is computed again)."""
    from engine.sweep.runner import cluster, dask_map, warm_up

    if parts.is_symlink() or (parts.exists() and not parts.is_dir()):
        raise SweepError(f"{parts}: not a folder of its own (a file or a link); move it away")
    with cluster(scheduler, workers) as (client, where, _):  # nothing is removed or written before one answers
        _only_this_runs(parts, {"tag": tag, "jobs": len(jobs), "code": code_digest()})
        held = _held_parts(parts, jobs, identity)
        todo = [j for j in jobs if j.index not in held]
        bar = progress_bar(len(todo), progress, label, unit="run")

        def arrived(job: Any, result: dict) -> None:
            write_atomic(parts / f"job-{job.index:05d}.json", json.dumps(result).encode())
            held[job.index] = result
            bar.update(1)

        client.run(warm_up)
        try:
            dask_map(client, function, todo, [f"{tag}-{j.index}" for j in todo], arrived, describe=str, done_before=len(held))
        finally:
            bar.close()
    return [held[j.index] for j in jobs], where


def _held_parts(parts: Path, jobs: Sequence[Any], identity: Callable[[Any], dict[str, Any]]) -> dict[int, dict]:
    """The jobs' results on disk, by index; a part that cannot be read, or is another job's (a
    copy under its name), is removed with a warning and its job runs again."""
    held = {}
    for job in jobs:
        path = parts / f"job-{job.index:05d}.json"
        if not os.path.lexists(path):
            continue
        if path.is_symlink() or not path.is_file():
            raise SweepError(f"{path}: not a part (a folder or a link); move it away")
        try:
            result = json.loads(path.read_bytes())
        except (OSError, ValueError) as error:
            result, why = None, f"cannot be read ({type(error).__name__})"
        else:
            why = "is another job's" if not isinstance(result, dict) or any(result.get(k) != v for k, v in identity(job).items()) else ""
        if result is None or why:
            log.warning("bindbot: %s %s; its job runs again", path, why)
            path.unlink()
            continue
        held[job.index] = result
    return held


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
            if isinstance(held, dict) and held.get("tag") == run["tag"]:
                made_by = "the same options, other code: the engine changed since"
            else:
                made_by = f"{held.get('tag')}, not {run['tag']}" if isinstance(held, dict) and held.get("tag") else "an unknown run"
            log.warning("bindbot: %s held the parts of another run (%s); starting afresh", parts, made_by)
            shutil.rmtree(parts)
    parts.mkdir(parents=True, exist_ok=True)
    if not record.exists():
        write_atomic(record, json.dumps(run).encode())
