"""A sweep file: where the robot runs (a scenario), over which parameter values (a grid), how
many seeds per cell.

    {"scenario": {"experiment": "obstacle"},
     "grid": {"visual_delay_s": [0.0, 0.6, 1.2], "proprio_delay_s": {"from": 0.0, "to": 1.2, "steps": 7}},
     "seeds": 20, "seed": 1}

* ``scenario``: ``{"experiment": "obstacle"}`` or ``{"experiment": "validation", "target_deg": D}``
  (a closed-loop paper layout), ``{"level": NAME}`` (a built-in game level, the robot sent off at
  once), or ``{"scene": {"start": [x, y, heading_deg], "target": [x, y], "obstacles": [[x, y, w, h], ...]}}``
  (as ``bindbot run`` takes them; the heading within engine/params.py's ``START_HEADING``).
* ``grid``: parameter name -> a list of values or ``{"from", "to", "steps"}``. A name is any
  numeric parameter of the model by its dotted name (``visual_delay_s``, ``cues.visual.amplitude``,
  ``field.tau_s``; engine/config_paths.py), each declared with its range in engine/params.py
  (``DECLARED``). The cells are every combination, the first parameter varying slowest.
* every grid value is checked twice before anything runs: ``parse_sweep`` against its declared
  range (a list's every value, a range's ``from`` and ``to``), ``check_values`` by building the
  trial the run builds (engine/sweep/tasks.py ``start_trial``) for each value and, with more than
  one parameter, for each cell (a combination can be refused where each value is not: ``dt`` and
  ``field.tau_s``). Each value once: a list's value given twice, or a range whose steps give
  the same value twice, is refused.
* ``seeds``: trials per cell; ``seed``: the base seed every trial's seed derives from.
* optional: ``duration_s`` (each trial's time limit; the scenario's own otherwise),
  ``trials_per_task`` (how many of a cell's trials one Dask task runs).

A bad file is a :class:`SweepError` whose message is one line naming the field, by its exact
path from the file's name (``fig8.json.grid.cues.nonsense``, ``fig8.json.scenario.scene.obstacles[0]``):
``parse_sweep(data, root)`` keeps the root (``spec.source``) for the errors found later too.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, PrivateAttr, Tag, ValidationError, field_validator, model_validator

from engine.input_errors import describe_errors, shown
from engine.params import START_HEADING, TIMING, Param, declared
from engine.simulation import SimConfig

# what a grid may name: every numeric parameter, its range declared in engine/params.py and its
# default the configuration's own
DECLARED = declared(SimConfig())
MAX_CELLS = 10_000
MAX_TRIALS = 1_000_000
EXPERIMENTS = ("obstacle", "validation")


class SweepError(ValueError):
    """A sweep that cannot be run; the message is one line naming the offending field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]  # a number: not "0.1", not true


def number_in(low: float, high: float) -> Any:
    """A strict number (as the grid's values) in ``low..high``: true ran as 1 and "5" as 5."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, ge=low, le=high)]


class ExperimentScenario(_Strict):
    experiment: Literal["obstacle", "validation"]
    target_deg: number_in(0.0, 180.0) | None = None

    @model_validator(mode="after")
    def _target_for_validation_only(self) -> ExperimentScenario:
        if self.target_deg is not None and self.experiment != "validation":
            raise ValueError("target_deg: only the validation layout has a target direction")
        return self


class LevelScenario(_Strict):
    level: Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9-]{0,39}$")]


def _positive_size(obstacle: list[float]) -> list[float]:
    # on each obstacle, so the error's path is the obstacle's own: scene.obstacles[2]
    _, _, width, height = obstacle
    if not (0.0 < width <= 2.0 and 0.0 < height <= 2.0):
        raise ValueError(f"width and height must lie in (0, 2] m, got {width} x {height}")
    return obstacle


Obstacle = Annotated[list[Finite], Field(min_length=4, max_length=4), AfterValidator(_positive_size)]


class SceneDescription(_Strict):
    start: Annotated[list[Finite], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]
    target: Annotated[list[Finite], Field(min_length=2, max_length=2)]
    obstacles: Annotated[list[Obstacle], Field(max_length=30)] = []


class SceneScenario(_Strict):
    scene: SceneDescription


SCENARIO_KINDS = ("experiment", "level", "scene")


def _scenario_kind(value: Any) -> str | None:
    """Which scenario a JSON object is, by its key: its errors then come from that model alone."""
    if isinstance(value, dict):
        return next((k for k in SCENARIO_KINDS if k in value), None)
    return next((k for k in SCENARIO_KINDS if hasattr(value, k)), None)


class ValueRange(_Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    start: Finite = Field(alias="from")
    to: Finite
    steps: Annotated[int, Field(ge=2, le=1000, strict=True)]

    def values(self) -> list[float]:
        return [round(float(v), 12) for v in np.linspace(self.start, self.to, self.steps)]


GridValues = Annotated[list[Finite], Field(min_length=1, max_length=1000)] | ValueRange


class SweepSpec(_Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    _source: str = PrivateAttr("sweep")  # what errors found after parsing are rooted at

    schema_ref: str | None = Field(None, alias="$schema", description="optional, for editors: the schema's path")
    comment: str | None = Field(None, alias="$comment", max_length=2000, description="optional: what the sweep is for")
    scenario: Annotated[
        Annotated[ExperimentScenario, Tag("experiment")]
        | Annotated[LevelScenario, Tag("level")]
        | Annotated[SceneScenario, Tag("scene")],
        Discriminator(_scenario_kind),
    ]
    grid: Annotated[dict[str, GridValues], Field(min_length=1, max_length=8)]
    seeds: Annotated[int, Field(ge=1, le=10_000, strict=True)]
    seed: Annotated[int, Field(ge=0, le=2**32 - 1, strict=True)] = 0
    # the same range as the grid's duration_s (one declaration)
    duration_s: number_in(DECLARED["duration_s"].low, DECLARED["duration_s"].high) | None = None
    trials_per_task: Annotated[int, Field(ge=1, le=10_000, strict=True)] | None = None

    @field_validator("scenario", mode="before")
    @classmethod
    def _one_kind(cls, value: Any) -> Any:
        # say which scenario keys exist rather than three union members' complaints
        if not isinstance(value, dict) or len([k for k in SCENARIO_KINDS if k in value]) != 1:
            raise ValueError('give exactly one of "experiment", "level" or "scene"')
        return value

    @field_validator("grid")
    @classmethod
    def _known_parameters(cls, grid: dict[str, Any]) -> dict[str, Any]:
        for name in grid:
            if name not in DECLARED:  # every numeric path of SimConfig (tests/engine/test_sweep.py)
                # "cues.nonsense: ..." is joined to the grid's path by describe(): FILE.grid.cues.nonsense
                what = f"{name}: not" if _DOTTED.match(name) else f"{shown(name)} is not"
                raise ValueError(f"{what} a parameter of the model (e.g. {', '.join(list(TIMING))}, cues.visual.amplitude)")
        return grid

    @model_validator(mode="after")
    def _size(self) -> SweepSpec:
        cells = math.prod(len(values(v)) for v in self.grid.values())
        if cells > MAX_CELLS:
            raise ValueError(f"grid: {cells} cells, at most {MAX_CELLS}")
        if cells * self.seeds > MAX_TRIALS:
            raise ValueError(f"seeds: {cells} cells x {self.seeds} seeds is over {MAX_TRIALS} trials")
        return self

    # ------------------------------------------------------------------ derived
    @property
    def source(self) -> str:
        """The root of this spec's error paths: the file's name (``parse_sweep``'s ``root``)."""
        return self._source

    def at(self, path: str) -> str:
        """An error path in this spec: ``at("grid.dt[0]")`` -> ``fig8.json.grid.dt[0]``."""
        return f"{self._source}.{path}" if self._source else path

    @property
    def parameters(self) -> list[str]:
        return list(self.grid)

    def cells(self) -> list[dict[str, float]]:
        """Every combination of the grid's values, the first parameter varying slowest."""
        names = self.parameters
        return [dict(zip(names, combo)) for combo in itertools.product(*(values(self.grid[n]) for n in names))]

    def digest(self) -> str:
        """A fingerprint of what the sweep computes (to refuse resuming a different one)."""
        what = self.model_dump(mode="json", by_alias=True, exclude={"schema_ref", "comment"})
        return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


def values(grid_values: list[float] | ValueRange) -> list[float]:
    return grid_values.values() if isinstance(grid_values, ValueRange) else [float(v) for v in grid_values]


def trial_seed(base_seed: int, cell: int, replicate: int) -> int:
    """The seed of one trial, from the base seed and the cell: the same whoever runs it."""
    return int(np.random.SeedSequence(base_seed, spawn_key=(cell, replicate)).generate_state(1)[0])


_DOTTED = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*$")


def _without_scenario_tag(error: Any) -> Any:
    """pydantic puts the scenario's kind (its tag) into the location: ('scenario', 'experiment',
    'target_deg'). The file has no such level: scenario.target_deg."""
    loc = tuple(error["loc"])
    if len(loc) >= 2 and loc[0] == "scenario" and loc[1] in SCENARIO_KINDS:
        return {**error, "loc": (loc[0], *loc[2:])}
    return error


def parse_sweep(data: Any, root: str = "sweep") -> SweepSpec:
    """Validate a sweep file's JSON; a bad one raises SweepError with one line, its path rooted at
    ``root`` (the file's name), which the spec keeps for the errors found later."""
    if not isinstance(data, dict):
        raise SweepError(f"{root}: must be a JSON object, got {type(data).__name__} {data!r:.40}")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as error:
        raise SweepError(describe_errors([_without_scenario_tag(e) for e in error.errors(include_url=False)], root)) from None
    spec._source = root
    _check_declared(spec)
    _check_distinct(spec)
    _check_start(spec)
    return spec


def _check_declared(spec: SweepSpec) -> None:
    """Every grid value within its parameter's declared range (engine/params.py): a list's every
    value, a range's ends (its values lie between them); a whole number where the model takes
    only those (``field.size``: the model would run 36 and the table say 36.7)."""
    for name, grid_values in spec.grid.items():
        param = DECLARED[name]
        if isinstance(grid_values, ValueRange):
            for end, value in (("from", grid_values.start), ("to", grid_values.to)):
                _check_value(param, value, spec.at(f"grid.{name}.{end}"))
            if param.integer:  # whole ends, but the steps between them need not be
                for value in grid_values.values():
                    _check_value(param, value, spec.at(f"grid.{name}") + f" (value {value:g})")
        else:
            for i, value in enumerate(grid_values):
                _check_value(param, value, spec.at(f"grid.{name}[{i}]"))


def _check_start(spec: SweepSpec) -> None:
    """A scene's start heading within its declared range (engine/params.py, as ``bindbot run``'s)."""
    if isinstance(spec.scenario, SceneScenario):
        heading = spec.scenario.scene.start[2]
        try:
            START_HEADING.check(heading)
        except ValueError as error:
            raise SweepError(f"{spec.at('scenario.scene.start[2]')}: the heading {str(error).split(': ', 1)[1]}") from None


def _check_distinct(spec: SweepSpec) -> None:
    """Each of a parameter's values once: a value given twice made two cells of the same
    parameters (two rows of cells.csv, duplicates in the figures). A range whose steps round to
    the same value (from 0.5 to 0.5) is refused too."""
    for name, grid_values in spec.grid.items():
        first: dict[float, int] = {}
        for i, value in enumerate(values(grid_values)):
            if value in first:
                if isinstance(grid_values, ValueRange):
                    r = grid_values
                    raise SweepError(f"{spec.at(f'grid.{name}')}: from {r.start:g} to {r.to:g} in {r.steps} steps gives {value:g} more than once; each value is one cell")
                raise SweepError(f"{spec.at(f'grid.{name}[{i}]')}: {value:g} is given twice (also at [{first[value]}]); each value is one cell")
            first[value] = i


def _check_value(param: Param, value: float, where: str) -> None:
    try:
        param.check(value)
    except ValueError as error:
        raise SweepError(f"{where}: {str(error).removeprefix(param.name + ': ')}") from None


def check_values(spec: SweepSpec, config: Any, scene: Any, progress: Any = None) -> None:
    """Every grid value, and every cell, must be one the model accepts: each is built as the run
    builds a trial (the configuration through its dataclasses' checks, the simulation, its reset),
    before anything is written or run; SweepError naming the first that is not. ``config`` and
    ``scene``: the scenario's, which the grid's values change; ``progress``: an
    ``engine.progress.Progress`` told of each cell checked (a few ms each)."""
    from engine.sweep.tasks import cell_config, start_trial

    seed = trial_seed(spec.seed, 0, 0)

    def build(cell: dict[str, float], where: str) -> None:
        try:
            start_trial(cell_config(config, tuple(cell.items())), scene, seed)
        except Exception as error:  # the model's own checks are ValueErrors; anything else is refused too
            why = str(error) if isinstance(error, ValueError) else f"{type(error).__name__}: {error}"
            raise SweepError(f"{where}: {why}") from None

    for name, grid_values in spec.grid.items():
        listed = isinstance(grid_values, list)
        for i, value in enumerate(values(grid_values)):
            build({name: value}, spec.at(f"grid.{name}[{i}]") if listed else spec.at(f"grid.{name}") + f" (value {value:g})")
    if len(spec.grid) > 1:
        for cell in spec.cells():
            build(cell, spec.at("grid") + ": the cell " + ", ".join(f"{n} = {v:g}" for n, v in cell.items()))
            if progress is not None:
                progress.update()
