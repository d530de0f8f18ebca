"""Fig. 8: one obstacle between the start and the target (upper right); no delay, a
proprioceptive delay, a visual delay; many noisy trials each.

Findings: without delay the robot avoids the obstacle and reaches the target; with a
proprioceptive delay it collides with the obstacle (it learns of it too late); with a visual
delay it sets off in an arbitrary direction until vision arrives (a larger initial heading
error, a longer time to the target) but still avoids the obstacle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.experiments.arena_trial import INITIAL_PERIOD_S, arena_trial, summarise
from engine.experiments.findings import Finding
from engine.experiments.trials import CONDITIONS, delayed, results_of, run_trials, trial_seeds
from engine.scene import Box, Scene, Start, Target
from engine.simulation import SimConfig

NAME = "obstacle"
DELAY_S = 1.0
TIME_LIMIT_S = 40.0
DEFAULT_TRIALS = 30
# the straight path from the start to the target would clip the block's corner by 2.4 cm
SCENE = Scene(
    bounds=(-0.3, -0.3, 0.9, 0.9),
    start=Start(0.0, 0.0, 45.0),
    targets=(Target(0.6, 0.6),),
    boxes=(Box(0.37, 0.29, 0.06, 0.06),),
)


def _trial(condition: str, seed: int) -> dict:
    return arena_trial(delayed(SimConfig(duration_s=TIME_LIMIT_S), condition, DELAY_S), SCENE, seed)


def run(trials: int = DEFAULT_TRIALS, seed: int = 0, progress: bool = False) -> dict:
    seeds = trial_seeds(seed, trials)
    jobs = [(c, trial_seed) for c in CONDITIONS for trial_seed in seeds]
    outcomes = run_trials(_trial, jobs, progress=progress, label=NAME)
    conditions = {}
    for c in CONDITIONS:
        runs = results_of(jobs, outcomes, c)
        conditions[c] = {**summarise(runs), "runs": runs}
    return {
        "trials": trials,
        "seed": seed,
        "delay_s": DELAY_S,
        "time_limit_s": TIME_LIMIT_S,
        "initial_period_s": INITIAL_PERIOD_S,
        "conditions": conditions,
    }


def findings(data: dict) -> list[Finding]:
    c = data["conditions"]
    none, visual, proprio = c["none"], c["visual"], c["proprio"]
    enough = data["trials"] >= 20
    return [
        Finding(
            NAME,
            "without delay the robot avoids the obstacle and reaches the target",
            "no delay: reach rate >= 0.9 and collision rate <= 0.1",
            f"reach {none['reach_rate']:.2f}, collisions {none['collision_rate']:.2f}",
            none["reach_rate"] >= 0.9 and none["collision_rate"] <= 0.1 and enough,
        ),
        Finding(
            NAME,
            f"with a proprioceptive delay ({data['delay_s']:g} s) the robot collides with the obstacle",
            "proprioceptive delay: collision rate >= 0.7",
            f"collisions {proprio['collision_rate']:.2f} (reach {proprio['reach_rate']:.2f})",
            proprio["collision_rate"] >= 0.7 and enough,
        ),
        Finding(
            NAME,
            f"with a visual delay ({data['delay_s']:g} s) the robot still avoids the obstacle",
            "visual delay: collision rate <= 0.1",
            f"collisions {visual['collision_rate']:.2f} (reach {visual['reach_rate']:.2f})",
            visual["collision_rate"] <= 0.1 and enough,
        ),
        Finding(
            NAME,
            "with a visual delay the robot sets off in an arbitrary direction until vision arrives",
            f"visual delay: larger mean heading error over the first {data['initial_period_s']:g} s and larger mean time to the target than no delay",
            f"heading error {visual['initial_heading_error_deg']:.1f}° vs {none['initial_heading_error_deg']:.1f}°; time {_s(visual['mean_time_s'])} vs {_s(none['mean_time_s'])}",
            visual["initial_heading_error_deg"] > none["initial_heading_error_deg"]
            and visual["mean_time_s"] is not None
            and none["mean_time_s"] is not None
            and visual["mean_time_s"] > none["mean_time_s"],
        ),
    ]


def _s(t: float | None) -> str:
    return "never" if t is None else f"{t:.1f} s"


def figure(data: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    from engine.figures import draw_scene

    titles = {"none": "no delay", "visual": f"visual delay {data['delay_s']:g} s", "proprio": f"proprioceptive delay {data['delay_s']:g} s"}
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    for ax, c in zip(axes, CONDITIONS):
        result = data["conditions"][c]
        draw_scene(ax, SCENE)
        for run in result["runs"]:
            path_xy = np.array(run["path"])
            ax.plot(path_xy[:, 0], path_xy[:, 1], lw=0.8, alpha=0.6, color="tab:red" if run["collisions"] else "tab:green")
        ax.set_title(f"{titles[c]}\nreached {result['reach_rate']:.0%}, collided {result['collision_rate']:.0%}", fontsize=10)
    fig.suptitle("One obstacle between start and target (red: the run touched the obstacle)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
