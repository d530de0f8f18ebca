"""Where the commands write: ``--out DIR`` folders whose results appear whole (``staged``), and
``--out FILE`` files written whole (``write_file``). Every failure is a one-line UsageError.

A staged run makes its results in a hidden folder inside DIR (``.bindbot-partial-*``) and moves
them in only when all are made, holding DIR's lock (``.bindbot-lock``, an flock: released by the
kernel when the process dies, in any PID namespace) from start to end, so a second command
writing DIR is refused rather than mixed in. The moves are written down first (a ``moving``
mark): a run killed among its moves is finished by the next command that writes DIR, before it
starts. A killed run that had not begun its moves is removed by that command.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from app.cli.input import UsageError

PARTIAL = ".bindbot-partial-"
LOCK = ".bindbot-lock"
MOVING = ".moving"  # in a partial folder: its moves have begun (finish them, do not drop them)
STALE = ".stale"  # in a partial folder: names in DIR its results make stale, removed by the moves
ASIDE = ".aside-"  # in a partial folder: what an output replaces, until the output is in
# a disk that cannot take the results: the command says so in one line, DIR as it was
DISK_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EFBIG}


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


def check_out_file(out: Path, force: bool = False, option: str = "--out") -> Path:
    """Make sure ``out`` can be written as a new file (an existing one only with ``force``),
    before a command reads or records anything."""
    if out.is_dir():
        raise UsageError(f"{option}: {out} is a folder; give a file name")
    if out.exists() and not force:
        raise UsageError(f"{option}: {out} exists; give a new name, or --force to replace it")
    check_out_dir(out.parent if str(out.parent) else Path("."), option)
    return out


def write_file(out: Path, text: str, force: bool = False, option: str = "--out") -> None:
    """Write ``text`` to ``out`` whole or not at all: a temporary file beside it, then moved to
    its name (a killed process leaves the old file, or none, never half a file). Without
    ``force`` the move itself refuses a file that appeared meanwhile (another command's)."""
    tmp = None
    try:
        with tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=out.parent, prefix=f".{out.name}.", delete=False) as tmp:
            tmp.write(text)
        os.chmod(tmp.name, 0o666 & ~_umask())  # as a file the shell would make (the temporary is 0600)
        if force:
            os.replace(tmp.name, out)
        else:
            os.link(tmp.name, out)  # fails if the name exists: no check-then-write race
            os.unlink(tmp.name)
    except FileExistsError:
        Path(tmp.name).unlink(missing_ok=True)
        raise UsageError(f"{option}: {out} exists; give a new name, or --force to replace it") from None
    except OSError as error:
        if tmp is not None:
            Path(tmp.name).unlink(missing_ok=True)
        raise UsageError(f"{option}: cannot write {out}: {error.strerror or error}") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def staged(out: Path, option: str = "--out", replaces: tuple[str, ...] = ()) -> Iterator[Path]:
    """Where a command makes its results: a hidden folder inside ``out``, whose entries replace
    those of the same names in ``out`` only once all are made. ``replaces``: names in ``out``
    the results make stale (a report of files this run rewrites), removed with the same moves.

    A killed or failed run leaves ``out`` as it was (the last complete results, or nothing),
    never a mix of two runs or half a picture; a folder this call created is removed again when
    the command fails before anything is in it. While one command writes ``out``, another is
    refused."""
    with holding(out, option), staging(out, option, replaces) as work:
        yield work


@contextmanager
def holding(out: Path, option: str = "--out") -> Iterator[Path]:
    """``out`` made (if missing) and locked for this command from here to its end, a dead run's
    partial folder dealt with first; a folder this call created is removed again when the command
    fails leaving nothing in it. For commands that keep work in ``out`` across runs (a sweep's
    parts), with ``staging`` for their final files."""
    made = _first_missing(out)  # the outermost folder this call makes (None: all there)
    check_out_dir(out, option)
    lock = _lock(out, option, made is not None)
    try:
        _recover(out)
        try:
            yield out
        except BaseException:
            if made is not None:
                _remove_if_empty(out, up_to=made)
            raise
    finally:
        lock.close()  # the kernel lets go of the flock


@contextmanager
def staging(out: Path, option: str = "--out", replaces: tuple[str, ...] = ()) -> Iterator[Path]:
    """The hidden folder of ``staged``, for a command ``holding`` ``out`` already."""
    work = Path(tempfile.mkdtemp(dir=out, prefix=PARTIAL))
    try:
        yield work
    except BaseException as error:
        shutil.rmtree(work, ignore_errors=True)
        if isinstance(error, OSError) and error.errno in DISK_ERRORS:
            raise UsageError(f"{option}: cannot write in {out}: {error.strerror}; its earlier results are as they were") from None
        raise
    stale = [name for name in replaces if os.path.lexists(out / name) and not os.path.lexists(work / name)]
    try:
        (work / STALE).write_text("".join(f"{name}\n" for name in stale))
        _commit(work, out)
    except OSError as error:
        if error.errno not in DISK_ERRORS:
            raise
        raise UsageError(f"{option}: cannot move the results into {out}: {error.strerror}; the next command writing it finishes or drops them") from None


def _lock(out: Path, option: str, created: bool):
    handle = open(out / LOCK, "a")  # noqa: SIM115 (held until the run ends)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise UsageError(f"{option}: another bindbot command is writing {out} now; wait for it, or choose another folder") from None
    return handle


def _recover(out: Path) -> None:
    """With ``out``'s lock held, every partial folder is a dead run's: one whose moves had begun
    is finished, any other removed."""
    for partial in out.glob(PARTIAL + "*"):
        if not partial.is_dir() or partial.is_symlink():
            continue
        if (partial / MOVING).exists():
            _commit(partial, out)
        else:
            shutil.rmtree(partial, ignore_errors=True)


def _commit(work: Path, out: Path) -> None:
    """Move the results in, each replacing what has its name (a file or a folder: put aside in
    ``work`` first, so a kill between the two steps loses nothing and ``_recover`` finishes)."""
    (work / MOVING).touch()
    stale = (work / STALE).read_text().split() if (work / STALE).exists() else []
    for name in stale:
        if os.path.lexists(out / name):
            os.replace(out / name, work / (ASIDE + name))
    for made in sorted(p for p in work.iterdir() if p.name not in (MOVING, STALE) and not p.name.startswith(ASIDE)):
        target = out / made.name
        if os.path.lexists(target):
            os.replace(target, work / (ASIDE + made.name))
        os.replace(made, target)
    shutil.rmtree(work)


def _first_missing(out: Path) -> Path | None:
    """The outermost of ``out`` and its parents that does not exist yet."""
    missing = None
    for folder in (out, *out.parents):
        if os.path.lexists(folder):
            break
        missing = folder
    return missing


def _remove_if_empty(out: Path, up_to: Path | None = None) -> None:
    """``out`` as it was before this call made it: gone, if only the lock is in it, and each
    parent this call made (up to ``up_to``) that is empty then."""
    try:
        (out / LOCK).unlink(missing_ok=True)
        out.rmdir()
        for folder in out.parents:
            if up_to is None or up_to not in (folder, *folder.parents):
                break
            folder.rmdir()
    except OSError:
        pass
