"""The game's commands as a user meets them: ``play`` (and ``--compare``) in real subprocesses,
the records commands through the CLI's entry point, one-line errors that write nothing."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli.main import main
from game.store import Store

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = {
    "level": "around-the-block",
    "profile": "proprio-delayed",
    "seed": 2,
    "timeline": [{"t": 0.0, "go": True}],
    "until": "reached",
    "child": {"code": "C-0042", "nickname": "Robin"},
}


def bindbot(*args: str, url: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "BINDBOT_DATABASE_URL": url}
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def write(path: Path, data) -> Path:
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_play_writes_result_and_records_the_session(tmp_path, database_url, capsys, monkeypatch):
    script = write(tmp_path / "script.json", SCRIPT)
    out = tmp_path / "play"
    result = bindbot("play", str(script), "--out", str(out), url=database_url)
    assert result.returncode == 0, result.stderr
    line = json.loads(result.stdout)
    record = json.loads((out / "result.json").read_text())
    assert record["outcome"] == line["outcome"] == "reached"
    assert record["collisions"] == line["collisions"] >= 1 and record["stars"] == line["stars"]
    assert [e["type"] for e in record["events"]][:1] == ["started"] and any(
        e["type"] == "bump" for e in record["events"]
    )
    assert record["trajectory"][0] == [0.0, 0.0, 0.0, 45.0] and len(record["trajectory"][5]) == 4
    png = (out / "result.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000

    monkeypatch.setenv("BINDBOT_DATABASE_URL", database_url)
    code, text, _ = cli(capsys, "sessions", "list", "--json")
    (row,) = json.loads(text)
    assert (
        code == 0
        and row["id"] == line["session_id"]
        and row["state"] == "finished"
        and row["child"] == "C-0042"
    )
    code, text, _ = cli(capsys, "sessions", "list")
    assert (
        code == 0
        and text.splitlines()[0].split()[:3] == ["id", "state", "outcome"]
        and "proprio-delayed" in text
    )
    code, text, _ = cli(capsys, "sessions", "show", str(row["id"]))
    shown = json.loads(text)
    assert [e["type"] for e in shown["events"]] == [e["type"] for e in record["events"]]

    export_file = tmp_path / "export.json"
    code, _, _ = cli(capsys, "sessions", "export", str(row["id"]), "--out", str(export_file))
    export = json.loads(export_file.read_text())
    assert code == 0 and export["replay"]["timeline"] == [{"t": 0.0, "go": True}]

    code, text, _ = cli(capsys, "sessions", "replay", str(row["id"]), "--out", str(tmp_path / "again"))
    assert code == 0 and json.loads(text)["identical"] is True
    again = json.loads((tmp_path / "again" / "result.json").read_text())
    assert again["trajectory"] == record["trajectory"]  # point for point

    code, text, _ = cli(capsys, "sessions", "summary", str(row["id"]), "--out", str(tmp_path / "summary"))
    assert code == 0 and (tmp_path / "summary" / "summary.png").stat().st_size > 20_000
    assert (
        json.loads((tmp_path / "summary" / "summary.json").read_text())["summary"]["collisions"]
        == record["collisions"]
    )

    code, text, _ = cli(capsys, "children", "progress", "C-0042", "--out", str(tmp_path / "progress"))
    progress = json.loads((tmp_path / "progress" / "progress.json").read_text())
    assert code == 0 and progress["by_level"]["around-the-block"]["sessions"] == 1
    assert (tmp_path / "progress" / "progress.png").exists()

    code, text, _ = cli(capsys, "children", "export", "C-0042")
    child = json.loads(text)
    assert (
        child["child"] == {**child["child"], "code": "C-0042", "nickname": "Robin"}
        and len(child["sessions"]) == 1
    )

    code, _, err = cli(capsys, "children", "delete", "C-0042")
    assert code == 2 and "--yes" in err and len(err.strip().splitlines()) == 1
    assert len(Store(database_url).list_sessions()) == 1  # not without --yes
    code, text, _ = cli(capsys, "children", "delete", "C-0042", "--yes")
    assert code == 0 and json.loads(text)["sessions"] == 1
    store = Store(database_url)
    assert store.list_sessions() == [] and store.list_children() == []
    store.close()
    code, _, err = cli(capsys, "sessions", "show", str(row["id"]))
    assert code == 2 and f"no session {row['id']}" in err


def test_compare_runs_both_profiles_side_by_side(tmp_path, database_url):
    script = write(tmp_path / "script.json", SCRIPT)
    custom = write(tmp_path / "late-eyes.json", {"name": "late-eyes", "visual_delay_s": 1.0})
    out = tmp_path / "compare"
    result = bindbot(
        "play", "--compare", "typical", str(custom), str(script), "--out", str(out), url=database_url
    )
    assert result.returncode == 0, result.stderr
    record = json.loads((out / "result.json").read_text())
    assert record["comparison"]["profiles"] == ["typical", "late-eyes"]
    assert record["a"]["collisions"] == 0 and record["b"]["collisions"] == 0  # vision late, the block avoided
    assert record["a"]["trajectory"][0] == record["b"]["trajectory"][0]  # the same start, the same layout
    assert record["a"]["trajectory"] != record["b"]["trajectory"]
    assert (out / "result.png").stat().st_size > 40_000
    store = Store(database_url)
    sessions = store.list_sessions()
    store.close()
    assert [s["profile"] for s in sessions] == ["typical", "late-eyes"]
    assert sessions[0]["comparison"] == sessions[1]["comparison"] is not None
    assert [s["id"] for s in sessions] == record["session_ids"]


BAD_LEVEL = {
    **SCRIPT,
    "level": {
        "name": "mine",
        "arena": {"xmin": 0, "ymin": 0, "xmax": 1, "ymax": 1},
        "start": {"x": 0.5, "y": 0.5},
        "items": [{"kind": "box", "x": 0.52, "y": 0.5}],
    },
}


MALFORMED = [
    ("{not json", [], "not valid JSON"),
    (b'\xff{"level": "reach-the-star"}', [], "script.json: not UTF-8 text (byte 0xff at position 0)"),
    ("[" * 100_000, [], "script.json: nested too deeply to read"),
    ('{"seed": ' + "9" * 5000 + "}", [], "script.json: holds a number too long to read"),
    ({**SCRIPT, "seed": "one"}, [], "seed: must be an integer"),
    ({**SCRIPT, "level": "castle"}, [], "level: must be"),
    (BAD_LEVEL, [], "level.items[0]: box at (0.52, 0.5), 0.06 x 0.06 m is on the robot's start"),
    ({**SCRIPT, "profile": {"window_s": 5}}, [], "profile.window_s: must lie in 0.05..2 s (got 5)"),
    (
        {**SCRIPT, "timeline": [{"t": 0, "place": {"kind": "target", "x": 3, "y": 0}}]},
        [],
        "timeline[0].place: target at (3, 0)",
    ),
    (SCRIPT, ["--compare", "typical", "sleepy"], "--compare: 'sleepy' is neither a built-in profile"),
    (SCRIPT, ["--compare", "typical", "BAD_PROFILE"], "profile.proprio_delay_s: must lie in 0..3 s (got -1)"),
    (SCRIPT, ["--pace", "0"], "--pace: must be > 0"),
    (SCRIPT, ["--child", "no spaces please"], "--child.code"),
    # a key given twice kept the last one, without a word (review r6 #11)
    ('{"level": "reach-the-star",\n "seed": 1, "seed": 2}', [], 'script.json: the key "seed" is given twice in the object at line 1 column 1'),
]


def play_args(tmp_path, content, extra):
    script = write(tmp_path / "script.json", content)
    bad_profile = write(tmp_path / "bad-profile.json", {"proprio_delay_s": -1})
    extra = [str(bad_profile) if arg == "BAD_PROFILE" else arg for arg in extra]
    return ["play", *extra, str(script), "--out", str(tmp_path / "out")]


@pytest.mark.parametrize("content, extra, named", MALFORMED)
def test_malformed_input_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch, content, extra, named):
    monkeypatch.setenv("BINDBOT_DATABASE_URL", f"sqlite:///{tmp_path / 'records.db'}")
    code, out, err = cli(capsys, *play_args(tmp_path, content, extra))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and named in lines[0], err
    assert out == ""
    assert not (tmp_path / "records.db").exists() and not (tmp_path / "out").exists()


@pytest.mark.parametrize("content, extra, named", [MALFORMED[0], MALFORMED[3]])
def test_malformed_input_in_a_real_process(tmp_path, content, extra, named):
    result = bindbot(*play_args(tmp_path, content, extra), url=f"sqlite:///{tmp_path / 'records.db'}")
    assert result.returncode == 2 and result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and "Traceback" not in result.stderr
    assert not (tmp_path / "records.db").exists()


def test_malformed_script_leaves_an_existing_database_as_it_was(tmp_path, database_url, capsys, monkeypatch):
    monkeypatch.setenv("BINDBOT_DATABASE_URL", database_url)
    good = write(tmp_path / "good.json", {**SCRIPT, "level": "reach-the-star"})
    assert cli(capsys, "play", str(good), "--out", str(tmp_path / "a"))[0] == 0
    store = Store(database_url)
    before = store.export_child("C-0042")
    bad = write(
        tmp_path / "bad.json", {**SCRIPT, "timeline": [{"t": 0, "go": True}, {"t": 1, "remove": {"id": 9}}]}
    )
    code, _, err = cli(capsys, "play", str(bad), "--out", str(tmp_path / "b"))
    assert code == 2 and "timeline[1].remove: no item 9 (items now: 1, 2)" in err
    assert store.export_child("C-0042") == before and len(before["sessions"]) == 1
    store.close()


def test_unreachable_database_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("BINDBOT_DATABASE_URL", "postgresql://nobody:secret@127.0.0.1:1/none")
    code, _, err = cli(
        capsys, "play", str(write(tmp_path / "script.json", SCRIPT)), "--out", str(tmp_path / "out")
    )
    lines = err.strip().splitlines()
    assert (
        code == 1 and len(lines) == 1 and "cannot open the database" in lines[0] and "secret" not in lines[0]
    )


@pytest.mark.parametrize(
    "args, named",
    [
        (["sessions", "show", "99999999999999999999"], "ID"),
        (["sessions", "export", "0"], "ID"),
        (["sessions", "show", "seven"], "ID"),
        (["sessions", "list", "--limit", "-1"], "--limit"),
    ],
)
def test_out_of_range_record_arguments_are_one_line(tmp_path, args, named):
    url = f"sqlite:///{tmp_path / 'records.db'}"
    result = bindbot(*args, url=url)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and "Traceback" not in result.stderr


def test_database_option_states_the_stores_own_default(capsys):
    """The --database help is written out (importing the store would load SQLAlchemy for every
    command), so it must say what game.store.database really falls back to."""
    from game.store.database import DEFAULT_PATH, ENV_URL

    for command in (["serve"], ["therapist", "create"], ["sessions", "list"], ["children", "add"]):
        with pytest.raises(SystemExit):
            main([*command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert f"(default ${ENV_URL} or ./{DEFAULT_PATH})" in out, command


def test_an_export_never_overwrites_unasked_and_writes_whole_or_not_at_all(tmp_path, capsys, monkeypatch):
    """sessions/children export --out FILE: an existing file is refused (before the records are
    read) unless --force; an unwritable place is one line; no temporary file is left behind."""
    url = f"sqlite:///{tmp_path / 'records.db'}"
    monkeypatch.setenv("BINDBOT_DATABASE_URL", url)
    script = write(tmp_path / "script.json", {**SCRIPT, "level": "reach-the-star", "until": "reached"})
    assert cli(capsys, "play", str(script), "--out", str(tmp_path / "play"))[0] == 0
    keep = write(tmp_path / "mine.json", "my own notes")
    for command in (["sessions", "export", "1"], ["children", "export", "C-0042"]):
        code, out, err = cli(capsys, *command, "--out", str(keep))
        assert code == 2 and "exists" in err and "--force" in err and out == "", err
        assert keep.read_text() == "my own notes"
        code, out, err = cli(capsys, *command, "--out", str(keep), "--force")
        assert code == 0 and json.loads(keep.read_text())  # replaced, whole
        keep.write_text("my own notes")
        for bad in (tmp_path / "mine.json" / "under-a-file.json", Path("/proc/no-such/x.json")):
            code, _, err = cli(capsys, *command, "--out", str(bad))
            assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("bindbot: error: --out:"), err
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".mine.json.")]  # no temporary left


def test_serve_with_an_unusable_database_is_one_line_before_any_banner(tmp_path):
    result = bindbot("serve", "--port", "0", "--viser-port", "0", "--database", "nosuch://x", url="sqlite://")
    assert result.returncode == 1 and result.stdout == "", result.stdout
    assert result.stderr.strip().splitlines() == ["bindbot: error: cannot open the database nosuch://x: Can't load plugin: sqlalchemy.dialects:nosuch"]


def test_sessions_list_selects_each_state_abandoned_included(database_url, capsys, monkeypatch):
    """A live session nobody played ends as abandoned (docs/web.md); the list can select it."""
    from game.levels import builtin_level
    from game.profiles import BUILTIN_PROFILES
    from game.session import PlaySession
    from game.store import Store

    store = Store(database_url)
    level, profile = builtin_level("reach-the-star"), BUILTIN_PROFILES["typical"]
    ids = {}
    for why in ("ended", "abandoned"):
        recorder = store.start_session(level, profile, 1)
        PlaySession(level, profile, 1, recorder=recorder).close(why)
        ids[why] = recorder.session_id
    monkeypatch.setenv("BINDBOT_DATABASE_URL", database_url)
    for state, wanted in (("abandoned", [ids["abandoned"]]), ("finished", [ids["ended"]]), ("interrupted", [])):
        code, text, _ = cli(capsys, "sessions", "list", "--state", state, "--json")
        assert code == 0 and [row["id"] for row in json.loads(text)] == wanted, (state, text)


def test_a_write_on_a_read_only_store_is_one_line_not_a_traceback(tmp_path, monkeypatch, capsys):
    url = f"sqlite:///{tmp_path / 'r.db'}"
    assert cli(capsys, "children", "add", "C-0001", "--database", url)[0] == 0
    faults = tmp_path / "faults.json"
    faults.write_text('{"read_only": true}')
    monkeypatch.setenv("BINDBOT_STORE_FAULTS", str(faults))
    code, _, err = cli(capsys, "children", "add", "C-0002", "--database", url)
    assert code == 1 and err.strip().startswith("bindbot: error: the records are unavailable (read-only): the database is read-only"), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    pw = tmp_path / "pw"
    pw.write_text("a long enough password\n")
    code, _, err = cli(capsys, "therapist", "create", "zed", "--password-file", str(pw), "--database", url)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "read-only" in err, err
