"""Running a sweep on Dask: a LocalCluster of worker processes by default, or an existing
cluster by its scheduler's address; each finished task's rows on disk as soon as they arrive.

    result = run_sweep(spec, Path("out/sweep"))                        # LocalCluster, one worker per core
    result = run_sweep(spec, out, scheduler="tcp://10.0.0.5:8786")     # an existing cluster
    result = run_sweep(spec, out, resume=True)                         # finish a killed sweep

Everything that can refuse a sweep is checked before anything is written or a cluster started
(``prepare_sweep``: the scenario, every grid value and cell built as a trial is, the directory).

Dask schedules the tasks, moves them to the workers and, when a worker dies, runs its tasks
again elsewhere; the store (engine/sweep/store.py) makes a rerun harmless. The table is the same
whatever ran it: every trial's seed comes from the base seed and its cell, and the rows are
sorted by (cell, replicate) at the end.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from engine.experiments.trials import worker_count
from engine.progress import progress_bar
from engine.sweep import figures, report, summary
from engine.sweep.scenario import LevelResolver, Scenario, resolve
from engine.sweep.spec import SweepError, SweepSpec, check_values, trial_seed
from engine.sweep.store import SweepStore, one_line, table_schema
from engine.sweep.tasks import Task, run_task, trials_per_task

CONNECT_TIMEOUT_S = 10.0
WORKERS_TIMEOUT_S = 60.0
STALL_S = float(os.environ.get("BINDBOT_SWEEP_STALL_S", "60"))  # no result and no worker for this long: said on stderr (and then again each time); the variable is for tests


@dataclass(frozen=True)
class SweepResult:
    out: Path
    trials: int
    cells: int
    tasks: int
    tasks_run: int  # this time (fewer than ``tasks`` when resumed)
    workers: int
    where: str  # "a LocalCluster of 2 worker processes" or the scheduler's address
    run_s: float  # from the first task submitted to the last row written
    startup_s: float


@dataclass(frozen=True)
class PreparedSweep:
    """A sweep every check has passed, ready to run into ``out``."""

    spec: SweepSpec
    out: Path
    resume: bool
    scenario: Scenario
    tasks: list[Task]
    store: SweepStore

    @property
    def expected(self) -> dict[int, set[tuple[int, int]]]:
        """Each task's (cell, replicate) pairs, which its part must hold."""
        return {t.index: {(t.cell, r) for r in t.replicates} for t in self.tasks}


def prepare_sweep(
    spec: SweepSpec, out: Path, *, resume: bool = False, level_resolver: LevelResolver | None = None,
    progress: bool = False, log_every_s: float | None = None,
) -> PreparedSweep:
    """Every check a sweep must pass, writing nothing and running nothing: the scenario, each grid
    value and cell built as a trial is (spec.check_values), the directory (a new sweep's is empty,
    a resumed one holds this very sweep); SweepError naming what is wrong. ``progress`` and
    ``log_every_s``: shown as the cells are checked (a few ms each: 40 s for 10,000)."""
    scenario = resolve(spec, level_resolver)
    cells = len(spec.cells()) if len(spec.grid) > 1 else 0
    bar = progress_bar(cells, progress and cells > 0, "checking cells", unit="cell", log_every_s=log_every_s if cells else None)
    try:
        check_values(spec, scenario.config, scenario.scene, bar)
    finally:
        bar.close()
    tasks = build_tasks(spec, scenario)
    store = SweepStore(out)
    prepared = PreparedSweep(spec, Path(out), resume, scenario, tasks, store)
    store.check(spec, len(tasks), resume, prepared.expected)
    return prepared


def build_tasks(spec: SweepSpec, scenario: Scenario) -> list[Task]:
    """The sweep's tasks, in a fixed order: each cell's trials in chunks of ``trials_per_task``."""
    chunk = trials_per_task(spec.seeds, spec.trials_per_task)
    tasks = []
    for cell, values in enumerate(spec.cells()):
        for first in range(0, spec.seeds, chunk):
            replicates = tuple(range(first, min(first + chunk, spec.seeds)))
            tasks.append(
                Task(
                    index=len(tasks),
                    cell=cell,
                    values=tuple(values.items()),
                    replicates=replicates,
                    seeds=tuple(trial_seed(spec.seed, cell, r) for r in replicates),
                    scene=scenario.scene,
                    config=scenario.config,
                )
            )
    return tasks


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: bool = False,
    log_every_s: float | None = None,
    level_resolver: LevelResolver | None = None,
    on_task_done: Callable[[int], object] | None = None,
    prepared: PreparedSweep | None = None,
    results_to: Path | None = None,
) -> SweepResult:
    """Run (or finish) a sweep into ``out``; SweepError for anything the user can fix.
    ``progress``: a bar (on a terminal); ``log_every_s``: otherwise a line that often.
    ``prepared``: ``prepare_sweep``'s result for this spec and ``out`` (not checked again).
    ``results_to``: where the table, the cell summaries, the figures and sweep.md are written
    (default ``out``; the command line's hidden staging folder, moved into ``out`` whole)."""
    results_to = Path(out) if results_to is None else results_to
    if prepared is None or prepared.spec is not spec or prepared.out != Path(out) or prepared.resume != resume:
        prepared = prepare_sweep(spec, out, resume=resume, level_resolver=level_resolver)
    # before connecting: nothing is written until a cluster answers
    scenario, tasks, store = prepared.scenario, prepared.tasks, prepared.store
    schema = table_schema(spec.parameters)
    total_trials = len(spec.cells()) * spec.seeds
    started = time.perf_counter()
    with cluster(scheduler, workers) as (client, where, n_workers):
        store.open(spec, len(tasks), resume, checked=True)  # prepare_sweep checked it
        done = store.done()
        todo = [t for t in tasks if t.index not in done]
        client.run(warm_up)  # every worker imports the engine before the clock starts
        startup = time.perf_counter() - started
        began = time.perf_counter()
        if todo:
            _compute(client, spec, todo, tasks, done, store, schema, total_trials, progress, log_every_s, on_task_done)
        run_s = time.perf_counter() - began
    table = store.assemble(schema, total_trials, results_to)
    summaries = summary.cell_summaries(table, spec.parameters)
    summary.write_csv(summaries, results_to / "cells.csv")
    pictures = figures.write_figures(summaries, spec.parameters, results_to, scenario.label)
    result = SweepResult(out, total_trials, len(summaries), len(tasks), len(todo), n_workers, where, run_s, startup)
    (results_to / "sweep.md").write_text(report.markdown(spec, scenario, result, summaries, pictures))
    return result


def _compute(client, spec, todo, tasks, done, store, schema, total_trials, progress, log_every_s, on_task_done) -> None:
    cells_left: dict[int, int] = {}
    for task in tasks:
        if task.index not in done:
            cells_left[task.cell] = cells_left.get(task.cell, 0) + 1
    cells_total = len(spec.cells())
    already = sum(len(t.replicates) for t in tasks if t.index in done)
    bar = progress_bar(total_trials - already, progress, "sweep", unit="trial", log_every_s=log_every_s)
    prefix = f"bindbot-sweep-{spec.digest()[:12]}"

    def arrived(task: Task, rows: list) -> None:
        store.write(task.index, rows, schema)
        cells_left[task.cell] -= 1
        bar.update(len(rows))
        bar.note(f"cells {cells_total - sum(1 for n in cells_left.values() if n)}/{cells_total}")
        if on_task_done is not None:
            on_task_done(task.index)

    try:
        dask_map(client, run_task, todo, [f"{prefix}-{t.key}" for t in todo], arrived,
                 describe=lambda t: f"task {t.index} (cell {t.cell})", done_before=len(done))
    finally:
        bar.close()


def dask_map(
    client,
    function: Callable,
    items: list,
    keys: list[str],
    arrived: Callable[[object, object], object],
    describe: Callable[[object], str] = str,
    done_before: int = 0,
) -> None:
    """Submit ``function(item)`` for every item under its key and hand each result to
    ``arrived(item, result)`` as soon as it comes, in whatever order the cluster finishes them.
    Dask reruns the tasks of a worker that dies; an exception inside a task is a SweepError
    naming it, and a scheduler gone is a SweepError saying so. With no result and no worker for
    STALL_S, a line on stderr says the run is waiting. Unfinished futures are cancelled on the
    way out."""
    from distributed import CancelledError, wait
    from distributed.comm.core import CommClosedError

    futures = [client.submit(function, item, key=key) for item, key in zip(items, keys)]
    by_key = {f.key: item for f, item in zip(futures, items)}
    pending = set(futures)

    def gone(error: BaseException) -> SweepError:  # cancelled under us: the scheduler is gone
        reason = "scheduler-connection-lost" if "scheduler-connection-lost" in str(error) else one_line(error)
        return SweepError(
            f"the Dask scheduler went away ({reason}); {done_before + len(futures) - len(pending)} of {done_before + len(futures)} tasks are "
            "on disk: the same command again finishes the rest (a sweep's with --resume)"
        )

    try:
        while pending:
            try:
                finished = wait(pending, timeout=STALL_S, return_when="FIRST_COMPLETED").done
            except TimeoutError:  # nothing finished in STALL_S
                finished = set()
            except (CancelledError, CommClosedError) as error:
                raise gone(error) from None
            if not finished:
                _say_if_stalled(client, len(pending), len(futures))
                continue
            for future in finished:
                item = by_key[future.key]
                try:
                    result = _gathered(future, client, len(pending), len(futures))
                except (CancelledError, CommClosedError) as error:
                    raise gone(error) from None
                except Exception as error:  # a bug in a task, not a lost worker (Dask reruns those)
                    if client.status != "running":  # unless the error is the scheduler's going
                        raise gone(error) from None
                    raise SweepError(f"{describe(item)} failed: {type(error).__name__}: {error}") from error
                pending.discard(future)
                arrived(item, result)
                future.release()
    finally:
        for future in futures:
            future.cancel()


def _gathered(future, client, pending: int, total: int):
    """``future``'s result; a result held by a worker that died is computed again, so its gather
    waits like ``wait`` does, saying so when no worker is there."""
    while True:
        try:
            return future.result(timeout=STALL_S)
        except TimeoutError:
            _say_if_stalled(client, pending, total)


def _say_if_stalled(client, pending: int, total: int) -> None:
    try:
        workers = len(client.nthreads())  # asks the scheduler (scheduler_info() can be the client's cached copy)
    except Exception:  # noqa: BLE001 (the scheduler itself not answering is said the same way)
        workers = 0
    if workers == 0:
        print(
            f"bindbot: no Dask worker for {STALL_S:.0f} s; {pending} of {total} tasks wait (start a worker, "
            "or stop with Ctrl-C: what finished is kept)",
            file=sys.stderr, flush=True,
        )


def warm_up() -> None:
    import engine.sweep.tasks  # noqa: F401  (the module a task's function lives in)
    import engine.experiments.registry  # noqa: F401


def dask_setup(worker: object) -> None:
    """Run by Dask in each LocalCluster worker process as it starts (``preload``): a terminal's
    Ctrl-C reaches the whole process group, and is the command's to handle. Ignored here, it no
    longer makes every worker print its own KeyboardInterrupt traceback; the command closes the
    cluster, which stops them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def cluster(scheduler: str | None, workers: int | None) -> Iterator[tuple[object, str, int]]:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        _probe(scheduler)
        for name in ("distributed", "distributed.client"):  # their lost-connection tracebacks: ours is one line
            logging.getLogger(name).setLevel(logging.CRITICAL)
        client = _connect(Client, scheduler)
        try:
            try:
                client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
            except (TimeoutError, OSError) as error:
                raise SweepError(f"--scheduler {scheduler}: the scheduler has no workers ({error})") from None
            n = len(client.scheduler_info()["workers"])
            yield client, f"the Dask scheduler at {scheduler}", n
        finally:
            client.close()
        return
    n = workers if workers is not None else worker_count()
    if n < 1:
        raise SweepError(f"--workers: must be >= 1, got {n}")
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,  # one trial at a time per process: the engine is single-threaded
        processes=True,
        protocol="tcp",
        host="127.0.0.1",  # loopback only
        # Dask serves its dashboard whatever is asked (None means its 8787, which a second sweep
        # finds taken; ":0" all interfaces): a free port on loopback only
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.CRITICAL,  # a closing cluster's heartbeat complaints are not the user's business
        preload=[__name__],  # dask_setup above
    )
    try:
        client = Client(cluster)
        try:
            yield client, f"a LocalCluster of {n} worker process{'es' if n != 1 else ''} on this machine", n
        finally:
            with _uninterrupted():
                client.close()
    finally:
        with _uninterrupted():
            cluster.close()


@contextmanager
def _uninterrupted() -> Iterator[None]:
    """Ctrl-C ignored while the cluster closes: a second press, cutting its close short, left the
    command to Python's own interrupt at exit (status -2, or a 10 s wait on the half-closed
    cluster), not its one line and status 130. A close takes a second or two."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _connect(client_type: Callable, address: str):
    """A Client of the scheduler at ``address``, or a SweepError within about CONNECT_TIMEOUT_S
    and a half. Dask's handshake read has no deadline of its own (a TLS endpoint that says nothing
    after its handshake, a listener that sends a frame's length and stops), and a stranger's reply
    (an SSH banner read as a frame length) fails deep inside it: the connect runs in a thread of
    its own, given up on at the deadline, and whatever it raises is one line."""
    made: dict[str, object] = {}

    def connect() -> None:
        try:
            made["client"] = client_type(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except BaseException as error:  # noqa: BLE001 (said below, in one line)
            made["error"] = error

    thread = threading.Thread(target=connect, name="bindbot-dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S * 1.5)
    if thread.is_alive():
        raise SweepError(f"--scheduler {address}: no Dask scheduler answers there (its handshake did not end in {CONNECT_TIMEOUT_S * 1.5:g} s)")
    if "error" in made:
        error = made["error"]
        hint = "; tls:// needs Dask's TLS configuration (distributed.comm.tls.*)" if address.startswith("tls://") and isinstance(error, TypeError) else ""
        raise SweepError(f"--scheduler {address}: no Dask scheduler answers there ({type(error).__name__}: {one_line(error)}){hint}")
    return made["client"]


def _probe(address: str) -> None:
    """A tcp:// scheduler speaks first (Dask's handshake): one that accepts and says nothing in
    CONNECT_TIMEOUT_S is not one (Dask's own connect would wait on it for ever)."""
    if not address.startswith("tcp://"):
        return
    host, _, port = address[len("tcp://") :].rstrip("/").rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S) as probe:
            probe.settimeout(CONNECT_TIMEOUT_S)
            if not probe.recv(1):
                raise SweepError(f"--scheduler {address}: no Dask scheduler answers there (it closed the connection at once)")
    except TimeoutError:
        raise SweepError(f"--scheduler {address}: no Dask scheduler answers there (it said nothing in {CONNECT_TIMEOUT_S:g} s)") from None
    except SweepError:
        raise
    except (OSError, ValueError) as error:
        raise SweepError(f"--scheduler {address}: no Dask scheduler answers there ({type(error).__name__}: {error})") from None


def trials_per_second(result: SweepResult, trials_run: int | None = None) -> float:
    """Trials computed per second of the run (``trials_run``: those this run computed)."""
    done = result.trials if trials_run is None else trials_run
    return done / result.run_s if result.run_s > 0 else math.nan

