"""``bindbot sweep SWEEP.json --out DIR [--scheduler ADDRESS] [--workers N] [--resume]``:
a parameter sweep on Dask (docs/sweeps.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli.input import UsageError, check_scheduler, read_json
from app.cli.output import holding, staging

LOG_EVERY_S = 60.0  # one progress line a minute when stderr is not a terminal


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "sweep",
        help="run a parameter sweep on Dask: a table of trials, cell summaries, phase diagrams",
        description="Runs every cell of SWEEP.json's grid for its seeds on a Dask cluster (a local one by default); "
        "writes DIR/trials.parquet, DIR/cells.csv, figures and DIR/sweep.md.",
    )
    parser.add_argument("file", type=Path, metavar="SWEEP.json")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    parser.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: one per core)")
    parser.add_argument("--resume", action="store_true", help="finish a sweep in DIR that was stopped or killed")
    parser.set_defaults(handler=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from engine.sweep import SweepError, parse_sweep, prepare_sweep, run_sweep
    from game.sweeps import level_scenario

    if args.workers is not None:
        if args.scheduler is not None:
            raise UsageError("--workers: only for the local cluster, not with --scheduler")
        if not 1 <= args.workers <= 256:
            raise UsageError(f"--workers: must lie in 1..256, got {args.workers}")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out: {args.out} exists and is not a folder")
    try:
        spec = parse_sweep(read_json(args.file), root=str(args.file))
        # every value and cell built as a trial is, the directory: all before anything is made
        prepared = prepare_sweep(
            spec, args.out, resume=args.resume, level_resolver=level_scenario,
            progress=sys.stderr.isatty(), log_every_s=None if sys.stderr.isatty() else LOG_EVERY_S,
        )
        # DIR locked from here to the end (a second command writing it is refused), and looked at
        # again under the lock (another sweep may have begun there meanwhile); a refused sweep
        # leaves no folder it made
        with holding(args.out):
            prepared.store.check(spec, len(prepared.tasks), args.resume, prepared.expected)
            # the parts stay in DIR (a killed sweep resumes from them); the table, summaries,
            # figures and sweep.md are made aside and moved in together
            with staging(args.out) as results:
                result = run_sweep(
                    spec,
                    args.out,
                    scheduler=args.scheduler,
                    workers=args.workers,
                    resume=args.resume,
                    progress=sys.stderr.isatty(),
                    log_every_s=None if sys.stderr.isatty() else LOG_EVERY_S,
                    level_resolver=level_scenario,
                    prepared=prepared,
                    results_to=results,
                )
    except SweepError as error:
        raise UsageError(str(error)) from None
    print(
        f"sweep: {result.trials} trials in {result.cells} cells on {result.where}; "
        f"{result.tasks_run} of {result.tasks} tasks run in {result.run_s:.1f} s; {args.out / 'sweep.md'}"
    )
    return 0
