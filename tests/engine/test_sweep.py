"""Parameter sweeps on a real Dask scheduler: a LocalCluster of worker processes over TCP on
loopback, an outside `dask scheduler` / `dask worker` pair, kill-and-resume, a worker killed
mid-sweep, and bad sweep files."""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pyarrow.parquet as pq
import pytest

from engine.sweep import SweepError, parse_sweep, run_sweep
from engine.sweep.runner import cluster
from engine.sweep.spec import trial_seed

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
# small and quick: Fig. 8's layout, 2 x 2 delays, 4 seeds, 6 s trials (most end by the time limit)
SMALL = {
    "scenario": {"experiment": "obstacle"},
    "grid": {"visual_delay_s": [0.0, 1.0], "proprio_delay_s": [0.0, 1.0]},
    "seeds": 4,
    "seed": 3,
    "duration_s": 6.0,
    "trials_per_task": 2,
}


def table(out: Path):
    return pq.read_table(out / "trials.parquet")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small sweep on one local worker: what every other way of running it must equal."""
    out = tmp_path_factory.mktemp("reference") / "sweep"
    result = run_sweep(parse_sweep(SMALL), out, workers=1)
    assert result.trials == 16 and result.cells == 4 and result.tasks == 8
    return table(out)


def test_the_table_is_tidy_and_complete(reference, tmp_path):
    assert reference.num_rows == 16
    names = reference.column_names
    assert names[:2] == ["visual_delay_s", "proprio_delay_s"]  # a column per grid parameter, by its name
    assert {"seed", "reached", "collisions", "time_to_target_s", "response_time_s"} <= set(names)
    rows = reference.to_pylist()
    assert [(r["cell"], r["replicate"]) for r in rows] == [(c, k) for c in range(4) for k in range(4)]
    assert all(r["seed"] == trial_seed(3, r["cell"], r["replicate"]) for r in rows)
    assert all(r["time_to_target_s"] is None for r in rows if not r["reached"])
    # a proprioceptive delay of 1 s: the robot hits the block (as in the experiment)
    assert all(r["collisions"] > 0 for r in rows if r["proprio_delay_s"] == 1.0 and r["visual_delay_s"] == 0.0)


def test_local_cluster_has_two_worker_processes_over_tcp_on_loopback():
    with cluster(None, 2) as (client, where, n):
        workers = client.scheduler_info()["workers"]
        assert n == 2 and len(workers) == 2 and "LocalCluster of 2 worker processes" in where
        assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
        pids = set(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids  # separate processes


def test_two_workers_give_the_same_table_as_one(reference, tmp_path):
    run_sweep(parse_sweep(SMALL), tmp_path / "two", workers=2)
    assert table(tmp_path / "two").equals(reference)
    cells = (tmp_path / "two" / "cells.csv").read_text().splitlines()
    assert len(cells) == 5 and "collided_rate_low" in cells[0]
    for picture in ("collision_rate.png", "reach_rate.png"):
        assert (tmp_path / "two" / picture).read_bytes()[:4] == b"\x89PNG"
    report = (tmp_path / "two" / "sweep.md").read_text()
    assert "16 trials" in report and "LocalCluster of 2 worker processes" in report


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# this checkout's code, whichever checkout the installed bindbot script points at
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
CLI = [sys.executable, "-m", "app.cli"]


def bindbot(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300, cwd=ROOT, env=ENV, **kwargs)


def test_an_outside_dask_scheduler_and_worker(reference, tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen(
        [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    worker = subprocess.Popen(
        [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard", "--nworkers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    try:
        sweep_file = tmp_path / "small.json"
        sweep_file.write_text(json.dumps(SMALL))
        result = bindbot("sweep", str(sweep_file), "--out", str(tmp_path / "remote"), "--scheduler", address)
        assert result.returncode == 0, result.stderr
        assert f"the Dask scheduler at {address}" in result.stdout
        assert table(tmp_path / "remote").equals(reference)
    finally:
        for process in (worker, scheduler):
            process.terminate()
        for process in (worker, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_killed_and_resumed_equals_uninterrupted(tmp_path):
    spec = {**SMALL, "seeds": 12, "trials_per_task": 1, "duration_s": 12.0}  # 48 tasks
    reference_out = tmp_path / "whole"
    run_sweep(parse_sweep(spec), reference_out, workers=2)
    sweep_file = tmp_path / "sweep.json"
    sweep_file.write_text(json.dumps(spec))
    out = tmp_path / "killed"
    process = subprocess.Popen(
        [*CLI, "sweep", str(sweep_file), "--out", str(out), "--workers", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own process group: the kill takes the workers too
        cwd=ROOT,
        env=ENV,
    )
    parts = out / "parts"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(parts.glob("task-*.parquet")) if parts.exists() else []) < 4:
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=20)
    written = len(list(parts.glob("task-*.parquet")))
    assert 4 <= written < 48, f"{written} parts at the kill"
    assert not (out / "trials.parquet").exists()
    resumed = bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "2")
    assert resumed.returncode == 0, resumed.stderr
    run = int(resumed.stdout.split(" of 48 tasks")[0].rsplit(" ", 1)[1])
    assert run == 48 - written  # only what was not written
    assert table(out).equals(table(reference_out))


def test_a_worker_killed_mid_sweep_leaves_a_complete_table(reference, tmp_path):
    killed = []

    def kill_a_worker(task_index: int) -> None:
        if killed:
            return
        # the LocalCluster's worker processes: multiprocessing children of this one
        workers = [p for p in psutil.Process().children() if "spawn_main" in " ".join(p.cmdline())]
        assert workers, "no worker process found"
        workers[0].send_signal(signal.SIGKILL)
        killed.append(workers[0].pid)

    spec = parse_sweep({**SMALL, "trials_per_task": 1})
    result = run_sweep(spec, tmp_path / "survivor", workers=2, on_task_done=kill_a_worker)
    assert killed and result.trials == 16
    survived = table(tmp_path / "survivor")
    keys = list(zip(survived.column("cell").to_pylist(), survived.column("replicate").to_pylist()))
    assert len(keys) == len(set(keys)) == 16  # complete, no duplicates
    assert survived.equals(reference)


def test_a_sweep_refuses_to_overwrite_or_resume_the_wrong_one(tmp_path):
    out = tmp_path / "sweep"
    run_sweep(parse_sweep(SMALL), out, workers=1)
    with pytest.raises(SweepError, match="already holds a sweep"):
        run_sweep(parse_sweep(SMALL), out, workers=1)
    with pytest.raises(SweepError, match="different sweep"):
        run_sweep(parse_sweep({**SMALL, "seed": 4}), out, workers=1, resume=True)
    finished = run_sweep(parse_sweep(SMALL), out, workers=1, resume=True)
    assert finished.tasks_run == 0  # everything was on disk


@pytest.mark.parametrize(
    "content, named",
    [
        # what follows the file's name: the exact path in the file, then the message
        ("{not json", ": not valid JSON"),
        ({**SMALL, "grid": {"visual_delay_s": [0.0, 9.0]}}, ".grid.visual_delay_s[1]: must lie in 0..3 s, got 9.0"),
        ({**SMALL, "grid": {"cues.visual.width_deg": {"from": -1, "to": 1, "steps": 3}}}, ".grid.cues.visual.width_deg.from: must lie in 0.1..180 deg, got -1.0"),
        # every grid value against its declaration (engine/params.py), before anything runs: these
        # ran, and failed inside the workers after sweep.json and parts/ were written (mass -1 in
        # pymunk's C code, killing the workers)
        ({**SMALL, "grid": {"robot.mass": [-1.0]}}, ".grid.robot.mass[0]: must lie in 0.001..100 kg, got -1.0"),
        ({**SMALL, "grid": {"robot.wheel_radius": [0.02, 0]}}, ".grid.robot.wheel_radius[1]: must lie in 0.001..0.5 m, got 0.0"),
        ({**SMALL, "grid": {"robot.encoder_steps_per_rev": [0]}}, ".grid.robot.encoder_steps_per_rev[0]: must be a whole number in 1..100000, got 0.0"),
        ({**SMALL, "grid": {"noise.ir_failure_prob": [5]}}, ".grid.noise.ir_failure_prob[0]: must lie in 0..1, got 5.0"),
        ({**SMALL, "grid": {"noise.camera_failure_prob": {"from": 0, "to": 2, "steps": 3}}}, ".grid.noise.camera_failure_prob.to: must lie in 0..1, got 2.0"),
        # values that scale the work have a bound: dt 1e-7 kept the pre-run check busy for ever, dt
        # 1e-5 made every trial ~2000 times as long
        ({**SMALL, "grid": {"dt": [0.02, 1e-7]}}, ".grid.dt[1]: must lie in 0.001..0.1 s, got 1e-07"),
        ({**SMALL, "grid": {"dt": {"from": 1e-5, "to": 0.02, "steps": 2}}}, ".grid.dt.from: must lie in 0.001..0.1 s, got 1e-05"),
        ({**SMALL, "grid": {"field.tau_s": [0.1, 1000.0]}}, ".grid.field.tau_s[1]: must lie in 0.001..1 s, got 1000.0"),
        # a trial's time limit: the grid had no cap, the top-level one 3600 s
        ({**SMALL, "grid": {"duration_s": [5.0, 1e9]}}, ".grid.duration_s[1]: must lie in 0.001..3600 s, got 1000000000.0"),
        ({**SMALL, "duration_s": 3601}, ".duration_s: must be 3600 or less"),
        ({**SMALL, "duration_s": 0}, ".duration_s: must be 0.001 or more"),
        # integer parameters take whole numbers only: 36.7 ran as 36 and was recorded as 36.7, and
        # 0.5 was refused as "got 0"
        ({**SMALL, "grid": {"field.size": [36, 36.7]}}, ".grid.field.size[1]: must be a whole number in 2..720, got 36.7"),
        ({**SMALL, "grid": {"field.size": [0.5]}}, ".grid.field.size[0]: must be a whole number in 2..720, got 0.5"),
        ({**SMALL, "grid": {"field.size": {"from": 30, "to": 36, "steps": 5}}}, ".grid.field.size (value 31.5): must be a whole number in 2..720, got 31.5"),
        ({**SMALL, "grid": {"robot.encoder_steps_per_rev": [999.5]}}, ".grid.robot.encoder_steps_per_rev[0]: must be a whole number in 1..100000, got 999.5"),
        # in range, but a trial the model refuses: built as the run builds it
        ({**SMALL, "grid": {"cues.visual.amplitude": [4.0, 0.0]}}, ".grid.cues.visual.amplitude[1]: cues: two agreeing cues form no peak"),
        ({**SMALL, "grid": {"field.h": {"from": -100, "to": -5, "steps": 2}}}, ".grid.field.h (value -100): cues: two agreeing cues form no peak"),
        # each value fine, a cell not
        ({**SMALL, "grid": {"dt": [0.01, 0.05], "field.tau_s": [0.04, 0.1]}}, ".grid: the cell dt = 0.05, field.tau_s = 0.04: dt: must be smaller than the field's tau"),
        ({**SMALL, "grid": {"cues.nonsense": [1.0]}}, ".grid.cues.nonsense: not a parameter of the model"),
        # numbers only: "0.1" ran as 0.1, and true was refused as "got 1.0"
        ({**SMALL, "grid": {"visual_delay_s": ["0.1"]}}, ".grid.visual_delay_s[0]: must be a number (got '0.1')"),
        ({**SMALL, "grid": {"field.size": [True]}}, ".grid.field.size[0]: must be a number (got True)"),
        ({**SMALL, "grid": {"window_s": {"from": 0.1, "to": 0.5, "steps": 1}}}, ".grid.window_s.steps: must be 2 or more"),
        ({**SMALL, "scenario": {"experiment": "heading"}}, ".scenario.experiment: must be 'obstacle' or 'validation'"),
        ({**SMALL, "scenario": {"experiment": "obstacle", "target_deg": 30}}, ".scenario.target_deg: only the validation layout"),
        ({**SMALL, "scenario": {"experiment": "validation", "target_deg": 400}}, ".scenario.target_deg: must be 180 or less"),
        ({**SMALL, "scenario": {"level": "no-such-level"}}, ".scenario.level: unknown level 'no-such-level'"),
        ({**SMALL, "scenario": {"experiment": "obstacle", "level": "free-play"}}, ".scenario: give exactly one of"),
        # the arm's level ran the e-puck on its table, without a word
        ({**SMALL, "scenario": {"level": "grasp-the-toy"}}, ".scenario.level: 'grasp-the-toy' is a level for the arm (body: arm); a sweep runs the e-puck"),
        ({**SMALL, "scenario": {"scene": {"target": [0.5, 0.5], "obstacles": [[0.0, 0.0, 0.1, 0.1]]}}}, ".scenario.scene.obstacles[0]: overlaps the start"),
        ({**SMALL, "scenario": {"scene": {"target": [0.6, 0.6], "obstacles": [[1, 1, 0.1, 0.1], [0.3, 0.3, 0, 0.1]]}}}, ".scenario.scene.obstacles[1]: width and height"),
        ({**SMALL, "scenario": {"scene": {"start": [0, 0, 0]}}}, ".scenario.scene.target: is required"),
        ({**SMALL, "seeds": 0}, ".seeds: must be 1 or more"),
        # numbers only, as the grid's values (review r6 #10): true ran 1 s trials, "5" 5 s ones,
        # and a target at true was "1 degrees"
        ({**SMALL, "duration_s": True}, ".duration_s: must be a number (got True)"),
        ({**SMALL, "duration_s": "5"}, ".duration_s: must be a number (got '5')"),
        ({**SMALL, "scenario": {"experiment": "validation", "target_deg": True}}, ".scenario.target_deg: must be a number (got True)"),
        ({**SMALL, "scenario": {"experiment": "validation", "target_deg": "165"}}, ".scenario.target_deg: must be a number (got '165')"),
        # each value one cell (review r6 #11): duplicates gave cells.csv rows of the same value
        ({**SMALL, "grid": {"proprio_delay_s": [0.5, 0.5]}}, ".grid.proprio_delay_s[1]: 0.5 is given twice (also at [0]); each value is one cell"),
        ({**SMALL, "grid": {"visual_delay_s": [0, 1, 0.0]}}, ".grid.visual_delay_s[2]: 0 is given twice (also at [0]); each value is one cell"),
        ({**SMALL, "grid": {"proprio_delay_s": {"from": 0.5, "to": 0.5, "steps": 3}}},
         ".grid.proprio_delay_s: from 0.5 to 0.5 in 3 steps gives 0.5 more than once; each value is one cell"),
        ('{"scenario": {"experiment": "obstacle"}, "grid": {"visual_delay_s": [0.0]}, "seeds": 2, "seeds": 3}',
         ': the key "seeds" is given twice in the object at line 1 column 1'),
        ('{"scenario": {"experiment": "obstacle"},\n "grid": {"visual_delay_s": [0.0], "visual_delay_s": [1.0]}, "seeds": 2}',
         ': the key "visual_delay_s" is given twice in the object at line 2 column 10'),
        # the start heading has a range, as a level's (review r6 #20): 1e308 was taken
        ({**SMALL, "scenario": {"scene": {"start": [0, 0, 1e308], "target": [0.5, 0.5]}}},
         ".scenario.scene.start[2]: the heading must lie in -360..360 deg, got 1e+308"),
        ({**SMALL, "scenario": {"scene": {"start": [0, 0, -361], "target": [0.5, 0.5]}}},
         ".scenario.scene.start[2]: the heading must lie in -360..360 deg, got -361.0"),
        ({**SMALL, "surprise": 1}, ".surprise: is not a known field"),
        ([1, 2], ": must be a JSON object"),
    ],
)
def test_a_bad_sweep_file_exits_2_with_one_line(tmp_path, content, named):
    """One line, its path exact and rooted at the file's name (it was doubled, grid.grid.cues.x and
    obstacles.obstacles[0], or rooted at 'sweep.' for the values checked after parsing)."""
    sweep_file = tmp_path / "bad.json"
    sweep_file.write_text(content if isinstance(content, str) else json.dumps(content))
    out = tmp_path / "out"
    result = bindbot("sweep", str(sweep_file), "--out", str(out), "--workers", "1")
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bindbot: error: {sweep_file}{named}"), lines
    assert not out.exists()  # nothing written, not even the directory


def test_every_parameter_of_the_model_has_a_declared_range():
    """What the grid may name is what is declared (engine/params.py's ranges, the defaults read
    from SimConfig): a new numeric parameter without a range would not be sweepable, not
    unchecked, and each default lies in its range (Param checks it)."""
    from engine.config_paths import numeric_paths
    from engine.params import RANGES, TIMING
    from engine.simulation import SimConfig
    from engine.sweep.spec import DECLARED

    assert sorted([*RANGES, *TIMING]) == sorted(numeric_paths(SimConfig))
    assert sorted(DECLARED) == sorted(numeric_paths(SimConfig))


def test_a_declared_range_s_ends_run_or_are_refused_before_running():
    """Each declared parameter at both ends of its range, on the Fig. 8 layout: the pre-run check
    refuses it in one line, or a trial runs (no value within the declarations fails only inside
    a worker, or crashes the process as a negative mass did in pymunk)."""
    from engine.sweep import prepare_sweep
    from engine.sweep.spec import DECLARED
    from engine.sweep.tasks import cell_config, start_trial

    for name, param in DECLARED.items():
        for value in (param.low, param.high):
            if not math.isfinite(value):
                continue
            spec = parse_sweep({**SMALL, "grid": {name: [value]}}, root="ends.json")
            try:
                prepared = prepare_sweep(spec, Path("/nonexistent/never-written"))
            except SweepError as error:
                assert str(error).startswith(f"ends.json.grid.{name}[0]: "), error
                continue
            sim = start_trial(cell_config(prepared.scenario.config, ((name, value),)), prepared.scenario.scene, seed=1)
            for _ in range(25):
                sim.advance()


def test_bad_options_exit_2_with_one_line(tmp_path):
    sweep_file = tmp_path / "small.json"
    sweep_file.write_text(json.dumps(SMALL))
    for args, named in (
        (["--workers", "0"], "--workers"),
        (["--scheduler", "localhost:8786"], "--scheduler"),
        (["--scheduler", f"tcp://127.0.0.1:{free_port()}"], "no Dask scheduler answers there"),
        (["--resume"], "holds no sweep to resume"),
    ):
        result = bindbot("sweep", str(sweep_file), "--out", str(tmp_path / "out"), *args)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1 and named in lines[0], (args, lines)


def test_a_level_and_a_scene_can_be_swept(tmp_path):
    from game.sweeps import level_scenario

    level = {**SMALL, "scenario": {"level": "reach-the-star"}, "grid": {"window_s": [0.3, 0.8]}, "seeds": 2}
    result = run_sweep(parse_sweep(level), tmp_path / "level", workers=1, level_resolver=level_scenario)
    assert result.trials == 4 and (tmp_path / "level" / "curves.png").exists()  # a 1-D grid: curves
    scene = {**SMALL, "scenario": {"scene": {"start": [0, 0, 0], "target": [0.5, 0.1]}}, "grid": {"cues.visual.amplitude": [3.0, 5.0]}, "seeds": 2}
    result = run_sweep(parse_sweep(scene), tmp_path / "scene", workers=1)
    assert table(tmp_path / "scene").column("cues.visual.amplitude").to_pylist() == [3.0, 3.0, 5.0, 5.0]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished small sweep and its file, to damage copies of."""
    base = tmp_path_factory.mktemp("finished")
    sweep_file = base / "small.json"
    sweep_file.write_text(json.dumps(SMALL))
    run_sweep(parse_sweep(SMALL), base / "sweep", workers=1)
    return sweep_file, base / "sweep"


def _garbage_part(out: Path) -> Path:
    (out / "parts" / "task-000000.parquet").write_bytes(b"not parquet at all" * 10)
    return out / "parts" / "task-000000.parquet"


def _odd_name(out: Path) -> Path:
    (out / "parts" / "task-abc.parquet").write_bytes((out / "parts" / "task-000001.parquet").read_bytes())
    return out / "parts" / "task-abc.parquet"


def _no_such_task(out: Path) -> Path:
    (out / "parts" / "task-000099.parquet").write_bytes((out / "parts" / "task-000001.parquet").read_bytes())
    return out / "parts" / "task-000099.parquet"


def _other_columns(out: Path) -> Path:
    import pyarrow as pa

    pq.write_table(pa.table({"x": [1, 2]}), out / "parts" / "task-000002.parquet")
    return out / "parts" / "task-000002.parquet"


def _record_a_list(out: Path) -> Path:
    (out / "sweep.json").write_text("[1, 2]")
    return out / "sweep.json"


def _parts_a_symlink_loop(out: Path) -> Path:
    import shutil

    shutil.rmtree(out / "parts")
    (out / "parts").symlink_to(out / "parts")
    return out / "parts"


def _copied_part(out: Path) -> Path:
    (out / "parts" / "task-000001.parquet").write_bytes((out / "parts" / "task-000000.parquet").read_bytes())
    return out / "parts" / "task-000001.parquet"


@pytest.mark.parametrize(
    "damage, said",
    [
        (_garbage_part, "not a readable part"),
        (_copied_part, "its rows are not task 1's"),
        (_odd_name, "not a part of a sweep (task-NNNNNN.parquet)"),
        (_no_such_task, "the sweep has 8 tasks, no task 99"),
        (_other_columns, "its columns are not this sweep's"),
        (_record_a_list, "is not a sweep's record (a JSON list, not an object)"),
        (_parts_a_symlink_loop, "is a symbolic link"),
    ],
)
def test_resume_over_a_damaged_directory_says_which_file_in_one_line(finished, tmp_path, damage, said):
    """A garbage part, an oddly named one, a sweep.json that is a list: tracebacks (ArrowInvalid,
    int('abc'), list.get) before; now one line naming the file, exit 2, and nothing run or written."""
    import shutil

    sweep_file, original = finished
    out = tmp_path / "sweep"
    shutil.copytree(original, out)
    (out / "trials.parquet").unlink()  # as a killed sweep leaves it
    damaged = damage(out)
    before = sorted((p.relative_to(out), p.lstat().st_mtime_ns) for p in out.rglob("*"))
    result = bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "1")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith("bindbot: error: ") and str(damaged) in lines[0] and said in lines[0], lines
    assert "Traceback" not in result.stderr
    # the one thing a refused command leaves is DIR's lock file (the flock a second command is refused by)
    assert sorted((p.relative_to(out), p.lstat().st_mtime_ns) for p in out.rglob("*") if p.name != ".bindbot-lock") == before


def test_resume_with_its_parts_deleted_runs_every_task_again(finished, tmp_path):
    """parts/ deleted (by hand, a disk clean-up): --resume runs every task again and gives the
    uninterrupted table, instead of a traceback after running them."""
    import shutil

    sweep_file, original = finished
    out = tmp_path / "sweep"
    shutil.copytree(original, out)
    shutil.rmtree(out / "parts")
    (out / "trials.parquet").unlink()
    result = bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "1")
    assert result.returncode == 0, result.stderr
    assert pq.read_table(out / "trials.parquet").equals(pq.read_table(original / "trials.parquet"))


def test_the_pre_run_check_of_every_cell_shows_its_progress(tmp_path, capsys):
    """Every cell is built before anything runs (about 4 ms each: 40 s at the 10,000-cell most,
    silent before): it is counted on the progress display, one update a cell."""
    from engine.sweep.runner import prepare_sweep
    from engine.sweep.spec import check_values

    spec = parse_sweep(json.loads((ROOT / "docs" / "sweeps" / "fig8-delays.json").read_text()))

    class Count:
        updates = 0

        def update(self, n: int = 1) -> None:
            Count.updates += n

    prepared = prepare_sweep(spec, tmp_path / "out", progress=False, log_every_s=0.0)  # a line each time
    check_values(spec, prepared.scenario.config, prepared.scenario.scene, Count())
    assert Count.updates == len(spec.cells()) > 1
    assert f"checking cells: {len(spec.cells())}/{len(spec.cells())} cells" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- review r6_research
def test_a_scheduler_that_accepts_and_never_speaks_is_one_line_and_leaves_no_folder(tmp_path):
    """A TCP listener that accepts and says nothing hung the sweep for ever (Dask's connect
    waits on its handshake); a refused sweep also left an empty DIR behind."""
    import socket
    import threading

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    held = []
    threading.Thread(target=lambda: held.extend(listener.accept() for _ in range(4)), daemon=True).start()
    sweep_file = tmp_path / "small.json"
    sweep_file.write_text(json.dumps(SMALL))
    out = tmp_path / "never"
    result = bindbot("sweep", str(sweep_file), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{listener.getsockname()[1]}")
    listener.close()
    assert result.returncode == 2 and "no Dask scheduler answers there (it said nothing in 10 s)" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not out.exists()


def test_sweep_out_a_file_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("keep")
    sweep_file = tmp_path / "small.json"
    sweep_file.write_text(json.dumps(SMALL))
    result = bindbot("sweep", str(sweep_file), "--out", str(tmp_path / "afile"))
    assert result.returncode == 2 and result.stderr.strip() == f"bindbot: error: --out: {tmp_path / 'afile'} exists and is not a folder"
    assert (tmp_path / "afile").read_text() == "keep"


def test_a_second_command_writing_a_sweeps_folder_is_refused(finished, tmp_path):
    """Two --resume at once both ran and wrote the same files: the folder is locked as the
    other commands' are."""
    import fcntl
    import shutil

    sweep_file, original = finished
    out = tmp_path / "sweep"
    shutil.copytree(original, out)
    with open(out / ".bindbot-lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running sweep holds it
        result = bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "1")
    assert result.returncode == 2 and "another bindbot command is writing" in result.stderr, result.stderr


def test_a_sweep_killed_while_its_results_are_made_leaves_none_of_them(finished, tmp_path, monkeypatch):
    """The table, cells.csv, the figures and sweep.md appear together: a kill while the figures
    were drawn left the table and cells.csv without sweep.md (and rewrote the table in place)."""
    import shutil

    from app.cli.main import main
    from engine.sweep import figures

    sweep_file, original = finished
    out = tmp_path / "sweep"
    shutil.copytree(original, out)
    for made in ("trials.parquet", "cells.csv", "sweep.md", *[p.name for p in out.glob("*.png")]):
        (out / made).unlink()

    def killed(*_args, **_kwargs):
        raise KeyboardInterrupt  # as a Ctrl-C there

    monkeypatch.setattr(figures, "write_figures", killed)
    assert main(["sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "1"]) == 130  # "interrupted"
    assert not any((out / name).exists() for name in ("trials.parquet", "cells.csv", "sweep.md"))
    assert not list(out.glob(".bindbot-partial-*")) and (out / "parts").is_dir()
    monkeypatch.undo()
    result = bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "1")
    assert result.returncode == 0 and all((out / name).exists() for name in ("trials.parquet", "cells.csv", "sweep.md"))


def test_the_local_cluster_listens_on_loopback_only_and_not_on_8787():
    """Its dashboard was on Dask's 8787 (a second sweep at once printed a port warning)."""
    import os

    from engine.sweep.runner import cluster

    def listening() -> list[str]:
        found = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout.splitlines()
        return [line.split()[3] for line in found if f"pid={os.getpid()}," in line]

    if subprocess.run(["ss", "-V"], capture_output=True).returncode != 0:
        pytest.skip("needs ss (iproute2)")
    with cluster(None, 1):
        addresses = listening()
    assert addresses and all(a.startswith("127.0.0.1:") for a in addresses), addresses
    assert not any(a.endswith(":8787") for a in addresses), addresses


def test_a_sweep_whose_workers_all_died_says_it_waits_and_finishes_with_a_new_one(tmp_path):
    """Every worker killed: the sweep waited in silence for ever. Now it says so (here after 2 s,
    BINDBOT_SWEEP_STALL_S) and a new worker finishes it; a scheduler that goes away is one line."""
    import time

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"

    def start(*args: str) -> subprocess.Popen:
        return subprocess.Popen([str(BIN / "dask"), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV, start_new_session=True)

    scheduler = start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    worker = start("worker", address, "--nthreads", "1", "--no-dashboard", "--nworkers", "1")
    spec = {**SMALL, "seeds": 12, "trials_per_task": 1, "duration_s": 12.0}  # 48 tasks
    sweep_file = tmp_path / "sweep.json"
    sweep_file.write_text(json.dumps(spec))
    out = tmp_path / "stalled"
    sweep = subprocess.Popen([*CLI, "sweep", str(sweep_file), "--out", str(out), "--scheduler", address],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**ENV, "BINDBOT_SWEEP_STALL_S": "2"})
    try:
        deadline = time.monotonic() + 120
        while not list((out / "parts").glob("task-*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.2)
        os.killpg(worker.pid, 9)  # the worker and its nanny's process
        worker.wait(timeout=20)
        time.sleep(8)  # longer than the stall time, and than the scheduler's own worker timeout
        assert sweep.poll() is None  # it waits
        worker = start("worker", address, "--nthreads", "1", "--no-dashboard", "--nworkers", "1")
        _, stderr = sweep.communicate(timeout=240)
        assert sweep.returncode == 0, stderr
        assert "no Dask worker for 2 s" in stderr, stderr
        assert pq.read_table(out / "trials.parquet").num_rows == 48
    finally:
        for process in (sweep, worker, scheduler):
            if process.poll() is None:
                try:
                    os.killpg(process.pid, 15) if process is not sweep else process.kill()
                except ProcessLookupError:
                    pass
        for process in (sweep, worker, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, 9)


def test_a_scheduler_that_goes_away_mid_sweep_is_one_line_and_resume_finishes(reference, tmp_path):
    """It blamed a task ("task 37 failed: FutureCancelledError ...") after screens of Dask's
    tracebacks; the parts on disk let --resume finish the same table."""
    import time

    def start(port: int) -> tuple[subprocess.Popen, subprocess.Popen, str]:
        address = f"tcp://127.0.0.1:{port}"
        scheduler = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV, start_new_session=True)
        worker = subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard", "--nworkers", "1"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV, start_new_session=True)
        return scheduler, worker, address

    def stop(*processes: subprocess.Popen) -> None:
        for process in processes:
            try:
                os.killpg(process.pid, 9)
            except ProcessLookupError:
                pass
            process.wait(timeout=20)

    sweep_file = tmp_path / "small.json"
    sweep_file.write_text(json.dumps({**SMALL, "trials_per_task": 1}))
    out = tmp_path / "cut"
    scheduler, worker, address = start(free_port())
    try:
        sweep = subprocess.Popen([*CLI, "sweep", str(sweep_file), "--out", str(out), "--scheduler", address],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        deadline = time.monotonic() + 120
        while not list((out / "parts").glob("task-*.parquet")) and time.monotonic() < deadline and sweep.poll() is None:
            time.sleep(0.05)
        stop(scheduler)
        _, stderr = sweep.communicate(timeout=120)
    finally:
        stop(scheduler, worker)
    if sweep.returncode == 0:
        pytest.skip("the sweep finished before its scheduler was stopped")
    lines = stderr.strip().splitlines()
    assert sweep.returncode == 2 and len(lines) == 1 and "the Dask scheduler went away" in lines[0] and "--resume" in lines[0], stderr
    scheduler, worker, address = start(free_port())
    try:
        assert bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--scheduler", address).returncode == 0
    finally:
        stop(scheduler, worker)
    assert table(out).equals(reference)


@pytest.mark.parametrize("says", [b"\x00", b"SSH-2.0-OpenSSH_9.2p1 Debian-2\r\n"])
def test_a_listener_that_says_a_little_or_something_else_is_one_line(tmp_path, says):
    """One byte then nothing hung for ever (Dask's handshake read has no deadline); an SSH
    banner was read as a frame length of exbibytes and ended in a 50-line traceback."""
    import socket
    import threading

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    held = []

    def serve() -> None:
        for _ in range(4):
            connection, _ = listener.accept()
            connection.sendall(says)
            held.append(connection)

    threading.Thread(target=serve, daemon=True).start()
    sweep_file = tmp_path / "small.json"
    sweep_file.write_text(json.dumps(SMALL))
    out = tmp_path / "a" / "b" / "never"
    result = bindbot("sweep", str(sweep_file), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{listener.getsockname()[1]}")
    listener.close()
    assert result.returncode == 2 and "no Dask scheduler answers there" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "a").exists()  # nor the folders above DIR


@pytest.mark.parametrize("presses", [1, 2])
def test_ctrl_c_mid_sweep_is_one_line_leaves_no_worker_and_resume_finishes(reference, tmp_path, presses):
    """A terminal's Ctrl-C reaches the whole process group: every LocalCluster worker printed its
    own KeyboardInterrupt traceback before "bindbot: interrupted". The workers now leave Ctrl-C to
    the command, which stops them; the parts written so far let --resume finish the same table.
    A second press while the cluster closed ended the command by Python's own interrupt (status
    -2, nothing said): its trials are long then, so that the close has workers to stop."""
    sweep_file = tmp_path / "small.json"
    sweep_file.write_text(json.dumps({**SMALL, "trials_per_task": 1, **({"duration_s": 40.0} if presses == 2 else {})}))
    out = tmp_path / "cut"
    sweep = subprocess.Popen(
        [*CLI, "sweep", str(sweep_file), "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's shell starts it
    )
    group = psutil.Process(sweep.pid)
    deadline = time.monotonic() + 120
    while not list((out / "parts").glob("task-*.parquet")) and time.monotonic() < deadline and sweep.poll() is None:
        time.sleep(0.05)
    members = [group, *group.children(recursive=True)]
    for press in range(presses):  # what Ctrl-C does
        try:
            os.killpg(sweep.pid, signal.SIGINT)
        except ProcessLookupError:  # all gone already
            break
        time.sleep(0.3 if press < presses - 1 else 0)
    _, stderr = sweep.communicate(timeout=120)
    if sweep.returncode == 0:
        pytest.skip("the sweep finished before Ctrl-C")
    assert sweep.returncode == 130 and stderr.strip() == "bindbot: interrupted", stderr
    gone, alive = psutil.wait_procs(members, timeout=20)
    assert not alive, alive  # no worker left running
    if presses == 1:
        assert bindbot("sweep", str(sweep_file), "--out", str(out), "--resume", "--workers", "1").returncode == 0
        assert table(out).equals(reference)
