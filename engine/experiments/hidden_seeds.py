"""Hidden seeds: every experiment on ``count`` seeds (0, 1, ...), and per finding how many of
them reproduce it — whether a verdict is the model's or one seed's luck. On the sweep engine's
Dask cluster, one task per seed and experiment, resumable like the others.

    DIR/seeds.json, DIR/seeds.md
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.experiments.findings import DESCRIPTIVE, REPRODUCED
from engine.experiments.on_dask import run_jobs
from engine.experiments.registry import NAMES, experiment

DEFAULT_COUNT = 20


@dataclass(frozen=True)
class Job:
    index: int
    seed: int
    experiment: str
    trials: int | None

    def __str__(self) -> str:
        return f"{self.experiment} on seed {self.seed}"


def run_job(job: Job) -> dict[str, Any]:
    module = experiment(job.experiment)
    trials = job.trials if job.trials is not None else getattr(module, "DEFAULT_TRIALS", 1)
    found = module.findings(module.run(trials=trials, seed=job.seed))
    return {"seed": job.seed, "experiment": job.experiment, "verdicts": {f.id: f.verdict for f in found},
            "deterministic": {f.id: f.deterministic for f in found}}


def run(out: Path, count: int = DEFAULT_COUNT, trials: int | None = None, scheduler: str | None = None,
        workers: int | None = None, progress: bool = False, results_to: Path | None = None) -> dict[str, Any]:
    """Run (or finish) every experiment on seeds 0..count-1 into ``out`` (its parts); write
    seeds.json and .md into ``results_to`` (default ``out``); return the data."""
    jobs = [Job(i, seed, name, trials) for i, (seed, name) in enumerate((s, n) for s in range(count) for n in NAMES)]
    started = time.perf_counter()
    results, where = run_jobs(out / "seeds-parts", jobs, run_job, f"bindbot-seeds-{count}-{trials}",
                              identity=lambda job: {"seed": job.seed, "experiment": job.experiment},
                              scheduler=scheduler, workers=workers, progress=progress, label="seeds")
    findings: dict[str, dict[str, Any]] = {}
    for result in results:
        for fid, verdict in result["verdicts"].items():
            if verdict == DESCRIPTIVE:
                continue
            row = findings.setdefault(fid, {"seeds": 0, "reproduced": 0, "deterministic": result["deterministic"][fid]})
            row["seeds"] += 1
            row["reproduced"] += verdict == REPRODUCED
    data = {"count": count, "trials": trials, "ran_on": where, "wall_s": round(time.perf_counter() - started, 1), "findings": findings}
    results_to = out if results_to is None else results_to
    (results_to / "seeds.json").write_text(json.dumps(data, indent=1))
    (results_to / "seeds.md").write_text(markdown(data))
    return data


def markdown(data: dict[str, Any]) -> str:
    trials = "default trials" if data["trials"] is None else f"{data['trials']} trials"
    lines = [
        "# bindbot: the findings on hidden seeds",
        "",
        f"Every experiment on seeds 0–{data['count'] - 1}, "
        f"{trials}; ran on {data['ran_on']} in {data['wall_s']:.0f} s. "
        "A deterministic finding involves no seed: it is the same on all of them.",
        "",
        "| finding | seeds that reproduce it |",
        "|---|---|",
    ]
    for fid, row in data["findings"].items():
        mark = " (deterministic)" if row["deterministic"] else ""
        lines.append(f"| `{fid}`{mark} | {row['reproduced']} of {row['seeds']} |")
    return "\n".join(lines) + "\n"
