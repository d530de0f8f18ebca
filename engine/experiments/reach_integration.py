"""van Beers et al. (1999) at bindbot's table: the hand localised by vision only, by
proprioception only and by both, each localisation the reach field settling on one noisy sample
per sense; then with prisms shifting vision 2 cm to the left and to the right.

Findings (the hypotheses, fixed here before any run):

* both senses together are at most as variable as the better one, in azimuth and in depth;
* vision's ellipse is long in depth, proprioception's long in azimuth (label-swap: each sense gets
  the other's precision, so both must fail);
* under each prism the "both" mean lies off the line through the vision and proprioception means,
  on the side van Beers' model predicts (vision weighs more in azimuth): label-swap must fail.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from engine.arm.localise import localise, offset_from_line, predicted_side, spread
from engine.arm.senses import REFERENCE_POINT, JointNoise
from engine.experiments.arm_trial import arm_config
from engine.experiments.findings import ASYMMETRY, Finding, Statistic, above, below, verdict
from engine.experiments.trials import MODEL, Variant, run_trials, trial_seeds
from engine.stats import bootstrap

NAME = "reach-integration"
DEFAULT_TRIALS = 200  # localisations per condition
MIN_TRIALS = 2  # a standard deviation needs two localisations per condition
# Fewer localisations than this give no interval (so no "reproduced"): resampled, two points
# are one value or none, and a few give a percentile interval of an SD that means nothing
MIN_INTERVAL_N = 10
TARGET = REFERENCE_POINT  # (m) in front of the body's midline, 0.36 m from the shoulder
PRISM_SHIFT_M = 0.02  # within the two inputs' overlap, where van Beers' model weighs (a choice)
SENSES = {"vision": ("vision",), "proprio": ("proprio",), "both": ("vision", "proprio")}
NOTES = (
    "Proprioception's precision is van Beers et al.'s (1998) joint-angle figure carried through the arm's geometry; "
    "vision's magnitudes could not be retrieved, so its ellipse is proprioception's at the target turned by 90 degrees "
    "(docs/model.md, section 13). The ellipse findings therefore test that the field keeps each sense's orientation, "
    "and the integration findings test how the field combines them. The prism shift (2 cm) is bindbot's choice."
)

Q_INTEGRATION = (
    "Experimental data from [30] shows that the precision of movement is affected differently in terms of depth and "
    "azimuth motion by the visual and proprioceptive cues."
)
Q_OFF_LINE = (
    "van Beers et al. 1999 (the paper's [30]): the mean of the positions indicated with both vision and proprioception "
    "generally lies off the straight line through the means of the other two conditions, on the side predicted by "
    "direction-dependent weights."
)


def run(trials: int = DEFAULT_TRIALS, seed: int = 0, progress: bool = False, variant: Variant = MODEL) -> dict:
    if trials < MIN_TRIALS:
        raise ValueError(f"trials: {NAME} needs at least {MIN_TRIALS} localisations per condition (a standard deviation), got {trials}")
    config = arm_config(variant)
    # nine independent runs of localisations (three conditions, then each under two prisms), one
    # seed each, spread over the cores; the same numbers whatever the number of workers
    plan = [(name, 0.0) for name in SENSES] + [(name, shift) for shift in (-PRISM_SHIFT_M, PRISM_SHIFT_M) for name in SENSES]
    jobs = [(config, name, trials, s, shift) for (name, shift), s in zip(plan, trial_seeds(seed, len(plan)))]
    points = dict(zip(plan, run_trials(_localise, jobs, progress=progress, label=NAME)))
    conditions = {name: {**spread(points[(name, 0.0)], TARGET), "per_trial": _columns(points[(name, 0.0)])} for name in SENSES}
    prism = {}
    for side, shift in (("left", -PRISM_SHIFT_M), ("right", PRISM_SHIFT_M)):
        runs = {name: points[(name, shift)] for name in SENSES}
        means = {name: np.nanmean(p, axis=0) for name, p in runs.items()}
        prism[side] = {
            "shift_m": shift,
            "means_xy_cm": {name: [round(float(v) * 100, 3) for v in mean] for name, mean in means.items()},
            "offset_from_line_cm": round(offset_from_line(means["vision"], means["proprio"], means["both"]) * 100, 4),
            "predicted_side": predicted_side(TARGET, shift),
            "per_trial": {f"{name}_{axis}": column for name, p in runs.items() for axis, column in _columns(p).items()},
        }
    geometry = config.senses.geometry
    return {
        "trials": trials,
        "seed": seed,
        "variant": variant.name,
        "target_xy_cm": [TARGET[0] * 100, TARGET[1] * 100],
        "senses": {
            "vision": _describe(config.senses.vision, geometry),
            "proprio": _describe(config.senses.proprio, geometry),
            "tuning": config.tuning,
        },
        "conditions": conditions,
        "prism": prism,
    }


def _localise(config, name: str, trials: int, seed: int, shift: float) -> np.ndarray:
    return localise(config, TARGET, SENSES[name], trials, np.random.default_rng(seed), shift)


def _columns(points: np.ndarray) -> dict[str, list[float]]:
    return {"x_cm": [round(float(v) * 100, 4) for v in points[:, 0]], "y_cm": [round(float(v) * 100, 4) for v in points[:, 1]]}


def _describe(model, geometry) -> dict:
    sd_a, sd_d = model.sd_polar(*TARGET, geometry)
    out = {"model": model.name, "sd_azimuth_cm_at_target": round(sd_a * 100, 4), "sd_depth_cm_at_target": round(sd_d * 100, 4)}
    if isinstance(model, JointNoise):
        out["joint_sd_deg"] = model.sd_deg
    return out


def _local(x_cm: np.ndarray, y_cm: np.ndarray) -> np.ndarray:
    """Deviations from the mean along (azimuth, depth) at the target."""
    a = math.atan2(TARGET[1], TARGET[0])
    dx, dy = x_cm - np.nanmean(x_cm), y_cm - np.nanmean(y_cm)
    return np.stack([-math.sin(a) * dx + math.cos(a) * dy, math.cos(a) * dx + math.sin(a) * dy])


def _sd(axis: int):
    return lambda x, y: float(np.nanstd(_local(x, y)[axis], ddof=1))


def _log_ratio(a: float, b: float) -> float:
    return math.log(a / b) if a > 0 and b > 0 else math.nan


def _interval(estimate: tuple[float, float, float], n: int) -> tuple[float, float, float]:
    """A bootstrap's (value, low, high), with no interval (NaN ends) below MIN_INTERVAL_N."""
    value, low, high = estimate
    return (value, low, high) if n >= MIN_INTERVAL_N else (value, math.nan, math.nan)


def findings(data: dict) -> list[Finding]:
    c = {name: (np.asarray(v["per_trial"]["x_cm"]), np.asarray(v["per_trial"]["y_cm"])) for name, v in data["conditions"].items()}
    n = len(c["both"][0])
    out = []
    for axis, word in ((0, "azimuth"), (1, "depth")):
        better = min(("vision", "proprio"), key=lambda s: _sd(axis)(*c[s]))
        stat = Statistic(
            f"SD in {word}, both - {better} (the better sense) (cm)",
            *_interval(bootstrap(lambda bx, by, sx, sy: _sd(axis)(bx, by) - _sd(axis)(sx, sy), [*c["both"], *c[better]], seed=axis), n),
            n=n,
        )
        out.append(
            Finding(f"{NAME}.both-{word}", NAME, f"with both senses the hand is localised at most as variably in {word} as by the better sense alone",
                    Q_INTEGRATION, "95 % bootstrap interval of the SD difference (both - better sense) below 0",
                    f"SD in {word}: vision {_sd(axis)(*c['vision']):.3f}, proprio {_sd(axis)(*c['proprio']):.3f}, both {_sd(axis)(*c['both']):.3f} cm; {stat.text()}",
                    verdict(below(stat, 0.0)), stat)
        )
    for sense, long_axis, word in (("vision", 1, "depth"), ("proprio", 0, "azimuth")):
        other = 1 - long_axis
        stat = Statistic(
            f"log(SD {word} / SD across) for {sense}",
            *_interval(bootstrap(lambda x, y: _log_ratio(_sd(long_axis)(x, y), _sd(other)(x, y)), list(c[sense]), seed=10 + long_axis), n),
            n=n,
        )
        out.append(
            Finding(f"{NAME}.{sense}-long-in-{word}", NAME, f"{sense}'s localisations scatter more in {word} than across it",
                    Q_INTEGRATION, "95 % bootstrap interval of the log SD ratio above 0",
                    f"{sense}: SD azimuth {_sd(0)(*c[sense]):.3f}, depth {_sd(1)(*c[sense]):.3f} cm; {stat.text()}",
                    verdict(above(stat)), stat, kinds=(ASYMMETRY,))
        )
    for side, p in data["prism"].items():
        cols = p["per_trial"]
        arrays = [np.asarray(cols[f"{name}_{axis}"]) for name in ("vision", "proprio", "both") for axis in ("x_cm", "y_cm")]
        sign = p["predicted_side"]

        def signed(vx, vy, px, py, bx, by, sign=sign):
            v, q, b = (np.array([np.nanmean(vx), np.nanmean(vy)]), np.array([np.nanmean(px), np.nanmean(py)]), np.array([np.nanmean(bx), np.nanmean(by)]))
            return sign * offset_from_line(v, q, b)

        stat = Statistic(f"offset of the both-mean from the vision-proprio line, towards the predicted side (cm), prism {side}", *_interval(bootstrap(signed, arrays, seed=20), len(arrays[0])), n=len(arrays[0]))
        out.append(
            Finding(f"{NAME}.prism-{side}-off-line", NAME, f"with the prism shifting vision to the {side}, the both-mean lies off the line, on the predicted side",
                    Q_OFF_LINE, "95 % bootstrap interval of the signed offset above 0",
                    f"offset {p['offset_from_line_cm']:+.3f} cm, predicted side {'left' if sign > 0 else 'right'} of proprio→vision; {stat.text()}",
                    verdict(above(stat)), stat, kinds=(ASYMMETRY,))
        )
    return out


def figure(data: dict, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    colours = {"vision": "tab:blue", "proprio": "tab:orange", "both": "tab:green"}
    fig, axes = plt.subplots(1, 3, figsize=(15, 5), layout="constrained")
    tx, ty = data["target_xy_cm"]
    panels = [("veridical", data["conditions"])] + [(f"prism {side}", p) for side, p in data["prism"].items()]
    for ax, (title, source) in zip(axes, panels):
        for name in ("vision", "proprio", "both"):
            if title == "veridical":
                x, y = np.asarray(source[name]["per_trial"]["x_cm"]), np.asarray(source[name]["per_trial"]["y_cm"])
            else:
                x, y = np.asarray(source["per_trial"][f"{name}_x_cm"]), np.asarray(source["per_trial"][f"{name}_y_cm"])
            ax.scatter(x, y, s=4, alpha=0.25, color=colours[name])
            cov = np.cov(np.stack([x, y])[:, ~np.isnan(x)])
            values, vectors = np.linalg.eigh(cov)
            values = np.clip(values, 0.0, None)  # two points make a flat ellipse
            angle = math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))
            ax.add_patch(Ellipse((np.nanmean(x), np.nanmean(y)), 2 * 2 * math.sqrt(values[1]), 2 * 2 * math.sqrt(values[0]), angle=angle, fill=False, color=colours[name], lw=2, label=f"{name} (2 SD)"))
        if title != "veridical":
            m = source["means_xy_cm"]
            ax.plot([m["proprio"][0], m["vision"][0]], [m["proprio"][1], m["vision"][1]], color="0.3", ls="--", lw=1, label="line proprio–vision")
            ax.plot(*m["both"], "k*", ms=9, label=f"both mean ({source['offset_from_line_cm']:+.2f} cm off the line)")
        ax.plot(tx, ty, "k+", ms=12, label="hand")
        ax.set_aspect("equal")
        ax.set_xlim(tx - 4.5, tx + 4.5)
        ax.set_ylim(ty - 4.5, ty + 4.5)
        ax.set_xlabel("x (cm, right of the shoulder)")
        ax.set_ylabel("y (cm, forward)")
        ax.set_title(f"Hand localisation, {title}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"The reach field localising the hand: {data['trials']} localisations per condition (variant {data['variant']})")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
