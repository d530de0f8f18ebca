"""Engine commands: ``field run``, ``run`` and ``bench`` (``--sweep``: the Dask sweep's scaling)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from app.cli.input import UsageError, read_json
from app.cli.output import staged
from engine.params import WINDOW


def register(commands: argparse._SubParsersAction) -> None:
    field = commands.add_parser("field", help="run neural-field specs")
    field_commands = field.add_subparsers(dest="field_command", required=True, parser_class=commands._parser_class)
    field_run = field_commands.add_parser("run", help="run SPEC.json (one spec or a list) and print JSON")
    field_run.add_argument("spec", type=Path, help="JSON file with one field spec or a list of specs")
    field_run.set_defaults(handler=_field_run)

    run = commands.add_parser("run", help="one headless closed-loop run; writes DIR/run.json and DIR/run.png")
    run.add_argument("--target", nargs=2, type=float, metavar=("X", "Y"), required=True, help="target position (m)")
    run.add_argument(
        "--obstacle",
        nargs=4,
        type=float,
        action="append",
        default=[],
        metavar=("X", "Y", "W", "H"),
        help="box obstacle: centre x y, width, height (m); repeatable",
    )
    run.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "HEADING_DEG"), default=(0.0, 0.0, 0.0))
    run.add_argument("--visual-delay", type=float, default=0.0, metavar="S", help="visual cue delay (s)")
    run.add_argument("--proprio-delay", type=float, default=0.0, metavar="S", help="proprioceptive cue delay (s)")
    run.add_argument("--window", type=float, default=None, metavar="S", help=f"integration window (s, default {WINDOW.default:g})")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--duration", type=float, default=60.0, metavar="S", help="time limit (simulated s)")
    run.add_argument("--noise", choices=("on", "off"), default="on", help="sensor and motor noise")
    run.add_argument("--out", type=Path, required=True, metavar="DIR")
    run.set_defaults(handler=_run)

    bench = commands.add_parser("bench", help="measure the engine's speed")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--sweep", action="store_true", help="the sweep's trial rate on 1 and 2 local Dask workers, and their ratio (JSON)")
    bench.set_defaults(handler=_bench)


def _field_run(args: argparse.Namespace) -> int:
    from engine.field_spec import SpecError, parse_specs, run_specs, total_steps
    from engine.progress import progress_bar

    data = read_json(args.spec)
    bar = None
    try:
        specs, is_list = parse_specs(data)
        # a bar on a terminal; elsewhere (a log) a line every 10 s of a long run
        bar = progress_bar(total_steps(specs), sys.stderr.isatty(), "field run", unit="step", log_every_s=10.0)
        results = run_specs(specs, bar)
    except SpecError as error:
        raise UsageError(f"{args.spec}: {error}") from None
    finally:
        if bar is not None:
            bar.close()
    json.dump(results if is_list else results[0], sys.stdout, allow_nan=False)
    sys.stdout.write("\n")
    return 0


def _run(args: argparse.Namespace) -> int:
    from app.cli.headless_run import RunRequest, run_headless

    try:
        request = RunRequest.from_args(args)
    except ValueError as error:
        raise UsageError(str(error)) from None
    with staged(args.out) as work:
        summary = run_headless(dataclasses.replace(request, out=work), progress=sys.stderr.isatty())
    print(json.dumps({**summary, "out": str(args.out)}))
    return 0


def _bench(args: argparse.Namespace) -> int:
    from engine.benchmark import run_benchmarks, sweep_scaling

    if args.sweep:
        print(json.dumps(sweep_scaling()))
        return 0
    results = run_benchmarks()
    if args.json:
        print(json.dumps(results))
    else:
        for name, value in results.items():
            print(f"{name:32s} {value:.4g}")
    return 0
