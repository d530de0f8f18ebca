"""Input handling shared by the commands: the one-line error and reading JSON files."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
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


def check_out_file(out: Path, force: bool = False, option: str = "--out") -> Path:
    """Make sure ``out`` can be written as a new file (an existing one only with ``force``),
    before a command reads or records anything."""
    if out.is_dir():
        raise UsageError(f"{option}: {out} is a folder; give a file name")
    if out.exists() and not force:
        raise UsageError(f"{option}: {out} exists; give a new name, or --force to replace it")
    check_out_dir(out.parent if str(out.parent) else Path("."), option)
    return out


def write_file(out: Path, text: str, option: str = "--out") -> None:
    """Write ``text`` to ``out`` whole or not at all: a temporary file beside it, then renamed
    over it (a killed process leaves the old file, or none, never half a file)."""
    tmp = None
    try:
        with tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=out.parent, prefix=f".{out.name}.", delete=False) as tmp:
            tmp.write(text)
        os.replace(tmp.name, out)
    except OSError as error:
        if tmp is not None:
            Path(tmp.name).unlink(missing_ok=True)
        raise UsageError(f"{option}: cannot write {out}: {error.strerror or error}") from None


def check_out_dir(out: Path, option: str = "--out") -> Path:
    """Make sure ``out`` is a folder this process can write, before a command runs or records
    anything: created if missing (with its parents), else a one-line UsageError saying why not."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"{option}: {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".bindbot-check-"):
            pass
    except NotADirectoryError:
        raise UsageError(f"{option}: cannot create {out}: a part of the path is a file, not a folder") from None
    except OSError as error:
        raise UsageError(f"{option}: cannot write to {out}: {error.strerror or error}") from None
    return out


@contextmanager
def staged(out: Path, option: str = "--out") -> Iterator[Path]:
    """Where a command makes its results: a hidden folder inside ``out``, whose files are moved
    into ``out`` only once all of them are made. A killed or failed run leaves ``out`` as it was
    (the last complete results, or nothing), never a mix of two runs or half a picture; a folder
    this call created is removed again when the command fails before anything is in it."""
    created = not out.exists()
    check_out_dir(out, option)
    for stale in out.glob(".partial-*"):  # a killed run's (its process is gone)
        if not _alive(stale.name.split("-")[1]):
            shutil.rmtree(stale, ignore_errors=True)
    work = Path(tempfile.mkdtemp(dir=out, prefix=f".partial-{os.getpid()}-"))
    try:
        yield work
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        if created:
            try:
                out.rmdir()  # only if empty
            except OSError:
                pass
        raise
    for made in sorted(work.iterdir()):
        target = out / made.name
        if made.is_dir() and target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(made, target)
    work.rmdir()


def _alive(pid: str) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:  # another user's process
        return True
    return True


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
