"""The unit of work a Dask worker runs: some trials of one cell, as plain rows.

A task carries everything it needs (the scene, the configuration with the cell's values, the
seeds), so a worker needs nothing but the engine; its rows are the same whoever runs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from engine.config_paths import with_value
from engine.scene import Scene
from engine.simulation import SimConfig, Simulation

METRICS = (
    "reached",
    "collisions",
    "time_to_target_s",
    "response_time_s",
    "clean",
    "stuck",
    "sim_time_s",
)


@dataclass(frozen=True)
class Task:
    index: int  # position in the sweep: the name of its part file
    cell: int
    values: tuple[tuple[str, float], ...]  # the cell's grid values, in grid order
    replicates: tuple[int, ...]
    seeds: tuple[int, ...]
    scene: Scene
    config: SimConfig  # the scenario's, before the cell's values

    @property
    def key(self) -> str:
        return f"task-{self.index:06d}"

    def cell_config(self) -> SimConfig:
        return cell_config(self.config, self.values)


def cell_config(config: SimConfig, values: tuple[tuple[str, float], ...]) -> SimConfig:
    """``config`` with a cell's grid values, each through its dataclass's checks."""
    for name, value in values:
        config = with_value(config, name, value)
    return config


def start_trial(config: SimConfig, scene: Scene, seed: int) -> Simulation:
    """A trial ready to run: what every task does per trial, and what the sweep's pre-run check
    builds for each grid value and cell (so the check refuses what a worker would fail on)."""
    sim = Simulation(config, scene, record=False)
    sim.reset(seed=seed)
    return sim


def run_task(task: Task) -> list[dict[str, Any]]:
    """Run the task's trials; one row per trial: the cell's values, its ids, its metrics."""
    config = task.cell_config()
    rows = []
    for replicate, seed in zip(task.replicates, task.seeds):
        sim = start_trial(config, task.scene, seed)
        sim.run()
        reached = sim.reached_at is not None
        rows.append(
            {
                **dict(task.values),
                "cell": task.cell,
                "replicate": replicate,
                "seed": seed,
                "reached": reached,
                "collisions": sim.bumps,
                "time_to_target_s": sim.reached_at,
                "response_time_s": sim.response_time_s,
                "clean": reached and sim.bumps == 0,
                "stuck": not reached and sim.bumps == 0,
                "sim_time_s": round(sim.time, 6),
            }
        )
    return rows


TRIALS_PER_TASK = 5  # a Fig. 8 trial takes 0.05-0.2 s: a task of about half a second


def trials_per_task(seeds: int, requested: int | None) -> int:
    """A task's share of a cell's trials: enough work (about half a second) to keep Dask's
    per-task overhead (milliseconds) small against it, few enough that the tasks spread evenly
    over the workers to the end."""
    if requested is not None:
        return min(requested, seeds)
    return max(1, min(seeds, TRIALS_PER_TASK))
