"""Field specs as JSON: validate them and run them, batched.

A spec (positions and widths in cells, COSIVINA numbering 1..size):

    {"size": 100, "tau": 25, "h": -8, "dt": 25, "circular": true,
     "output": {"type": "sigmoid", "beta": 100},
     "kernel": {"type": "gauss", "sigma": 3, "amplitude": 8, "global": 0.0},
     "stimuli": [{"position": 50, "sigma": 5, "amplitude": 12}],
     "phases": [{"steps": 500}, {"steps": 500, "stimuli": false}]}

Running it gives ``{"profiles": [u after phase 1, u after phase 2, ...]}``. Specs that share size,
output function, phases and noise-free dynamics run together as one batch of fields.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator
from pydantic import Field as PydanticField

from engine.field import Field
from engine.kernels import GaussKernel, MexicanHatKernel, interaction_matrix
from engine.input_errors import describe
from engine.output import OutputFunction
from engine.progress import Progress

MAX_SIZE = 10_000
MAX_STEPS = 10_000_000  # a spec's steps over all its phases
# What a list of specs may ask for in all: their interaction matrices are dense (size x size
# float64: 10,000 cells are 0.8 GB), and the work is cells x steps. One field of the largest
# size fits; sixteen of them (13 GB) would take the machine down.
MAX_TOTAL_WEIGHTS = MAX_SIZE**2  # the sum of size**2 over the specs
# the sum of size x steps: about 2e7 cell-steps a second here (2,000 cells x 2,000 steps in
# 0.2 s), so the cap is under two minutes of work; 2e10 would have been a quarter of an hour
MAX_TOTAL_CELL_STEPS = 2_000_000_000
PROGRESS_CHUNK = 10_000  # steps between progress updates

Finite = Annotated[float, PydanticField(allow_inf_nan=False)]
Positive = Annotated[float, PydanticField(gt=0, allow_inf_nan=False)]
# a width in cells: from a point (a thousandth of a cell) to far flatter than the largest field;
# outside that the Gaussians over- or underflow (a width of 1e308 broke the kernel's cut-off)
Width = Annotated[float, PydanticField(ge=0.001, le=100_000, allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HeavisideSpec(_Strict):
    type: Literal["heaviside"]


class SigmoidSpec(_Strict):
    type: Literal["sigmoid", "abs_sigmoid"]
    beta: Positive = 100.0


class GaussKernelSpec(_Strict):
    type: Literal["gauss"]
    sigma: Width
    amplitude: Finite
    global_: Finite = PydanticField(0.0, alias="global")


class MexicanHatKernelSpec(_Strict):
    type: Literal["mexican_hat"]
    sigma_exc: Width
    amplitude_exc: Finite
    sigma_inh: Width
    amplitude_inh: Finite
    global_: Finite = PydanticField(0.0, alias="global")


class GlobalKernelSpec(_Strict):
    """Global inhibition (or excitation) only, no local interaction."""

    type: Literal["global"]
    global_: Finite = PydanticField(alias="global")


class StimulusSpec(_Strict):
    position: Finite
    sigma: Width
    amplitude: Finite


class PhaseSpec(_Strict):
    steps: Annotated[int, PydanticField(ge=0, le=MAX_STEPS, strict=True)]
    stimuli: bool = True


class FieldSpec(_Strict):
    size: Annotated[int, PydanticField(ge=1, le=MAX_SIZE, strict=True)]
    tau: Positive
    h: Finite
    dt: Positive
    circular: bool = False
    output: Annotated[HeavisideSpec | SigmoidSpec, PydanticField(discriminator="type")] = HeavisideSpec(
        type="heaviside"
    )
    kernel: Annotated[
        GaussKernelSpec | MexicanHatKernelSpec | GlobalKernelSpec, PydanticField(discriminator="type")
    ] | None = None
    stimuli: list[StimulusSpec] = []
    phases: Annotated[list[PhaseSpec], PydanticField(min_length=1)]
    noise: Annotated[float, PydanticField(ge=0, allow_inf_nan=False)] = 0.0
    seed: Annotated[int, PydanticField(ge=0, le=2**32 - 1, strict=True)] | None = None

    @model_validator(mode="after")
    def _check_ranges(self) -> FieldSpec:
        # Euler with dt > tau overshoots the fixed point and oscillates; refuse it.
        if self.dt > self.tau:
            raise ValueError(f"dt: must be <= tau ({self.tau}), got {self.dt}")
        for i, stimulus in enumerate(self.stimuli):
            if not 1 <= stimulus.position <= self.size:
                raise ValueError(
                    f"stimuli[{i}].position: must lie in 1..size ({self.size}), got {stimulus.position}"
                )
        if self.total_steps > MAX_STEPS:
            raise ValueError(f"phases: at most {MAX_STEPS:,} steps in all, got {self.total_steps:,}")
        return self

    @property
    def total_steps(self) -> int:
        return sum(phase.steps for phase in self.phases)


# the discriminator values of the spec's tagged unions (output and kernel types)
_UNION_TAGS = ("heaviside", "sigmoid", "abs_sigmoid", "gauss", "mexican_hat")


class SpecError(ValueError):
    """A spec that cannot be run; the message names the offending field."""


def parse_specs(data: Any) -> tuple[list[FieldSpec], bool]:
    """Validate one spec or a list of specs; returns (specs, was_a_list)."""
    if isinstance(data, list):
        if not data:
            raise SpecError("spec: the list of specs is empty")
        specs = [_parse_one(item, f"[{i}]") for i, item in enumerate(data)]
    else:
        specs = [_parse_one(data, "")]
    weights = sum(spec.size**2 for spec in specs)
    if weights > MAX_TOTAL_WEIGHTS:
        raise SpecError(f"spec: the fields' sizes squared add up to {weights:,}; at most {MAX_TOTAL_WEIGHTS:,} in all (one field of {MAX_SIZE:,} cells, or several smaller)")
    work = sum(spec.size * spec.total_steps for spec in specs)
    if work > MAX_TOTAL_CELL_STEPS:
        raise SpecError(f"spec: size x steps adds up to {work:,}; at most {MAX_TOTAL_CELL_STEPS:,} in all")
    return specs, isinstance(data, list)


def _parse_one(data: Any, prefix: str) -> FieldSpec:
    if not isinstance(data, dict):
        raise SpecError(f"spec{prefix}: must be a JSON object, got {type(data).__name__} {data!r:.40}")
    try:
        return FieldSpec.model_validate(data)
    except ValidationError as error:
        raise SpecError(describe(error, f"spec{prefix}", _UNION_TAGS)) from None


def stimulus_profile(spec: FieldSpec) -> np.ndarray:
    """Sum of the spec's Gaussian stimuli on cells 1..size (amplitude is the peak)."""
    cells = np.arange(1, spec.size + 1, dtype=float)
    total = np.zeros(spec.size)
    for stimulus in spec.stimuli:
        distance = np.abs(cells - stimulus.position)
        if spec.circular:
            distance = np.minimum(distance, spec.size - distance)
        total += stimulus.amplitude * np.exp(-0.5 * (distance / stimulus.sigma) ** 2)
    return total


def spec_weights(spec: FieldSpec) -> np.ndarray:
    kernel = spec.kernel
    local = None
    if isinstance(kernel, GaussKernelSpec):
        local = GaussKernel(kernel.sigma, kernel.amplitude)
    elif isinstance(kernel, MexicanHatKernelSpec):
        local = MexicanHatKernel(kernel.sigma_exc, kernel.amplitude_exc, kernel.sigma_inh, kernel.amplitude_inh)
    global_strength = kernel.global_ if kernel is not None else 0.0
    return interaction_matrix(local, spec.size, circular=spec.circular, global_strength=global_strength)


def spec_output(spec: FieldSpec) -> OutputFunction:
    if isinstance(spec.output, SigmoidSpec):
        return OutputFunction(spec.output.type, spec.output.beta)
    return OutputFunction("heaviside")


def _groups(specs: list[FieldSpec]) -> dict[tuple, list[int]]:
    """The specs that can step together: the same size, output function, phases and
    noise-free dynamics (a noisy spec keeps its own random stream)."""
    groups: dict[tuple, list[int]] = defaultdict(list)
    for index, spec in enumerate(specs):
        if spec.noise > 0:
            key: tuple = ("noisy", index)
        else:
            key = (spec.size, spec.circular, spec_output(spec), tuple((p.steps, p.stimuli) for p in spec.phases))
        groups[key].append(index)
    return groups


def total_steps(specs: list[FieldSpec]) -> int:
    """The steps ``run_specs`` counts in its progress: each batch's once."""
    return sum(specs[members[0]].total_steps for members in _groups(specs).values())


def run_specs(specs: list[FieldSpec], progress: Progress | None = None) -> list[dict[str, list[list[float]]]]:
    """Run every spec; compatible specs are stepped together as one batch. Order is kept.
    ``progress`` counts the steps done (``total_steps``). SpecError when a field's activation
    is no longer finite (inputs that are finite but huge)."""
    results: list[dict[str, list[list[float]]]] = [{}] * len(specs)
    for members in _groups(specs).values():
        batch = [specs[i] for i in members]
        for i, profiles in zip(members, _run_batch(batch, progress)):
            if not np.isfinite(profiles).all():
                where = "" if len(specs) == 1 else f"[{i}]"
                raise SpecError(f"spec{where}: the field's activation is no longer finite (it overflowed); use smaller amplitudes, h or noise")
            results[i] = {"profiles": profiles.tolist()}
    return results


def _run_batch(batch: list[FieldSpec], progress: Progress | None) -> list[np.ndarray]:
    first = batch[0]
    field = Field(
        np.stack([spec_weights(spec) for spec in batch]),
        h=np.array([spec.h for spec in batch]),
        tau=np.array([spec.tau for spec in batch]),
        dt=np.array([spec.dt for spec in batch]),
        output=spec_output(first),
        noise=first.noise,
        rng=np.random.default_rng(first.seed),
        circulant=first.circular,
    )
    stimuli = np.stack([stimulus_profile(spec) for spec in batch])
    profiles: list[list[np.ndarray]] = [[] for _ in batch]
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported, not warned about
        for phase in first.phases:
            left = phase.steps
            while left > 0:  # in chunks, for the progress; the same steps as one run
                chunk = min(left, PROGRESS_CHUNK)
                field.run(chunk, stimuli if phase.stimuli else None)
                left -= chunk
                if progress is not None:
                    progress.update(chunk)
            for row, u in zip(profiles, field.u):
                row.append(u.copy())
    return [np.array(row) for row in profiles]
