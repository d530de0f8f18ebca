"""The robustness of every finding: the experiments re-run with the model's parameters moved
±20 %, on the sweep engine's Dask cluster (engine/sweep/runner.py).

The neighbourhood: each parameter scaled by 0.8 and by 1.2 with the others at their values (one
at a time), and a Latin hypercube of ``HYPERCUBE_POINTS`` points with every parameter scaled at
once within [0.8, 1.2]. Each point runs every experiment (a Dask task per point and experiment,
its verdicts on disk as soon as they arrive, so a killed run resumes); a finding's robustness is
the share of the neighbourhood where its verdict is still "reproduced". A finding that holds at
the chosen point but in less than half of the neighbourhood is *fragile*.

    DIR/robustness.json    per finding: the verdict at the chosen point, the counts, the label,
                           and the verdict at every point
    DIR/robustness.md      the table
    DIR/robustness-parts/  one file per finished task (engine/experiments/on_dask.py)
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine.experiments.findings import DESCRIPTIVE, REPRODUCED
from engine.experiments.on_dask import run_jobs
from engine.experiments.registry import EPUCK_NAMES, experiment
from engine.experiments.trials import MODEL, Variant

# τ, h, the kernel, the global inhibition, each cue's amplitude and width, the robot's speed, the
# IR range (the list), by their dotted names in SimConfig
PARAMETERS = (
    "field.tau_s",
    "field.h",
    "field.excitation",
    "field.excitation_width_deg",
    "field.global_inhibition",
    "cues.visual.amplitude",
    "cues.visual.width_deg",
    "cues.proprio.amplitude",
    "cues.proprio.width_deg",
    "motor.top_speed",
    "ir_range_m",
)
SCALES = (0.8, 1.2)
HYPERCUBE_POINTS = 8
HYPERCUBE_SEED = 20
FRAGILE_BELOW = 0.5
ROBUST_FROM = 0.8


def neighbourhood(points: int = HYPERCUBE_POINTS) -> list[Variant]:
    """The chosen point first, then one parameter at a time, then the Latin hypercube."""
    variants = [MODEL]
    for path in PARAMETERS:
        for factor in SCALES:
            variants.append(Variant(f"{path}x{factor:g}", scales=((path, factor),)))
    rng = np.random.default_rng(HYPERCUBE_SEED)
    # each parameter's [0.8, 1.2] cut into `points` strata, one draw in each, strata shuffled per parameter
    strata = np.array([rng.permutation(points) for _ in PARAMETERS])
    draws = (strata + rng.random(strata.shape)) / points
    for k in range(points):
        factors = 0.8 + 0.4 * draws[:, k]
        variants.append(Variant(f"hypercube-{k}", scales=tuple((p, round(float(f), 4)) for p, f in zip(PARAMETERS, factors))))
    return variants


@dataclass(frozen=True)
class Job:
    index: int
    variant: Variant
    experiment: str
    trials: int | None
    seed: int

    def __str__(self) -> str:
        return f"{self.experiment} at {self.variant.name}"


def run_job(job: Job) -> dict[str, Any]:
    """One experiment at one point of the neighbourhood: its verdicts."""
    module = experiment(job.experiment)
    trials = job.trials if job.trials is not None else getattr(module, "DEFAULT_TRIALS", 1)
    found = module.findings(module.run(trials=trials, seed=job.seed, variant=job.variant))
    return {"variant": job.variant.name, "experiment": job.experiment, "verdicts": {f.id: f.verdict for f in found}}


def run(out: Path, trials: int | None = None, seed: int = 0, scheduler: str | None = None, workers: int | None = None,
        progress: bool = False, points: int = HYPERCUBE_POINTS, results_to: Path | None = None) -> dict[str, Any]:
    """Run (or finish) the neighbourhood into ``out`` (its parts); write robustness.json and .md
    into ``results_to`` (default ``out``); return the data."""
    variants = neighbourhood(points)
    jobs = [Job(i, v, name, trials, seed) for i, (v, name) in enumerate((v, n) for v in variants for n in EPUCK_NAMES)]
    started = time.perf_counter()
    results, where = run_jobs(
        out / "robustness-parts", jobs, run_job, f"bindbot-robustness-{seed}-{trials}-{points}",
        identity=lambda job: {"variant": job.variant.name, "experiment": job.experiment},
        scheduler=scheduler, workers=workers, progress=progress, label="robustness",
    )
    data = summarise(results, variants, trials, seed, where, time.perf_counter() - started)
    results_to = out if results_to is None else results_to
    (results_to / "robustness.json").write_text(json.dumps(data, indent=1))
    (results_to / "robustness.md").write_text(markdown(data))
    return data


def summarise(results: list[dict], variants: list[Variant], trials: int | None, seed: int, where: str, wall_s: float) -> dict[str, Any]:
    verdicts: dict[str, dict[str, str]] = {}  # finding -> variant -> verdict
    for result in results:
        for fid, v in result["verdicts"].items():
            verdicts.setdefault(fid, {})[result["variant"]] = v
    one_at_a_time = [v.name for v in variants if v.name != MODEL.name and not v.name.startswith("hypercube")]
    hypercube = [v.name for v in variants if v.name.startswith("hypercube")]
    findings = {}
    for fid, by_variant in verdicts.items():
        model = by_variant.get(MODEL.name)
        if model == DESCRIPTIVE:
            continue
        held_one = sum(by_variant.get(name) == REPRODUCED for name in one_at_a_time)
        held_cube = sum(by_variant.get(name) == REPRODUCED for name in hypercube)
        share = (held_one + held_cube) / (len(one_at_a_time) + len(hypercube))
        if model != REPRODUCED:
            label = "not reproduced at the chosen point"
        elif share < FRAGILE_BELOW:
            label = "fragile"
        elif share >= ROBUST_FROM:
            label = "robust"
        else:
            label = "sensitive"
        findings[fid] = {
            "model": model,
            "one_at_a_time": len(one_at_a_time),
            "one_at_a_time_held": held_one,
            "hypercube": len(hypercube),
            "hypercube_held": held_cube,
            "share_held": round(share, 4),
            "label": label,
            "breaks_at": [name for name in one_at_a_time if by_variant.get(name) != REPRODUCED] if model == REPRODUCED else [],
            "verdicts": by_variant,
        }
    return {
        "parameters": list(PARAMETERS),
        "scales": list(SCALES),
        "hypercube_points": len(hypercube),
        "hypercube": {v.name: dict(v.scales) for v in variants if v.name.startswith("hypercube")},
        "trials": trials,
        "seed": seed,
        "ran_on": where,
        "wall_s": round(wall_s, 1),
        "findings": findings,
    }


def markdown(data: dict[str, Any]) -> str:
    from engine.experiments.report import robustness_table

    lines = [
        "# bindbot: robustness of the findings",
        "",
        f"Parameters: {', '.join(f'`{p}`' for p in data['parameters'])}; each × 0.8 and × 1.2 one at a time, and "
        f"{data['hypercube_points']} Latin-hypercube points within ±20 % (seed {HYPERCUBE_SEED}). Trials: "
        f"{data['trials'] if data['trials'] is not None else 'each experiment’s default'}, seed {data['seed']}; "
        f"ran on {data['ran_on']} in {data['wall_s']:.0f} s.",
        "",
        *robustness_table(data),
        "",
        "Where a finding that holds at the chosen point breaks (one at a time):",
        "",
    ]
    for fid, r in data["findings"].items():
        if r["breaks_at"]:
            lines.append(f"- `{fid}`: {', '.join(r['breaks_at'])}")
    return "\n".join(lines) + "\n"
