"""A sweep's directory: what it is, the rows of every finished task, the assembled table.

    DIR/sweep.json                  the spec, its digest, the number of tasks
    DIR/parts/task-000017.parquet   one finished task's rows, written as soon as it arrives
    DIR/trials.parquet              every row, sorted by (cell, replicate), once all are in

A part is written to a temporary name and renamed into place, so a killed sweep leaves only
whole parts; ``--resume`` redoes exactly the tasks without one. A task that runs twice (a worker
died after finishing it) writes the same rows under the same name: no duplicates.

What ``--resume`` finds is checked before anything runs, each problem one line naming the file:
a sweep.json that is not a sweep's record, a file in parts/ that is not a part this sweep writes
(task-NNNNNN.parquet, NNNNNN one of its tasks), a part that cannot be read as this sweep's rows,
a part whose rows are not its task's (a copy under another task's name).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from engine.sweep.spec import SweepError, SweepSpec

SPEC_FILE = "sweep.json"
PARTS = "parts"
TABLE = "trials.parquet"
PART_NAME = re.compile(r"^task-(\d{6})\.parquet$")

_METRIC_TYPES = {
    "cell": pa.int64(),
    "replicate": pa.int64(),
    "seed": pa.int64(),
    "reached": pa.bool_(),
    "collisions": pa.int64(),
    "time_to_target_s": pa.float64(),
    "response_time_s": pa.float64(),
    "clean": pa.bool_(),
    "stuck": pa.bool_(),
    "sim_time_s": pa.float64(),
}


def table_schema(parameters: list[str]) -> pa.Schema:
    """One column per grid parameter under its own name, then the ids and the metrics."""
    return pa.schema([pa.field(name, pa.float64()) for name in parameters] + [pa.field(k, t) for k, t in _METRIC_TYPES.items()])


class SweepStore:
    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.parts = self.out / PARTS

    def check(self, spec: SweepSpec, tasks: int, resume: bool, expected: dict[int, set[tuple[int, int]]] | None = None) -> None:
        """Whether ``open`` would succeed, writing nothing: an empty (or new) directory for a new
        sweep, this very sweep for ``resume``; SweepError otherwise. ``expected``: each task's
        (cell, replicate) pairs, which its part must hold."""
        record = self.out / SPEC_FILE
        if record.exists():
            try:
                held = json.loads(record.read_text())
            except (OSError, ValueError) as error:
                raise SweepError(f"--out {self.out}: {SPEC_FILE} cannot be read ({error})") from None
            if not isinstance(held, dict):
                raise SweepError(f"--out {self.out}: {record} is not a sweep's record (a JSON {type(held).__name__}, not an object)")
            if not resume:
                raise SweepError(f"--out {self.out}: already holds a sweep; add --resume to finish it, or choose another directory")
            if held.get("digest") != spec.digest() or held.get("tasks") != tasks:
                raise SweepError(f"--resume: {self.out} holds a different sweep (its {SPEC_FILE} does not match this file)")
            self._check_parts(table_schema(spec.parameters), tasks, expected)
        elif resume:
            raise SweepError(f"--resume: {self.out} holds no sweep to resume")
        elif self.out.exists() and any(not p.name.startswith(".bindbot-") for p in self.out.iterdir()):  # a lock is not a file of its
            raise SweepError(f"--out {self.out}: not empty and holds no sweep")

    def open(self, spec: SweepSpec, tasks: int, resume: bool, *, checked: bool = False) -> None:
        """Start a new sweep in an empty directory, or continue this one (``resume``); ``checked``:
        ``check`` has passed already (``prepare_sweep``), so its reads are not done again."""
        if not checked:
            self.check(spec, tasks, resume)
        self.parts.mkdir(parents=True, exist_ok=True)  # a resumed sweep whose parts/ was deleted runs every task again
        if (self.out / SPEC_FILE).exists():
            return
        record = {"spec": spec.model_dump(mode="json", by_alias=True), "digest": spec.digest(), "tasks": tasks}
        write_atomic(self.out / SPEC_FILE, json.dumps(record, indent=1).encode())

    def _part_files(self) -> dict[int, Path]:
        """The part files by task index; SweepError naming a file in parts/ that is not one."""
        if self.parts.is_symlink():
            raise SweepError(f"--resume: {self.parts} is a symbolic link; a sweep's parts/ must be a folder of its own")
        if not self.parts.exists():
            return {}
        if not self.parts.is_dir():
            raise SweepError(f"--resume: {self.parts} is not a folder")
        found = {}
        for path in sorted(self.parts.iterdir()):
            if path.suffix == ".tmp":  # a part being written when the sweep was killed
                continue
            name = PART_NAME.match(path.name)
            if name is None or not path.is_file():
                raise SweepError(f"--resume: {path}: not a part of a sweep (task-NNNNNN.parquet); move it away to resume")
            found[int(name.group(1))] = path
        return found

    def _check_parts(self, schema: pa.Schema, tasks: int, expected: dict[int, set[tuple[int, int]]] | None = None) -> None:
        """Every part is one of the sweep's tasks and readable as its rows (a damaged one would
        fail only at the end, after the rest had run), and holds its own task's rows."""
        for index, path in self._part_files().items():
            if index >= tasks:
                raise SweepError(f"--resume: {path}: the sweep has {tasks} tasks, no task {index}; move it away to resume")
            try:
                held = pq.read_schema(path)
            except (OSError, pa.ArrowException) as error:
                raise SweepError(f"--resume: {path}: not a readable part ({one_line(error)}); delete it to run its task again") from None
            if not held.remove_metadata().equals(schema):
                raise SweepError(f"--resume: {path}: its columns are not this sweep's; delete it to run its task again")
            if expected is not None:
                rows = pq.read_table(path, columns=["cell", "replicate"])
                found = set(zip(rows.column("cell").to_pylist(), rows.column("replicate").to_pylist()))
                if found != expected[index] or rows.num_rows != len(expected[index]):
                    raise SweepError(f"--resume: {path}: its rows are not task {index}'s (another task's part under its name?); delete it to run its task again")

    def done(self) -> set[int]:
        """The indices of the tasks whose rows are on disk."""
        return set(self._part_files())

    def write(self, index: int, rows: list[dict[str, Any]], schema: pa.Schema) -> None:
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pylist(rows, schema=schema), sink)
        write_atomic(self.parts / f"task-{index:06d}.parquet", sink.getvalue().to_pybytes())

    def assemble(self, schema: pa.Schema, expected_rows: int, to: Path | None = None) -> pa.Table:
        """Every part into trials.parquet in ``to`` (default the sweep's folder), sorted by
        (cell, replicate); SweepError if a row is missing or duplicated."""
        files = sorted(self._part_files().values())
        table = pa.concat_tables([_read_part(f, schema) for f in files]) if files else schema.empty_table()
        table = table.sort_by([("cell", "ascending"), ("replicate", "ascending")])
        keys = set(zip(table.column("cell").to_pylist(), table.column("replicate").to_pylist()))
        if len(keys) != table.num_rows or table.num_rows != expected_rows:
            raise SweepError(
                f"{self.out}: {table.num_rows} rows for {len(keys)} trials, expected {expected_rows} (a part is missing or duplicated)"
            )
        pq.write_table(table, (self.out if to is None else to) / TABLE)
        return table


def _read_part(path: Path, schema: pa.Schema) -> pa.Table:
    try:
        return pq.read_table(path, schema=schema)
    except (OSError, pa.ArrowException) as error:
        raise SweepError(f"{path}: not a readable part ({one_line(error)}); delete it and --resume to run its task again") from None


def one_line(error: BaseException) -> str:
    """An error's text on one line (its type's name when it has none), for messages."""
    return " ".join(str(error).split())[:200] or type(error).__name__


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``path`` whole or not at all: a kill or a power cut leaves the old file (or none) and
    at most a ``.tmp`` beside it, never a part-written file under the real name."""
    temporary = path.with_suffix(path.suffix + ".tmp")
    with open(temporary, "wb") as out:
        out.write(data)
        out.flush()
        os.fsync(out.fileno())
    os.replace(temporary, path)
