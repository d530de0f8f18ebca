"""Parameter sweeps on Dask: a grid over the model's parameters x seeds, on a paper layout, a game
level or a scene of its own; a tidy table, cell summaries with intervals, phase-diagram figures.
See docs/sweeps.md."""

from engine.sweep.runner import PreparedSweep, SweepResult, prepare_sweep, run_sweep
from engine.sweep.spec import SweepError, SweepSpec, parse_sweep

__all__ = ["PreparedSweep", "SweepError", "SweepResult", "SweepSpec", "parse_sweep", "prepare_sweep", "run_sweep"]
