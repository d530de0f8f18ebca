"""The ``bindbot`` command line.

Every command validates its input first; a bad input ends with one line on stderr naming what is
wrong and exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence
from typing import NoReturn

from app.cli.input import UsageError, quiet_broken_pipe

# Each module adds its commands with ``register(commands)``; the list is the whole CLI.
COMMAND_MODULES = ("app.cli.engine", "app.cli.experiment", "app.cli.sweep", "app.cli.game", "app.cli.serve")


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.handler(args)
        sys.stdout.flush()  # inside the try: a closed pipe is caught here, not at exit
        return code
    except UsageError as error:
        print(f"bindbot: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if argv is None:  # the process's own command (not a caller in the same process): a second Ctrl-C while it ends is not a second traceback
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("bindbot: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `bindbot ... | head`: the reader has all it wanted
        quiet_broken_pipe()
        return 141  # as a shell reports a command ended by SIGPIPE
    except Exception as error:  # the records cannot be opened or written: one line, status 1
        said = _store_error(error)
        if said is None:
            raise
        print(f"bindbot: error: {said}", file=sys.stderr)
        return 1


def _store_error(error: Exception) -> str | None:
    """A database error any command may meet, as one line (None: not one)."""
    from sqlalchemy.exc import SQLAlchemyError

    from game.store import StoreUnavailable
    from game.store.writer import classify

    if isinstance(error, StoreUnavailable):
        return str(error)
    if isinstance(error, SQLAlchemyError):
        condition = classify(error)
        return f"the records are unavailable ({condition.kind}): {condition.message}; nothing was changed"
    return None


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("bindbot")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # argparse's own errors, kept to one line plus the usage hint
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bindbot", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"bindbot {version()}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(commands)
    return parser


if __name__ == "__main__":
    sys.exit(main())
