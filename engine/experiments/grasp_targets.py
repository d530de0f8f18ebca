"""Figs. 3-4: three objects at different distances and bearings; the response time without delay
and with each cue delayed by 0.5, 0.7, 1.0 and 1.2 s.

Finding: for the proximal object a proprioceptive delay lengthens the response more than a
visual one; for the distal object the reverse (as Fig. 1 shows for a distant target). Within
reach the proprioceptive cue carries the decision, far away the visual one.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from engine.experiments.cue_response import response_times
from engine.experiments.findings import Finding
from engine.simulation import SimConfig

NAME = "grasp-targets"
NOTES = (
    "The objects' distances set the cue weights (CueModel.amplitudes): within reach the proprioceptive cue "
    "alone forms the output, vision alone cannot; far away the reverse. So the delay of the dominant cue adds "
    "itself to the response time and the other cue's delay adds next to nothing: the curves are a step, not a "
    "slope. The robot stands turned to the object (it is 'in front at the moment of grasping'), so both cues "
    "point the same way; the field runs without the physics world, which plays no part before the first output."
)
DELAYS_S = [0.5, 0.7, 1.0, 1.2]
# (name, distance m, bearing deg): the robot at the origin, 0 degrees = +x; proximal first
TARGETS = [("proximal", 0.08, 20.0), ("middle", 0.30, 50.0), ("distal", 0.90, 80.0)]


def run(trials: int = 1, seed: int = 0, progress: bool = False) -> dict:
    """Deterministic (the field has no noise), so trials and seed change nothing."""
    config = SimConfig()
    pairs = [(0.0, 0.0)] + [(d, 0.0) for d in DELAYS_S] + [(0.0, d) for d in DELAYS_S]
    n = len(DELAYS_S)
    targets = []
    for name, distance, bearing in TARGETS:
        times, _ = response_times(config, distance, bearing, pairs)
        visual_amplitude, proprio_amplitude = config.cues.amplitudes(distance)
        targets.append(
            {
                "name": name,
                "distance_m": distance,
                "bearing_deg": bearing,
                "x_m": round(distance * math.cos(math.radians(bearing)), 4),
                "y_m": round(distance * math.sin(math.radians(bearing)), 4),
                "cue_amplitudes": {"visual": visual_amplitude, "proprio": proprio_amplitude},
                "no_delay": times[0],
                "visual": times[1 : 1 + n],
                "proprio": times[1 + n :],
            }
        )
    return {"delays_s": DELAYS_S, "targets": targets}


def _late(t: float | None) -> float:
    return np.inf if t is None else t


def findings(data: dict) -> list[Finding]:
    proximal, distal = data["targets"][0], data["targets"][-1]
    out = []
    for target, longer, shorter, claim in (
        (proximal, "proprio", "visual", "for the proximal object a proprioceptive delay gives the longer response"),
        (distal, "visual", "proprio", "for the distal object a visual delay gives the longer response"),
    ):
        pairs = list(zip(target[longer], target[shorter]))
        out.append(
            Finding(
                NAME,
                claim,
                f"response time with the {longer} delay > with the same {shorter} delay, at each of {data['delays_s']} s",
                f"{target['name']} ({target['distance_m']:g} m): "
                + ", ".join(f"{d:g}s: {_s(a)} vs {_s(b)}" for d, (a, b) in zip(data["delays_s"], pairs)),
                all(_late(a) > _late(b) for a, b in pairs),
            )
        )
    return out


def _s(t: float | None) -> str:
    return "none" if t is None else f"{t:.2f}"


def figure(data: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, (scene, bars) = plt.subplots(1, 2, figsize=(11, 4.5), gridspec_kw={"width_ratios": [1, 2]})
    for target in data["targets"]:
        scene.plot(target["x_m"], target["y_m"], "o", ms=10)
        scene.annotate(f"{target['name']}\n{target['distance_m']:g} m", (target["x_m"], target["y_m"]), textcoords="offset points", xytext=(6, 4), fontsize=8)
    scene.plot(0, 0, marker=(3, 0, -90), ms=14, color="k")
    scene.set_aspect("equal")
    scene.set_xlim(-0.1, 1.0)
    scene.set_ylim(-0.1, 1.0)
    scene.set_title("objects; robot at the origin facing +x")
    scene.grid(alpha=0.3)

    labels = ["no delay"] + [f"{d:g}" for d in data["delays_s"]]
    width = 0.13
    x = np.arange(len(data["delays_s"]) + 1)
    for k, target in enumerate(data["targets"]):
        for j, (cue, hatch) in enumerate((("visual", ""), ("proprio", "//"))):
            values = [target["no_delay"]] + target[cue]
            values = [np.nan if v is None else v for v in values]
            bars.bar(x + (2 * k + j - 2.5) * width, values, width, label=f"{target['name']}, {cue} delayed", hatch=hatch, color=f"C{k}", alpha=0.6 + 0.4 * j, edgecolor="k", lw=0.4)
    bars.set_xticks(x, labels)
    bars.set_xlabel("delay of the named cue (s)")
    bars.set_ylabel("time to generate the output (s)")
    bars.set_title("Response time of the output potential")
    bars.legend(fontsize=7, ncol=3)
    bars.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
