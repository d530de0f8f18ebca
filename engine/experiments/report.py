"""Running experiments to files, and the report of all findings."""

from __future__ import annotations

import json
import time
from pathlib import Path

from engine.experiments.findings import Finding
from engine.experiments.registry import NAMES, experiment


def run_to_files(name: str, out: Path, trials: int | None, seed: int, progress: bool) -> tuple[dict, list[Finding], float]:
    """Run one experiment; write NAME.json (data plus findings) and NAME.png into ``out``."""
    module = experiment(name)
    started = time.perf_counter()
    data = module.run(trials=trials if trials is not None else getattr(module, "DEFAULT_TRIALS", 1), seed=seed, progress=progress)
    found = module.findings(data)
    elapsed = time.perf_counter() - started
    out.mkdir(parents=True, exist_ok=True)
    record = {**data, "findings": [f.as_dict() for f in found], "wall_time_s": round(elapsed, 2)}
    (out / f"{name}.json").write_text(json.dumps(record, indent=1))
    module.figure(data, out / f"{name}.png")
    return data, found, elapsed


def run_all(out: Path, trials: int | None, seed: int, progress: bool) -> list[Finding]:
    """Every experiment, then report.md."""
    every: list[Finding] = []
    times: dict[str, float] = {}
    for name in NAMES:
        _, found, elapsed = run_to_files(name, out, trials, seed, progress)
        every.extend(found)
        times[name] = elapsed
    (out / "report.md").write_text(report_markdown(every, times, trials, seed))
    return every


def report_markdown(found: list[Finding], times: dict[str, float], trials: int | None, seed: int) -> str:
    reproduced = sum(f.reproduced for f in found)
    lines = [
        "# bindbot: the paper's findings, reproduced headless",
        "",
        f"Seed {seed}; trials per condition: {trials if trials is not None else 'each experiment’s default'}. "
        f"{reproduced} of {len(found)} findings reproduced. Every verdict below is computed from the data in the "
        "experiment's JSON file (`findings` key) by the check named in its row; the figures are beside them as PNG.",
        "",
        "| experiment | the paper's claim | check | measured | verdict |",
        "|---|---|---|---|---|",
    ]
    for f in found:
        verdict = "reproduced" if f.reproduced else "**not reproduced**"
        lines.append(f"| {f.experiment} | {_cell(f.claim)} | {_cell(f.check)} | {_cell(f.measured)} | {verdict} |")
    notes = [(name, experiment(name).NOTES) for name in NAMES if getattr(experiment(name), "NOTES", None)]
    if notes:
        lines += ["", "## Notes", ""] + [f"- **{name}**: {text}" for name, text in notes]
    lines += ["", "Wall time per experiment: " + ", ".join(f"{name} {seconds:.1f} s" for name, seconds in times.items()) + "."]
    lines += ["", "The model, its equations and parameters: docs/model.md. How each experiment is set up: docs/experiments.md.", ""]
    return "\n".join(lines)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")
