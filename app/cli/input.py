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


class _DuplicateKey(ValueError):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key
        self.at: int | None = None  # where its object begins (its "{"), once found


def _unique_keys(pairs: list[tuple[str, object]]) -> dict[str, object]:
    """An object's members, refusing a key given twice (json keeps the last, without a word)."""
    members: dict[str, object] = {}
    for key, value in pairs:
        if key in members:
            raise _DuplicateKey(key)
        members[key] = value
    return members


def _duplicate_key_at(text: str) -> int | None:
    """Where the object holding a duplicated key begins: the text parsed again by the pure
    Python scanner, whose objects are parsed by a function this can wrap (only on that error)."""
    import json.decoder
    import json.scanner

    def parse_object(s_and_end, *rest):
        try:
            return json.decoder.JSONObject(s_and_end, *rest)
        except _DuplicateKey as error:
            if error.at is None:  # the innermost object's, not its parents'
                error.at = s_and_end[1] - 1
            raise

    decoder = json.JSONDecoder(object_pairs_hook=_unique_keys)
    decoder.parse_object = parse_object
    decoder.scan_once = json.scanner.py_make_scanner(decoder)
    try:
        decoder.decode(text)
    except _DuplicateKey as error:
        return error.at
    except (ValueError, RecursionError):
        pass
    return None


def read_json(path: Path) -> object:
    """Load a JSON file, turning every failure into a one-line UsageError; a key given twice in
    an object is one (json would keep the last)."""
    text = read_text(path)
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except _DuplicateKey as error:
        key = json.dumps(error.key, ensure_ascii=False)
        key = key if len(key) <= 60 else key[:56] + '..."'
        at = _duplicate_key_at(text)
        where = "" if at is None else f" in the object at line {text.count(chr(10), 0, at) + 1} column {at - text.rfind(chr(10), 0, at)}"
        raise UsageError(f"{path}: the key {key} is given twice{where}") from None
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
    if address.startswith(("tcp://", "tls://")):  # a port is a whole number in 1..65535, said now rather than after a wait
        host, colon, port = address.split("//", 1)[1].rstrip("/").rpartition(":")
        if not colon or not host or not (port.isascii() and port.isdigit()) or not 1 <= int(port) <= 65535:
            raise UsageError(f"--scheduler: a Dask address such as tcp://HOST:PORT with PORT in 1..65535, got {address!r}")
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
