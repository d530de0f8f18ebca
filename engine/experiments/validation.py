"""Figs. 6-7: the model validation on the robot. An arena with several obstacles; the target
hidden behind one of them, in the direction 30, 60, 135 or 165 degrees; no delay; many noisy
trials per direction.

Finding: the robot finds the target and avoids the obstacles in every direction, with similar
reliability across directions.

The layout: the robot starts at the origin facing +x; the target is 0.8 m away; a 25 cm block
stands across the line of sight 0.35 m out, so the target cannot be seen from the start; three
more blocks stand elsewhere in the arena. The robot has to search (engine/search.py) until it
sees the target, then go round the blocks to it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.experiments.arena_trial import arena_trial, point_on, summarise
from engine.experiments.findings import Finding
from engine.experiments.trials import results_of, run_trials, trial_seeds
from engine.scene import Box, Scene, Start, Target
from engine.simulation import SimConfig

NAME = "validation"
NOTES = (
    "The field covers 0-180 degrees only, so the robot cannot head for a target south of it; the search backs "
    "off southwards when it sees a target it cannot represent (engine/search.py). The search, not the field, "
    "sets how long finding takes."
)
TARGETS_DEG = [30.0, 60.0, 135.0, 165.0]
TARGET_DISTANCE_M = 0.8
HIDING_BLOCK_M = 0.35
ARENA = (-1.1, -0.6, 1.1, 1.0)
OTHER_BLOCKS = (Box(0.0, 0.7, 0.12, 0.12), Box(0.6, -0.1, 0.1, 0.1), Box(-0.6, -0.1, 0.1, 0.1))
TIME_LIMIT_S = 120.0
DEFAULT_TRIALS = 30
MIN_SUCCESS = 0.8
MAX_SPREAD = 0.2


def scene_for(target_deg: float) -> Scene:
    block_x, block_y = point_on(target_deg, HIDING_BLOCK_M)
    target_x, target_y = point_on(target_deg, TARGET_DISTANCE_M)
    return Scene(
        bounds=ARENA,
        start=Start(0.0, 0.0, 0.0),
        targets=(Target(target_x, target_y),),
        boxes=(Box(block_x, block_y, 0.05, 0.25, angle_deg=target_deg), *OTHER_BLOCKS),
    )


def _trial(target_deg: float, seed: int) -> dict:
    return arena_trial(SimConfig(duration_s=TIME_LIMIT_S), scene_for(target_deg), seed)


def run(trials: int = DEFAULT_TRIALS, seed: int = 0, progress: bool = False) -> dict:
    seeds = trial_seeds(seed, trials)
    jobs = [(direction, trial_seed) for direction in TARGETS_DEG for trial_seed in seeds]
    outcomes = run_trials(_trial, jobs, progress=progress, label=NAME)
    results = []
    for direction in TARGETS_DEG:
        runs = results_of(jobs, outcomes, direction)
        results.append({"target_deg": direction, **summarise(runs), "runs": runs})
    return {
        "targets_deg": TARGETS_DEG,
        "trials": trials,
        "seed": seed,
        "time_limit_s": TIME_LIMIT_S,
        "success": "reached the target within the time limit without touching an obstacle",
        "results": results,
    }


def findings(data: dict) -> list[Finding]:
    rates = [r["success_rate"] for r in data["results"]]
    measured = ", ".join(
        f"{r['target_deg']:g}°: {r['success_rate']:.2f} (reached {r['reach_rate']:.2f}, collided {r['collision_rate']:.2f}, {_s(r['mean_time_s'])})"
        for r in data["results"]
    )
    return [
        Finding(
            NAME,
            "the robot finds the hidden target and avoids the obstacles in every direction",
            f"success rate >= {MIN_SUCCESS} in every direction, {data['trials']} noisy trials each",
            measured,
            min(rates) >= MIN_SUCCESS and data["trials"] >= 20,
        ),
        Finding(
            NAME,
            "the reliability is similar across directions",
            f"max - min success rate <= {MAX_SPREAD}",
            f"max {max(rates):.2f} - min {min(rates):.2f} = {max(rates) - min(rates):.2f}",
            max(rates) - min(rates) <= MAX_SPREAD,
        ),
    ]


def _s(t: float | None) -> str:
    return "never" if t is None else f"mean {t:.1f} s"


def figure(data: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    from engine.figures import draw_scene

    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    for ax, result in zip(axes.flat, data["results"]):
        draw_scene(ax, scene_for(result["target_deg"]))
        for run in result["runs"]:
            path_xy = np.array(run["path"])
            good = run["reached"] and run["collisions"] == 0
            ax.plot(path_xy[:, 0], path_xy[:, 1], lw=0.7, alpha=0.6, color="tab:green" if good else "tab:red")
        ax.set_title(f"target at {result['target_deg']:g}°: success {result['success_rate']:.0%} of {result['trials']}", fontsize=10)
    fig.suptitle("Validation: hidden target, no delay (green: reached without a bump, red: not)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
