"""Where the commands write (app/cli/output.py): a staged --out DIR gets whole results or keeps
what it had, one command at a time, a run killed among its moves is finished by the next; an
--out FILE is written whole, never over a file that appeared meanwhile."""

import errno
import fcntl
import os
import subprocess
import sys
import time

import pytest

from app.cli.input import UsageError
from app.cli.output import LOCK, MOVING, PARTIAL, staged, write_file


def test_results_replace_what_has_their_names_files_or_folders(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.json").write_text("old")
    (out / "run.png").mkdir()  # a folder where a file comes
    (out / "notes.txt").write_text("mine")
    with staged(out) as work:
        (work / "run.json").write_text("new")
        (work / "run.png").write_bytes(b"png")
    assert (out / "run.json").read_text() == "new" and (out / "run.png").read_bytes() == b"png"
    assert (out / "notes.txt").read_text() == "mine"
    assert not list(out.glob(PARTIAL + "*"))


def test_a_failed_run_leaves_the_folder_as_it_was_and_removes_one_it_made(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.json").write_text("old")
    with pytest.raises(RuntimeError), staged(out) as work:
        (work / "run.json").write_text("new")
        raise RuntimeError("the run failed")
    assert (out / "run.json").read_text() == "old" and not list(out.glob(PARTIAL + "*"))
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError), staged(fresh):
        raise RuntimeError("refused before anything")
    assert not fresh.exists()


def test_a_full_disk_is_one_line_and_the_earlier_results_stay(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.json").write_text("old")
    with pytest.raises(UsageError, match="No space left on device; its earlier results are as they were"), staged(out):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert (out / "run.json").read_text() == "old"


def test_a_run_killed_among_its_moves_is_finished_by_the_next_and_one_killed_before_is_dropped(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.json").write_text("new, moved before the kill")
    (out / "run.png").write_text("old")
    moving = out / (PARTIAL + "killed-moving")
    moving.mkdir()
    (moving / MOVING).touch()
    (moving / "run.png").write_text("new, not yet moved")
    early = out / (PARTIAL + "killed-early")
    early.mkdir()
    (early / "run.json").write_text("half made")
    (out / ".partial-backup").mkdir()  # the user's own, not bindbot's
    with staged(out) as work:
        (work / "other.json").write_text("{}")
    assert (out / "run.png").read_text() == "new, not yet moved"  # the killed run's moves finished
    assert (out / "run.json").read_text() == "new, moved before the kill"
    assert not moving.exists() and not early.exists() and (out / ".partial-backup").is_dir()


def test_a_second_command_writing_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", f"import fcntl, sys, time; f = open({str(out / LOCK)!r}, 'a'); fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(30)"],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(UsageError, match="another bindbot command is writing"), staged(out):
            pass
    finally:
        holder.kill()
        holder.wait()
    deadline = time.monotonic() + 5
    while True:  # the kernel let go of the dead holder's lock
        try:
            with staged(out) as work:
                (work / "done").touch()
            break
        except UsageError:
            assert time.monotonic() < deadline
            time.sleep(0.1)
    assert (out / "done").exists()


def test_a_report_the_results_make_stale_goes_with_them(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("describes the old obstacle.json")
    with staged(out, replaces=("report.md", "report.json")) as work:
        (work / "obstacle.json").write_text("{}")
    assert not (out / "report.md").exists() and (out / "obstacle.json").exists()


def test_a_file_is_written_whole_never_over_one_that_appeared_meanwhile(tmp_path):
    target = tmp_path / "export.json"
    old = os.umask(0o022)
    try:
        write_file(target, "first")
    finally:
        os.umask(old)
    assert target.read_text() == "first" and oct(target.stat().st_mode & 0o777) == "0o644"
    with pytest.raises(UsageError, match="exists"):
        write_file(target, "second")  # as if another export had written it since the check
    assert target.read_text() == "first"
    write_file(target, "third", force=True)
    assert target.read_text() == "third"
    assert [p.name for p in tmp_path.iterdir()] == ["export.json"]


def test_a_folder_the_results_make_stale_goes_with_them(tmp_path):
    """``replaces`` may name a folder (an `experiment all` report's controls/): removed whole,
    with the same moves."""
    out = tmp_path / "out"
    (out / "controls").mkdir(parents=True)
    (out / "controls" / "obstacle.no-delay.json").write_text("the old run's")
    with staged(out, replaces=("report.md", "report.json", "controls")) as work:
        (work / "obstacle.json").write_text("{}")
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["obstacle.json"]


def test_a_scheduler_address_with_no_port_or_a_port_out_of_range_is_refused_at_once():
    """Port 99999 waited 10 s, and "notaport" was said as "no Dask scheduler answers there"."""
    from app.cli.input import UsageError, check_scheduler

    assert check_scheduler("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert check_scheduler("tcp://[::1]:8786") == "tcp://[::1]:8786"
    for bad in ("tcp://127.0.0.1:99999", "tcp://127.0.0.1:notaport", "tcp://127.0.0.1", "tcp://:8786", "tcp://h:0"):
        with pytest.raises(UsageError) as raised:
            check_scheduler(bad)
        assert "PORT in 1..65535" in str(raised.value), bad


def test_a_port_in_other_digits_is_refused_in_one_line():
    from app.cli.input import UsageError, check_scheduler

    for bad in ("tcp://127.0.0.1:\u00b2", "tcp://127.0.0.1:\u0668\u0667\u0668\u0666"):  # a superscript; Arabic-Indic digits
        with pytest.raises(UsageError):
            check_scheduler(bad)
