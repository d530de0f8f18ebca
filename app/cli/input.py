"""Input handling shared by the commands: the one-line error, the shared options, reading JSON
files and printing tables (where they write: ``app.cli.output``)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


class UsageError(Exception):
    """Bad input: ``bindbot`` reports it as one line on stderr and exits with status 2."""


def add_database_option(parser: argparse.ArgumentParser) -> None:
    """The one ``--database URL`` option of every command that reads or writes the records. The
    default is game.store.database's, written out here: importing the store would load SQLAlchemy
    (about 0.6 s) for every command."""
    parser.add_argument("--database", default=None, metavar="URL", help="database URL (default $BINDBOT_DATABASE_URL or ./data/bindbot.db)")


def read_text(path: Path, option: str | None = None) -> str:
    """A UTF-8 text file, every failure a one-line UsageError (named by ``option`` or the path)."""
    name = option or str(path)
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise UsageError(f"{name}: not UTF-8 text (byte 0x{error.object[error.start]:02x} at position {error.start})") from None
    except OSError as error:
        where = f"cannot read {path}" if option else "cannot read"
        raise UsageError(f"{name}: {where} ({error.strerror or error})") from None


def read_json(path: Path) -> object:
    """Load a JSON file, turning every failure into a one-line UsageError."""
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise UsageError(f"{path}: not valid JSON ({error.msg} at line {error.lineno} column {error.colno})") from None
    except RecursionError:
        raise UsageError(f"{path}: nested too deeply to read") from None
    except ValueError:  # an integer of more digits than Python converts (4300)
        raise UsageError(f"{path}: holds a number too long to read (over {sys.get_int_max_str_digits()} digits)") from None


DASK_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")


def check_scheduler(address: str) -> str:
    """--scheduler: an outside Dask scheduler's address (connecting is the cluster's business)."""
    if not address.startswith(DASK_SCHEMES) or len(address) <= address.index("//") + 2:
        raise UsageError(f"--scheduler: a Dask address such as tcp://HOST:PORT, got {address!r}")
    return address


def print_table(rows: list[dict], columns: tuple[str, ...]) -> None:
    """Rows as aligned columns (what the ``list`` commands print without ``--json``)."""
    table = [columns] + [tuple("" if row.get(c) is None else str(row[c]) for c in columns) for row in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(columns))]
    for line in table:
        print("  ".join(cell.ljust(width) for cell, width in zip(line, widths, strict=True)).rstrip())


def print_json(data: object) -> None:
    print(json.dumps(data, indent=1))


def quiet_broken_pipe() -> None:
    """After a BrokenPipeError (``bindbot ... | head``): point stdout at /dev/null, so the
    interpreter's last flush at exit does not raise again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
    finally:
        os.close(devnull)
