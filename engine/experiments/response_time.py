"""Fig. 1: the response time when each cue is delayed, for a distant target.

Finding: the response time grows with the delay of either cue, and a visual delay raises it more
than the same proprioceptive delay (far away, vision is the cue the decision waits for).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.experiments.cue_response import response_times
from engine.experiments.findings import Finding
from engine.simulation import SimConfig

NAME = "response-time"
NOTES = (
    "With the proprioceptive cue delayed, the response time rises only until vision alone has formed the "
    "output (0.10 s, against 0.06 s with both cues); beyond that the delay no longer matters and the curve is "
    "flat. 'Grows' holds in the weak sense checked (never falls, ends higher). Far away the proprioceptive cue "
    "is too weak to form an output alone, so with vision delayed the response waits for vision: the added time "
    "equals the delay."
)
DELAYS_S = [round(0.1 * i, 1) for i in range(13)]  # 0 ... 1.2 s
DISTANCE_M = 1.0
DIRECTION_DEG = 60.0


def run(trials: int = 1, seed: int = 0, progress: bool = False) -> dict:
    """Deterministic (the field has no noise), so trials and seed change nothing."""
    config = SimConfig()
    pairs = [(d, 0.0) for d in DELAYS_S] + [(0.0, d) for d in DELAYS_S]
    times, _ = response_times(config, DISTANCE_M, DIRECTION_DEG, pairs)
    n = len(DELAYS_S)
    return {
        "delays_s": DELAYS_S,
        "visual": times[:n],
        "proprio": times[n:],
        "target": {"distance_m": DISTANCE_M, "bearing_deg": DIRECTION_DEG},
        "cue_amplitudes": dict(zip(("visual", "proprio"), config.cues.amplitudes(DISTANCE_M))),
    }


def _added(times: list[float | None]) -> list[float]:
    """Delay-caused increase over no delay; a missing output counts as infinitely late."""
    base = times[0]
    return [np.inf if t is None else t - base for t in times]


def findings(data: dict) -> list[Finding]:
    delays, visual, proprio = data["delays_s"], data["visual"], data["proprio"]
    rises = []
    for name, times in (("visual", visual), ("proprio", proprio)):
        values = [np.inf if t is None else t for t in times]
        non_decreasing = all(b >= a for a, b in zip(values, values[1:]))
        rises.append(
            Finding(
                NAME,
                f"response time grows with the {name} cue's delay",
                "never falls as the delay grows, and is longer at 1.2 s than at 0 s",
                f"{name}: " + ", ".join(f"{d:g}s→{_fmt(t)}" for d, t in zip(delays, times)),
                non_decreasing and values[-1] > values[0],
            )
        )
    added_visual, added_proprio = _added(visual), _added(proprio)
    checked = [i for i, d in enumerate(delays) if d >= 0.3 - 1e-9]
    more = all(added_visual[i] > added_proprio[i] for i in checked)
    measured = ", ".join(f"{delays[i]:g}s: +{added_visual[i]:.2f} vs +{added_proprio[i]:.2f}" for i in checked)
    return rises + [
        Finding(
            NAME,
            "a visual delay raises the response time more than the same proprioceptive delay",
            "added time (visual) > added time (proprio) at every delay >= 0.3 s",
            measured,
            more,
        )
    ]


def _fmt(t: float | None) -> str:
    return "none" if t is None else f"{t:.2f}"


def figure(data: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    nan = [np.nan if t is None else t for t in data["visual"]], [np.nan if t is None else t for t in data["proprio"]]
    ax.plot(data["delays_s"], nan[0], "o-", label="visual cue delayed", color="tab:blue")
    ax.plot(data["delays_s"], nan[1], "s-", label="proprioceptive cue delayed", color="tab:orange")
    ax.set_xlabel("cue delay (s)")
    ax.set_ylabel("time to generate the output (s)")
    ax.set_title(f"Response time, distant target ({data['target']['distance_m']:g} m)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
