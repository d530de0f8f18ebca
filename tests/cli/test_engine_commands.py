"""The command line as a user meets it: real subprocesses, exit codes, one-line errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def bindbot(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


SPEC = {
    "size": 100,
    "tau": 25,
    "h": -8,
    "dt": 25,
    "circular": True,
    "output": {"type": "sigmoid", "beta": 100},
    "kernel": {"type": "gauss", "sigma": 3, "amplitude": 8, "global": 0.0},
    "stimuli": [{"position": 50, "sigma": 5, "amplitude": 12}],
    "phases": [{"steps": 500}, {"steps": 500, "stimuli": False}],
}


def test_field_run_one_spec_and_a_list(tmp_path):
    one = tmp_path / "one.json"
    one.write_text(json.dumps(SPEC))
    result = bindbot("field", "run", str(one))
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert len(out["profiles"]) == 2 and len(out["profiles"][0]) == 100
    assert max(out["profiles"][0]) > 0 and out["profiles"][0].index(max(out["profiles"][0])) == 49
    assert max(out["profiles"][1]) < 0  # no memory: the peak decays once the stimulus is off

    many = tmp_path / "many.json"
    weak = {**SPEC, "stimuli": [{"position": 20, "sigma": 5, "amplitude": 4}]}
    many.write_text(json.dumps([SPEC, weak, {**SPEC, "output": {"type": "heaviside"}}]))
    result = bindbot("field", "run", str(many))
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert isinstance(out, list) and len(out) == 3
    assert out[0] == json.loads(bindbot("field", "run", str(one)).stdout)  # batching changes nothing
    assert max(out[1]["profiles"][0]) < 0


@pytest.mark.parametrize(
    "change, named",
    [
        ({"tau": -1}, "spec.tau"),
        ({"size": "big"}, "spec.size"),
        ({"kernel": {"type": "gauss", "sigma": 0, "amplitude": 8}}, "spec.kernel.sigma"),
        ({"kernel": {"type": "gauss", "sigma": 1e308, "amplitude": 8}}, "spec.kernel.sigma: must be 100000 or less"),
        ({"kernel": {"type": "donut"}}, "spec.kernel"),
        ({"output": {"type": "sigmoid", "beta": -2}}, "spec.output.beta"),
        ({"stimuli": [{"position": 150, "sigma": 5, "amplitude": 1}]}, "spec.stimuli[0].position"),
        ({"phases": [{"steps": 6_000_000}, {"steps": 6_000_000}]}, "spec.phases: at most 10,000,000 steps in all"),
        ({"stimuli": [{"position": 50, "sigma": 5, "amplitude": 1e308}], "h": 1e308}, "activation is no longer finite"),
        ({"phases": []}, "spec.phases"),
        ({"phases": [{"steps": -5}]}, "spec.phases[0].steps"),
        ({"dt": 50}, "spec.dt"),
        ({"colour": "red"}, "spec.colour"),
        ({"noise": 1.0, "seed": -1}, "spec.seed"),
    ],
)
def test_bad_spec_gets_one_line_naming_the_field(tmp_path, change, named):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({**SPEC, **change}))
    result = bindbot("field", "run", str(path))
    assert result.returncode != 0
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert named in lines[0]
    assert "Traceback" not in result.stderr


def test_a_list_too_large_in_all_is_refused_before_it_runs(tmp_path):
    """Each spec may be the largest, but not sixteen of them (dense 0.8 GB matrices each)."""
    path = tmp_path / "big.json"
    path.write_text(json.dumps([{**SPEC, "size": 10_000, "stimuli": []}] * 2))
    result = bindbot("field", "run", str(path))
    assert result.returncode == 2 and "sizes squared add up to 200,000,000" in result.stderr and result.stdout == ""


def test_bad_spec_in_a_list_names_its_index(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps([SPEC, {**SPEC, "h": "low"}]))
    result = bindbot("field", "run", str(path))
    assert result.returncode != 0 and "spec[1].h" in result.stderr


@pytest.mark.parametrize("content, named", [("{not json", "not valid JSON"), (None, "cannot read"), ("[]", "empty"), ("7", "spec"),
                                            # a key given twice kept the last one, without a word (review r6 #11)
                                            ('{"size": 100,\n "size": 50}', 'spec.json: the key "size" is given twice in the object at line 1 column 1')])
def test_unreadable_spec_file(tmp_path, content, named):
    path = tmp_path / "spec.json"
    if content is not None:
        path.write_text(content)
    result = bindbot("field", "run", str(path))
    assert result.returncode != 0 and named in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_run_reaches_target_and_writes_json_and_png(tmp_path):
    out = tmp_path / "run"
    result = bindbot("run", "--target", "0.55", "0.45", "--seed", "2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["reached"] is True and record["collisions"] == 0
    assert record["time_to_target_s"] == pytest.approx(record["events"][-1]["t"])
    assert record["events"][-1]["type"] == "reached"
    rows = record["trajectory"]["rows"]
    assert rows[0][:3] == [0.0, 0.0, 0.0]
    assert abs(rows[-1][1] - 0.55) < 0.08 and abs(rows[-1][2] - 0.45) < 0.08
    png = (out / "run.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_run_avoids_obstacle_without_delay_and_bumps_with_proprio_delay(tmp_path):
    layout = ["--start", "0", "0", "45", "--target", "0.6", "0.6", "--obstacle", "0.37", "0.29", "0.06", "0.06", "--seed", "1"]
    clean = bindbot("run", *layout, "--out", str(tmp_path / "a"))
    assert clean.returncode == 0, clean.stderr
    record = json.loads((tmp_path / "a" / "run.json").read_text())
    assert record["reached"] and record["collisions"] == 0
    late = bindbot("run", *layout, "--proprio-delay", "1.0", "--out", str(tmp_path / "b"))
    assert late.returncode == 0, late.stderr
    assert json.loads((tmp_path / "b" / "run.json").read_text())["collisions"] >= 1


@pytest.mark.parametrize(
    "args, named",
    [
        (["--target", "0.5", "0.5", "--visual-delay", "-1"], "--visual-delay"),
        (["--target", "0.5", "0.5", "--window", "9"], "--window"),
        (["--target", "0.5", "0.5", "--obstacle", "0", "0", "0.1", "0.1"], "--obstacle"),
        (["--target", "0.5", "0.5", "--obstacle", "0.3", "0.3", "0", "0.1"], "--obstacle"),
        (["--target", "0.5", "nan"], "--target"),
        (["--target", "0.5"], "--target"),
        (["--target", "0.5", "0.5", "--duration", "0"], "--duration"),
        (["--target", "0.5", "0.5", "--seed", "-1"], "--seed"),
        (["--target", "0", "0"], "--target: (0, 0) is on the robot's start"),
        (["--target", "1e300", "0"], "--target: (1e+300, 0) is more than 5 m from the origin"),
        (["--target", "4", "4"], "--target: (4, 4) is more than 5 m from the origin"),  # 5.66 m: a distance, not a square
        (["--target", "0.5", "0", "--start", "7", "0", "0"], "--start: (7, 0) is more than 5 m"),
        # the heading has a range, as a level's start (review r6 #20): 1e308 was taken
        (["--target", "0.5", "0", "--start", "0", "0", "1e308"], "--start: HEADING_DEG must lie in -360..360 deg, got 1e+308"),
        (["--target", "0.5", "0", "--start", "0", "0", "-360.5"], "--start: HEADING_DEG must lie in -360..360 deg, got -360.5"),
        (["--target", "0.5", "0", *["--obstacle", "0.3", "0.3", "0.05", "0.05"] * 31], "--obstacle: at most 30, got 31"),
    ],
)
def test_run_bad_arguments(tmp_path, args, named):
    out = tmp_path / "out"
    result = bindbot("run", *args, "--out", str(out))
    assert result.returncode == 2
    assert named in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_options_that_do_not_apply_are_refused():
    for args, named in ((["bench", "--sessions", "5"], "--sessions: only with --server"),
                        (["experiment", "response-time", "--count", "5", "--out", "x"], "--count: only for seeds")):
        result = bindbot(*args)
        assert result.returncode == 2 and named in result.stderr, result.stderr


def test_serve_names_a_bad_host_not_the_port():
    result = bindbot("serve", "--host", "999.1.1.1", "--port", "18111", "--viser-port", "0")
    assert result.returncode == 2 and result.stderr.startswith("bindbot: error: --host: '999.1.1.1'"), result.stderr


def test_bench_prints_the_four_figures():
    result = bindbot("bench", "--json")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert set(figures) >= {"field_step_us", "batched_field_steps_per_s", "crossval_suite_s", "closed_loop_realtime_factor"}
    assert all(value > 0 for value in figures.values())


def test_a_killed_experiment_leaves_the_last_complete_run_and_the_next_run_tidies_up(tmp_path):
    """experiment all into a folder that holds an earlier run, SIGKILLed part-way: the folder
    still holds only the earlier run (nothing of the killed one mixed in); the next run clears
    the killed run's hidden folder and its files replace the old ones whole."""
    import signal
    import time

    out = tmp_path / "results"
    out.mkdir()
    for name in ("report.md", "response-time.json", "obstacle.json"):
        (out / name).write_text("the earlier run")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-m", "app.cli", "experiment", "all", "--trials", "2", "--out", str(out)],
                             env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not any(p.is_file() for p in out.glob(".bindbot-partial-*/*")):  # the killed run made something
            assert child.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    visible = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert visible == ["obstacle.json", "report.md", "response-time.json"]
    assert all((out / name).read_text() == "the earlier run" for name in visible)

    result = bindbot("experiment", "response-time", "--trials", "2", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert not list(out.glob(".bindbot-partial-*"))  # the killed run's hidden folder is gone
    assert json.loads((out / "response-time.json").read_text())["delays_s"]
    assert (out / "response-time.png").read_bytes()[:4] == b"\x89PNG"
    assert not (out / "report.md").exists()  # it described files this run rewrote: gone with them


def test_a_refused_command_leaves_no_folder_behind(tmp_path):
    for args in (["experiment", "seeds", "--count", "0"], ["experiment", "robustness", "--workers", "0"],
                 ["experiment", "response-time", "--scheduler", "tcp://127.0.0.1:1"],
                 ["sessions", "replay", "999", "--database", f"sqlite:///{tmp_path / 'r.db'}"],
                 ["sessions", "summary", "999", "--database", f"sqlite:///{tmp_path / 'r.db'}"]):
        result = bindbot(*args, "--out", str(tmp_path / "out"))
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, (args, result.stderr)
        assert not (tmp_path / "out").exists(), args


def test_seeds_rerun_with_other_trials_does_not_reuse_the_earlier_parts(tmp_path):
    """A rerun into the same folder took every part of an earlier run with another --trials as
    its own (1.2 s, and the earlier run's findings under "default trials")."""
    out = tmp_path / "seeds"
    first = bindbot("experiment", "seeds", "--count", "1", "--trials", "2", "--workers", "1", "--out", str(out))
    assert first.returncode == 0, first.stderr
    parts = sorted((out / "seeds-parts").glob("job-*.json"))
    made = {p.name: p.stat().st_mtime_ns for p in parts}
    second = bindbot("experiment", "seeds", "--count", "1", "--trials", "3", "--workers", "1", "--out", str(out))
    assert second.returncode == 0, second.stderr
    assert "held the parts of another run (bindbot-seeds-1-2" in second.stderr
    assert all(p.stat().st_mtime_ns != made[p.name] for p in (out / "seeds-parts").glob("job-*.json"))  # each made again
    assert json.loads((out / "seeds.json").read_text())["trials"] == 3
    again = bindbot("experiment", "seeds", "--count", "1", "--trials", "3", "--workers", "1", "--out", str(out))
    assert again.returncode == 0 and "another run" not in again.stderr  # its own parts: taken


def test_experiment_seed_has_the_range_run_and_sweep_have(tmp_path):
    result = bindbot("experiment", "response-time", "--seed", str(2**32), "--out", str(tmp_path / "out"))
    assert result.returncode == 2 and "--seed: must lie in 0..4294967295" in result.stderr and not (tmp_path / "out").exists()

def test_a_single_experiment_removes_the_controls_of_an_all_report_it_makes_stale(tmp_path):
    """Review r6 #18: a single experiment into a folder holding an `experiment all` report
    removed report.md and report.json but left the old run's controls/*.json beside the new
    results; controls/ goes with the report it belongs to."""
    out = tmp_path / "results"
    (out / "controls").mkdir(parents=True)
    for name in ("report.md", "report.json", "controls/response-time.no-delay.json", "controls/obstacle.label-swap.json"):
        (out / name).write_text("the earlier 'all' run")
    result = bindbot("experiment", "response-time", "--trials", "1", "--out", str(out))
    assert result.returncode == 0, result.stderr
    visible = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert visible == ["response-time.json", "response-time.png"], visible


def test_seeds_refused_by_its_scheduler_keeps_the_earlier_parts_and_damaged_parts_run_again(tmp_path):
    """Another run's parts were removed before the cluster answered (a refused run destroyed a
    resume's work), a refused run into a new DIR left seeds-parts/run.json, and a damaged or
    copied part was a traceback or taken as its job's."""
    out = tmp_path / "seeds"
    assert bindbot("experiment", "seeds", "--count", "1", "--trials", "2", "--workers", "1", "--out", str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in (out / "seeds-parts").iterdir()}
    refused = bindbot("experiment", "seeds", "--count", "1", "--trials", "3", "--scheduler", "tcp://127.0.0.1:1", "--out", str(out))
    assert refused.returncode == 2 and {p.name: p.read_bytes() for p in (out / "seeds-parts").iterdir()} == before
    new = tmp_path / "new"
    assert bindbot("experiment", "seeds", "--count", "1", "--scheduler", "tcp://127.0.0.1:1", "--out", str(new)).returncode == 2
    assert not new.exists()
    reference = json.loads((out / "seeds.json").read_text())["findings"]
    parts = out / "seeds-parts"
    (parts / "job-00001.json").write_bytes((parts / "job-00001.json").read_bytes()[:40])  # truncated
    (parts / "job-00003.json").write_bytes((parts / "job-00002.json").read_bytes())  # another job's, under its name
    again = bindbot("experiment", "seeds", "--count", "1", "--trials", "2", "--workers", "1", "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "job-00001.json cannot be read" in again.stderr and "job-00003.json is another job's" in again.stderr
    assert json.loads((out / "seeds.json").read_text())["findings"] == reference
