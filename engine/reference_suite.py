"""The DFT cross-framework suite as bindbot field specs (used by the tests and the benchmark).

The data live in tests/data/dft-cross-validation, copied from the project's shared reference
folder, itself from the public repository Jgocunha/dynamic-field-theory-software, folder
cross-platform-validation/ (its README.md and MANIFEST.tsv give paths, commits and checksums).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SUITE = Path(__file__).resolve().parent.parent / "tests" / "data" / "dft-cross-validation"

OUTPUTS = {
    "sigmoid_b100": {"type": "sigmoid", "beta": 100},
    "heaviside": {"type": "heaviside"},
    "abssigmoid_b100": {"type": "abs_sigmoid", "beta": 100},
}
PHASES = [{"steps": 500}, {"steps": 500, "stimuli": False}]


@dataclass(frozen=True)
class StoredProfile:
    framework: str  # cosivina, cosivina-python, cedar-fftw
    sim_id: str
    activation: str  # key of OUTPUTS
    phase: int  # 0: with stimulus, 1: without
    u: np.ndarray  # aligned to COSIVINA's cell numbering


def load_params() -> dict[str, dict]:
    return {p["id"]: p for p in json.loads((SUITE / "params.json").read_text())}


def spec_for(params: dict, activation: str) -> dict:
    """The suite's parameter record as a bindbot field spec."""
    kernel = params["kernel"]
    if kernel["type"] == "gauss":
        spec_kernel = {
            "type": "gauss",
            "sigma": kernel["sigma"],
            "amplitude": kernel["amp"],
            "global": kernel.get("amp_global", 0.0),
        }
    else:
        spec_kernel = {
            "type": "mexican_hat",
            "sigma_exc": kernel["sigma_exc"],
            "amplitude_exc": kernel["amp_exc"],
            "sigma_inh": kernel["sigma_inh"],
            "amplitude_inh": kernel["amp_inh"],
        }
    return {
        "size": params["field_size"],
        "tau": params["tau"],
        "h": params["h"],
        "dt": params["dt"],
        "circular": params["circular"],
        "output": OUTPUTS[activation],
        "kernel": spec_kernel,
        "stimuli": [{"position": s["pos"], "sigma": s["sigma"], "amplitude": s["amp"]} for s in params["stimuli"]],
        "phases": PHASES,
    }


def stored_profiles() -> list[StoredProfile]:
    profiles = []
    for path in sorted((SUITE / "profiles").glob("*/*.csv")):
        framework = path.parent.name
        parts = path.stem.split("_")  # sim, NNN, activation..., with|without, stimulus
        activation = "_".join(parts[2:-2])
        u = np.loadtxt(path, delimiter=",")
        if framework == "cedar-fftw":
            u = np.roll(u, -1)  # cedar numbers cells 0..99, COSIVINA 1..100
        profiles.append(StoredProfile(framework, parts[1], activation, 0 if parts[-2] == "with" else 1, u))
    return profiles


def suite_specs() -> list[dict]:
    """All 100 simulations, both phases, with COSIVINA's logistic sigmoid (beta 100)."""
    return [spec_for(p, "sigmoid_b100") for p in load_params().values()]
