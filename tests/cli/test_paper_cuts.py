"""The command-line paper cuts a new user found, each in a real subprocess: no password on
stdin, an --out that cannot be made (before anything is recorded), a closed pipe, a busy port,
--version, `children list` as a table or --json, and the docs' script examples with --compare."""

from __future__ import annotations

import json
import math
import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def bindbot(*args: str, url: str, stdin: str | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "BINDBOT_DATABASE_URL": url}
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, env=env, input=stdin, timeout=timeout, cwd=ROOT)


def one_line_error(result: subprocess.CompletedProcess, *words: str) -> None:
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert len(lines) == 1 and lines[0].startswith("bindbot: error: "), result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


@pytest.fixture
def url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'cuts.db'}"


def test_therapist_create_without_a_password_on_stdin_is_one_line(url):
    one_line_error(bindbot("therapist", "create", "zed", stdin="", url=url), "no password given")
    piped = bindbot("therapist", "create", "zed", stdin="a long enough password\n", url=url)
    assert piped.returncode == 0 and "created" in piped.stdout, piped.stderr


@pytest.fixture
def blocked(tmp_path) -> Path:
    """An --out whose parent is a file: it cannot be made."""
    (tmp_path / "a-file").write_text("x")
    return tmp_path / "a-file" / "out"


def test_an_out_that_cannot_be_made_is_one_line_before_anything_runs_or_is_recorded(url, blocked, tmp_path):
    script = tmp_path / "s.json"
    script.write_text(json.dumps({"level": "reach-the-star", "timeline": [{"t": 0, "go": True}], "until": "reached"}))
    for args in (
        ("run", "--target", "0.5", "0.2", "--duration", "1", "--out", str(blocked)),
        ("experiment", "grasp-targets", "--out", str(blocked)),
        ("play", str(script), "--out", str(blocked)),
        ("play", "--compare", "typical", "proprio-delayed", str(script), "--out", str(blocked)),
    ):
        one_line_error(bindbot(*args, url=url), "--out", "a-file")
    listed = bindbot("sessions", "list", "--json", url=url)
    assert json.loads(listed.stdout) == []  # play recorded nothing
    played = bindbot("play", str(script), "--out", str(tmp_path / "ok"), url=url)
    assert played.returncode == 0, played.stderr
    session_id = json.loads(played.stdout)["session_id"]
    one_line_error(bindbot("sessions", "replay", str(session_id), "--out", str(blocked), url=url), "--out")


def test_a_closed_pipe_ends_quietly(url):
    for k in range(3):
        assert bindbot("children", "add", f"C-{k}", "--nickname", f"N{k}", url=url).returncode == 0
    env = {**os.environ, "PYTHONPATH": str(ROOT), "BINDBOT_DATABASE_URL": url}
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "children", "list", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=ROOT)
    process.stdout.close()  # `| head -0`: the reader is gone before anything is written
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 141, (process.returncode, stderr)
    assert stderr == b"", stderr


def test_a_busy_port_is_one_line_with_the_real_port(url):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = bindbot("serve", "--port", str(port), "--viser-port", "0", url=url, timeout=60)
        one_line_error(result, "--port", f"127.0.0.1:{port}")
        assert "therapist page" not in result.stdout  # no banner for a server that is not there
        viser = bindbot("serve", "--port", "0", "--viser-port", str(port), url=url, timeout=60)
        one_line_error(viser, "--viser-port", f"127.0.0.1:{port}")


def test_version(url):
    result = bindbot("--version", url=url)
    assert result.returncode == 0 and re.fullmatch(r"bindbot \S+\n", result.stdout), result.stdout


def test_children_list_is_a_table_and_takes_json_like_sessions_list(url):
    assert bindbot("children", "add", "C-0042", "--nickname", "Sky", url=url).returncode == 0
    table = bindbot("children", "list", url=url).stdout.splitlines()
    assert table[0].split() == ["code", "nickname", "sessions", "created_at"] and table[1].split()[:3] == ["C-0042", "Sky", "0"]
    rows = json.loads(bindbot("children", "list", "--json", url=url).stdout)
    assert rows[0]["code"] == "C-0042"
    sessions = bindbot("sessions", "list", url=url).stdout.splitlines()
    assert sessions[0].split()[0] == "id"  # the same shape of answer for both


def _json_blocks(path: Path) -> list[dict]:
    return [json.loads(block) for block in re.findall(r"```json\n(.*?)```", path.read_text(), re.S)]


def test_the_script_examples_of_docs_game_md_run_as_documented(url, tmp_path):
    scripts = [block for block in _json_blocks(ROOT / "docs" / "game.md") if "timeline" in block]
    assert len(scripts) == 2, scripts
    with_tune, for_compare = scripts
    for name, script in (("tune", with_tune), ("compare", for_compare)):
        (tmp_path / f"{name}.json").write_text(json.dumps(script))
    assert bindbot("play", str(tmp_path / "tune.json"), "--out", str(tmp_path / "a"), url=url).returncode == 0
    refused = bindbot("play", "--compare", "typical", "proprio-delayed", str(tmp_path / "tune.json"), "--out", str(tmp_path / "b"), url=url)
    one_line_error(refused, "timeline[2].tune")  # as the page says
    compared = bindbot("play", "--compare", "typical", "proprio-delayed", str(tmp_path / "compare.json"), "--out", str(tmp_path / "c"), url=url)
    assert compared.returncode == 0, compared.stderr
    assert len(json.loads(compared.stdout)["session_ids"]) == 2


def test_too_few_trials_for_a_standard_deviation_is_one_line_before_anything_runs(tmp_path, url):
    """reach-integration reports standard deviations: one localisation per condition has none
    (it used to end in a matplotlib traceback after the runs); `all` includes it."""
    for name in ("reach-integration", "all"):
        out = tmp_path / name
        one_line_error(bindbot("experiment", name, "--trials", "1", "--out", str(out), url=url), "--trials", "reach-integration", "at least 2")
        assert not out.exists()
    from engine.experiments import reach_integration

    with pytest.raises(ValueError, match="at least 2"):
        reach_integration.run(trials=1)


def test_too_few_localisations_for_an_interval_reproduce_nothing():
    """`--trials 2` runs (the smallest a standard deviation allows), but a bootstrap of two
    localisations is one value or none: an outside review saw a "95 % CI" of zero width and the
    ellipse findings "reproduced" on 7 of 8 seeds. Below MIN_INTERVAL_N there is no interval, so no
    finding is reproduced; from it on, intervals come back."""
    from engine.experiments import reach_integration

    small = reach_integration.findings(reach_integration.run(trials=2, seed=1))
    assert {f.verdict for f in small} == {"not reproduced"}
    assert all(f.statistic.low is None or math.isnan(f.statistic.low) for f in small)
    enough = reach_integration.findings(reach_integration.run(trials=reach_integration.MIN_INTERVAL_N, seed=1))
    assert all(not math.isnan(f.statistic.low) and f.statistic.low < f.statistic.high for f in enough)
