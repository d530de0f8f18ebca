"""The paper's prediction for grasping: "distant grasping will be performed properly by autistic
people in general, except if it requires a combination of proximal and distant sensory
information, as in the case of proximal obstacles." The arm reaches for a distal cup on an empty
table and past a proximal block, with no delay, a visual delay and a proprioceptive delay.

Findings (fixed before any run):

* with no obstacle every condition grasps (a Wilson 95 % lower bound above 0.5 in each);
* past a proximal block a proprioceptive delay collides more than no delay (Newcombe interval of
  the rate difference above 0; label-swap and no-delay must fail);
* past a proximal block a visual delay grasps later than no delay (paired bootstrap of the time
  to grasp, a reach that never grasps counted as the whole trial; no-delay must fail).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.arm.table import LAYOUTS
from engine.experiments.arm_trial import BASE, reach_trial
from engine.experiments.findings import ASYMMETRY, DELAY, Finding, Statistic, above, verdict
from engine.experiments.trials import CONDITIONS, MODEL, Variant, results_of, run_trials, trial_seeds
from engine.stats import paired_difference, rate_difference, wilson

NAME = "reach-delays"
DEFAULT_TRIALS = 20
DELAY_S = 1.0  # within the timing range, the e-puck's Fig. 8 delays' order
NOTES = (
    "The reach field's goal is the cup as seen; proprioception (the felt joints and the proximity rays) steers the palm "
    "round what the rays sense, in a second field over the palm's direction of travel. Delays are 1 s."
)
Q_PREDICTION = (
    "Specifically, the simulation predicts that distant grasping will be performed properly by autistic people in "
    "general, except if it requires a combination of proximal and distant sensory information, as in the case of "
    "proximal obstacles."
)
# what sets the two delays against each other (the e-puck's Fig. 8, carried to grasping)
Q_OBSTACLE = (
    Q_PREDICTION + " … When the visual cue is delayed, i.e. the robot relies more on the proprioceptive information, "
    "the proximal obstacle is avoided, but the handling (reaching to the distant object is interrupted. … When the "
    "proprioceptive information is delayed it results clumsiness of the robot, which collides with the proximal object."
)


def run(trials: int = DEFAULT_TRIALS, seed: int = 0, progress: bool = False, variant: Variant = MODEL) -> dict:
    seeds = trial_seeds(seed, trials)  # the same seeds in every condition: paired
    jobs = [(variant, layout, condition, DELAY_S, s, i == 0) for layout in LAYOUTS for condition in CONDITIONS for i, s in enumerate(seeds)]
    results = run_trials(reach_trial, jobs, progress=progress, label=NAME)
    layouts = {}
    for layout in LAYOUTS:
        conditions = {}
        for condition in CONDITIONS:
            runs = results_of(jobs, results, variant, layout, condition)
            times = [r["time_s"] for r in runs]
            conditions[condition] = {
                "grasp_rate": round(sum(r["grasped"] for r in runs) / trials, 4),
                "collision_rate": round(sum(r["collided"] for r in runs) / trials, 4),
                "mean_time_s": None if not any(t is not None for t in times) else round(float(np.mean([t for t in times if t is not None])), 3),
                "per_trial": {
                    "grasped": [r["grasped"] for r in runs],
                    "collided": [r["collided"] for r in runs],
                    "time_s": times,
                },
                "example": {key: runs[0][key] for key in ("hand", "goals", "bump_at")},
            }
        layouts[layout] = {"layout": LAYOUTS[layout].to_json(), "conditions": conditions}
    return {"trials": trials, "seed": seed, "variant": variant.name, "delay_s": DELAY_S, "duration_s": BASE.body.duration_s, "layouts": layouts}


def _censored(condition: dict, duration: float) -> list[float]:
    return [duration if t is None else t for t in condition["per_trial"]["time_s"]]


def findings(data: dict) -> list[Finding]:
    n = data["trials"]
    distal = data["layouts"]["distal"]["conditions"]
    obstacle = data["layouts"]["distal_past_proximal_obstacle"]["conditions"]
    out = []
    grasps = {c: sum(distal[c]["per_trial"]["grasped"]) for c in CONDITIONS}
    lows = {c: wilson(grasps[c], n)[0] for c in CONDITIONS}
    worst = min(CONDITIONS, key=lambda c: lows[c])
    # the condition with the lowest lower bound (the same n in each: the lowest rate), its rate and
    # Wilson interval: the check is on the interval's low end, as for every "interval above" test
    stat = Statistic(f"lowest grasp rate of the conditions ({worst}; Wilson)", grasps[worst] / n, lows[worst], wilson(grasps[worst], n)[1], n=n)
    out.append(
        Finding(f"{NAME}.distal-grasped", NAME, "with no obstacle the distal cup is grasped under every condition", Q_PREDICTION,
                "in every condition the Wilson 95 % lower bound of the grasp rate above 0.5",
                "; ".join(f"{c}: {grasps[c]}/{n}" for c in CONDITIONS), verdict(all(low > 0.5 for low in lows.values())), stat)
    )
    k = {c: sum(obstacle[c]["per_trial"]["collided"]) for c in CONDITIONS}
    stat = Statistic("collision rate past the block, proprioceptive delay - none", *rate_difference(k["proprio"], n, k["none"], n), n=n)
    out.append(
        Finding(f"{NAME}.obstacle-proprio-collides", NAME, "past a proximal block a proprioceptive delay collides more often than no delay", Q_OBSTACLE,
                "Newcombe 95 % interval of the collision-rate difference (proprio - none) above 0",
                "; ".join(f"{c}: {k[c]}/{n} collided" for c in CONDITIONS) + f"; {stat.text()}", verdict(above(stat)), stat, kinds=(DELAY, ASYMMETRY))
    )
    duration = data["duration_s"]
    stat = Statistic("time to grasp past the block, visual delay - none (s, paired, never = the whole trial)",
                     *paired_difference(_censored(obstacle["visual"], duration), _censored(obstacle["none"], duration)), n=n)
    grasped = {c: sum(obstacle[c]["per_trial"]["grasped"]) for c in CONDITIONS}
    out.append(
        Finding(f"{NAME}.obstacle-visual-late", NAME, "past a proximal block a visual delay grasps later than no delay", Q_OBSTACLE,
                "95 % bootstrap interval of the paired difference in time to grasp (visual - none) above 0, and the visual delay grasps at least once",
                "; ".join(f"{c}: {grasped[c]}/{n} grasped, mean {obstacle[c]['mean_time_s']} s" for c in CONDITIONS) + f"; {stat.text()}",
                verdict(above(stat) and grasped["visual"] > 0), stat, kinds=(DELAY, ASYMMETRY))
    )
    return out


def figure(data: dict, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    colours = {"none": "k", "visual": "tab:blue", "proprio": "tab:orange"}
    fig, axes = plt.subplots(1, 2, figsize=(13, 6), layout="constrained", sharex=True, sharey=True)
    for ax, (name, layout) in zip(axes, data["layouts"].items()):
        spec = layout["layout"]
        cup = spec["cup"]
        ax.add_patch(Circle((cup["x"], cup["y"]), cup["size"] / 2, color="tab:green", alpha=0.4, label="cup"))
        for block in spec["blocks"]:
            s = block["size"]
            ax.add_patch(Rectangle((block["x"] - s / 2, block["y"] - s / 2), s, s, color="0.4", alpha=0.7, label="block"))
        for condition, c in layout["conditions"].items():
            hand = np.asarray(c["example"]["hand"])
            label = f"{condition}: grasped {c['grasp_rate']:.0%}, collided {c['collision_rate']:.0%}"
            ax.plot(hand[:, 0], hand[:, 1], color=colours[condition], lw=1.5, label=label)
            for t in c["example"]["bump_at"]:
                i = min(len(hand) - 1, int(round(t / 0.02)) - 1)
                ax.plot(*hand[i], "x", color="red", ms=10, mew=2)
        ax.plot(0, 0, "ko", ms=8, label="shoulder")
        ax.set_aspect("equal")
        ax.set_xlim(-0.35, 0.35)
        ax.set_ylim(-0.05, 0.7)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m, forward)")
        ax.set_title(f"{name.replace('_', ' ')}: the palm's path (first trial; red x = bump)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Reaching with delays of {data['delay_s']:g} s, {data['trials']} trials per condition (variant {data['variant']})")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
