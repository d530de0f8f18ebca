"""``bindbot experiment NAME --out DIR [--trials N] [--seed S]``: the paper's experiments."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli.input import UsageError, check_scheduler
from app.cli.output import holding, staged, staging
from engine.experiments.registry import CHOICES, EPUCK_NAMES, NAMES, min_trials

MAX_TRIALS = 1000
MAX_SEED = 2**32 - 1  # the range run and sweep take (numpy's seeds)


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "experiment",
        help="reproduce one of the paper's experiments (or all) as JSON and PNG",
        description=(
            "Writes DIR/NAME.json and DIR/NAME.png; 'all' runs every experiment and writes DIR/report.md "
            "and DIR/report.json; 'ablation' takes parts of the model away; 'robustness' and 'seeds' run "
            "the findings over a neighbourhood of parameters or over --count seeds on Dask."
        ),
    )
    names = (*CHOICES, "all", "robustness", "seeds")
    parser.add_argument("name", choices=names, metavar="NAME", help=" | ".join(names))
    parser.add_argument("--out", type=Path, required=True, metavar="DIR")
    parser.add_argument("--trials", type=int, default=None, help="noisy trials per condition (default: each experiment's own)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--count", type=int, default=None, help="seeds: how many (0, 1, ...; default 20)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="robustness, seeds: an existing Dask scheduler")
    parser.add_argument("--workers", type=int, metavar="N", help="robustness, seeds: local Dask worker processes (default: one per core)")
    parser.set_defaults(handler=_experiment)


def _experiment(args: argparse.Namespace) -> int:
    from engine.experiments.report import run_all, run_to_files

    if args.trials is not None and not 1 <= args.trials <= MAX_TRIALS:
        raise UsageError(f"--trials: must lie in 1..{MAX_TRIALS}, got {args.trials}")
    if args.trials is not None:
        runs = {"all": NAMES, "seeds": NAMES, "robustness": EPUCK_NAMES}.get(args.name, (args.name,))
        for name in runs:
            if args.trials < min_trials(name):
                raise UsageError(f"--trials: {name} needs at least {min_trials(name)} per condition, got {args.trials}")
    if not 0 <= args.seed <= MAX_SEED:
        raise UsageError(f"--seed: must lie in 0..{MAX_SEED}, got {args.seed}")
    _check_dask_options(args)
    progress = sys.stderr.isatty()
    if args.name in ("robustness", "seeds"):
        # DIR locked to the end (its parts stay in it across runs); the results made aside and moved in together
        with holding(args.out), staging(args.out) as results:
            said = _on_dask(args, progress, results)
        print("\n".join(said))  # once the results are in DIR
        return 0
    # made aside and moved into --out at the end: a killed run leaves the last complete one
    # a single experiment rewrites files a report of 'all' describes: that report goes with them
    with staged(args.out, replaces=() if args.name == "all" else ("report.md", "report.json", "controls")) as work:
        if args.name == "all":
            found = run_all(work, args.trials, args.seed, progress)
        else:
            _, found, _ = run_to_files(args.name, work, args.trials, args.seed, progress)
    for finding in found:
        controls = "".join(f"; {control}: {v}" for control, v in finding.controls.items())
        print(f"{finding.id}: {finding.verdict.upper() if finding.verdict == 'not reproduced' else finding.verdict}{controls}")
    if args.name == "all":
        print(f"report: {args.out / 'report.md'}")
    return 0


DASK_OPTIONS = {"robustness": ("--scheduler", "--workers"), "seeds": ("--count", "--scheduler", "--workers")}


def _check_dask_options(args: argparse.Namespace) -> None:
    """The options only robustness and seeds take: refused elsewhere, checked before anything."""
    for option in ("--count", "--scheduler", "--workers"):
        if getattr(args, option[2:]) is not None and option not in DASK_OPTIONS.get(args.name, ()):
            takers = " and ".join(name for name, options in DASK_OPTIONS.items() if option in options)
            raise UsageError(f"{option}: only for {takers}, not {args.name}")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise UsageError(f"--workers: must lie in 1..256, got {args.workers}")
    if args.count is not None and not 1 <= args.count <= 1000:
        raise UsageError(f"--count: must lie in 1..1000, got {args.count}")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)


def _on_dask(args: argparse.Namespace, progress: bool, results: Path) -> list[str]:
    """Robustness or seeds, their results written into ``results``; the lines to print."""
    from engine.experiments import hidden_seeds, robustness
    from engine.sweep import SweepError

    try:
        if args.name == "robustness":
            data = robustness.run(args.out, args.trials, args.seed, args.scheduler, args.workers, progress, results_to=results)
            lines = [f"{fid}: {row['label']} (held in {row['one_at_a_time_held']} of {row['one_at_a_time']} one at a time, "
                     f"{row['hypercube_held']} of {row['hypercube']} together)" for fid, row in data["findings"].items()]
            return [*lines, f"report: {args.out / 'robustness.md'}"]
        data = hidden_seeds.run(args.out, args.count or 20, args.trials, args.scheduler, args.workers, progress, results_to=results)
        lines = [f"{fid}: {row['reproduced']} of {row['seeds']} seeds" for fid, row in data["findings"].items()]
        return [*lines, f"report: {args.out / 'seeds.md'}"]
    except SweepError as error:
        raise UsageError(str(error)) from None
