"""Running a study: cases on dask.distributed, one netCDF file per case, resume, failures.

Layout of a study's results folder::

    <output>/study.toml              the study file as run
    <output>/cases/<id>.nc           one finished case (written atomically by the client)
    <output>/cases/<id>.failed.json  one failed case: status, message, traceback
    <output>/study.nc                all cases stacked along ``case`` (written at the end)
    <output>/.lock                   held (flock) while a run is in progress

A case is done when its ``.nc`` exists; nothing else is trusted. Workers return each case's
outputs (plain numpy) to the client, which makes the dataset and writes it, so a cluster's
workers need no shared file system.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from lsmstudy.run.files import atomic_text
from lsmstudy.study.provenance import (
    case_report,
    failure_record,
    git_commit,
    orphans,
    record_owner,
    set_aside,
    versions,
)
from lsmstudy.study.spec import Study, plural


class StudyBusy(RuntimeError):
    """Another run of the same study holds its lock."""


class SchedulerUnreachable(RuntimeError):
    """``--scheduler`` names no dask scheduler that answers (``hung``: the attempt is still
    waiting in its thread, so the process should end without waiting for it)."""

    def __init__(self, message: str, hung: bool = False):
        super().__init__(message)
        self.hung = hung


# -- the lock -------------------------------------------------------------------------------
class StudyLock:
    """An exclusive flock on ``<output>/.lock``; the kernel drops it if the process dies."""

    def __init__(self, output: Path):
        self.path = Path(output) / ".lock"
        self.fh = None

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            fh.close()
            raise StudyBusy(
                f"another run of this study is in progress ({holder}); wait for it or stop it "
                f"(the lock is {self.path})"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {os.uname().nodename}\n")
        fh.flush()
        self.fh = fh
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            fcntl.flock(self.fh, fcntl.LOCK_UN)
            self.fh.close()
            self.fh = None


# -- the task that runs on a worker ---------------------------------------------------------
def run_case_task(case: dict, cid: str, threads: int):
    """Run one case; returns ("ok", outputs) or ("failed", record). Never raises.

    The outputs are plain numpy (``run.simulate.run_case``): the client makes the Dataset.
    """
    t0 = time.perf_counter()
    started = time.time()
    try:
        import numba
        import numpy

        from lsmstudy.run.simulate import run_case

        out = run_case(case, threads=threads)
        out["attrs"].update(
            {
                "run_started": started,  # s since the epoch, on the worker's clock
                "run_finished": time.time(),
                "case_id": cid,
                "worker_host": os.uname().nodename,
                # what computed the numbers (the client's versions are added when it writes)
                "worker_numba_version": numba.__version__,
                "worker_numpy_version": numpy.__version__,
                "worker_python_version": sys.version.split()[0],
            }
        )
        return "ok", out
    except BaseException as exc:  # noqa: BLE001 - every failure is recorded, not raised
        return "failed", {
            **failure_record(cid, exc),
            "wall_time": time.perf_counter() - t0,
            "host": os.uname().nodename,
        }


def run_batch_task(batch: list, threads: int, task=None) -> list:
    """Run several small cases in one task, in order: [(kind, payload)] as ``run_case_task``.

    Small cases are batched so that the platform's cost per task (submission, scheduling, the
    trip back) is paid once per batch, not once per case. ``task`` replaces ``run_case_task``
    (same signature and result; ``lsmstudy.analysis.converge`` measures each case's peak memory so).
    """
    task = task or run_case_task
    return [task(case, cid, threads) for case, cid in batch]


# a task should hold at most this much estimated work (core-seconds) ...
BATCH_SECONDS = 1.0
# ... at most this many cases, and at most 1 / (TASKS_PER_WORKER * workers) of the work left
BATCH_MAX = 64
TASKS_PER_WORKER = 4


def batches(todo: list, costs: dict | None, n_workers: int) -> list[list]:
    """``todo`` cut into consecutive batches of small cases (one case each without costs).

    ``costs``: {case id: estimated core-seconds} (``plan``'s estimate). The batches shrink
    towards the end (guided self-scheduling): a batch holds at most BATCH_SECONDS, BATCH_MAX
    cases and 1 / (TASKS_PER_WORKER * n_workers) of the estimated work still to hand out, so
    the last tasks are single cases and no worker is left alone with a long batch at the end
    (the estimate is of the earliest end: a case that runs until it settles costs more).
    """
    if not costs:
        return [[c] for c in todo]
    cost = [costs.get(c.id, BATCH_SECONDS) for c in todo]
    left = sum(cost)
    share = TASKS_PER_WORKER * max(1, n_workers)
    out, i = [], 0
    while i < len(todo):
        budget = min(BATCH_SECONDS, left / share)
        current, load = [todo[i]], cost[i]
        i += 1
        while i < len(todo) and len(current) < BATCH_MAX and load + cost[i] <= budget:
            current.append(todo[i])
            load += cost[i]
            i += 1
        left -= load
        out.append(current)
    return out


# -- the run --------------------------------------------------------------------------------
@dataclass
class RunSummary:
    done: list
    failed: list
    skipped: list
    interrupted: bool
    wall_time: float
    combined: Path | None
    timings: dict
    orphans: int = 0


def _eta(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--"
    m, s = divmod(int(seconds + 0.5), 60)
    h, m = divmod(m, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


class Progress:
    """One live line on a terminal (redrawn), a line per change elsewhere."""

    def __init__(self, total: int, stream=None):
        self.total = total
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self.last = None

    def show(self, done: int, failed: int, running: int) -> None:
        left = self.total - done - failed
        elapsed = time.perf_counter() - self.t0
        finished = done + failed
        eta = elapsed / finished * left if finished else float("nan")
        n = int(30 * finished / max(self.total, 1))
        line = (
            f"[{'#' * n}{'.' * (30 - n)}] {done} done, {failed} failed, {running} running, "
            f"{left - running} left; {_eta(elapsed)} elapsed, ETA {_eta(eta)}"
        )
        key = (done, failed, running)
        if self.tty:
            self.stream.write("\r" + line + "\x1b[K")
            self.stream.flush()
        elif key != self.last:
            self.stream.write(line + "\n")
            self.stream.flush()
        self.last = key

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def run_study(
    study: Study,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    fail_fast: bool = False,
    threads: int | None = None,
    echo=print,
    connect_timeout: float = 20.0,
    costs: dict | None = None,
    task=None,
) -> RunSummary:
    """Run what is not done (everything with ``force``); write each case as it finishes.

    ``costs`` ({case id: estimated core-seconds}) lets small cases run several to a task.
    ``task``: an importable function that replaces ``run_case_task`` (same signature, result).
    """
    t_start = time.perf_counter()
    with StudyLock(study.output):
        study.cases_dir.mkdir(parents=True, exist_ok=True)
        # what a killed run was writing (never read as done, since it has another name)
        for stale in study.cases_dir.glob(".*.part"):
            stale.unlink(missing_ok=True)
        atomic_text(study.output / "study.toml", study.text)
        record_owner(study)
        report = case_report(study)
        for c in study.cases:
            state, why = report[c.id]
            if state == "corrupt":  # never served: set aside (kept to inspect), then rerun
                aside = set_aside(study.case_file(c.id))
                echo(f"case {c.id}: {study.case_file(c.id).name} {why}; moved to {aside.name}")
        states = {cid: state for cid, (state, _) in report.items()}
        todo = [c for c in study.cases if force or states[c.id] != "done"]
        skipped = [c.id for c in study.cases if c not in todo]
        if skipped:
            echo(f"{len(skipped)} of {len(study.cases)} cases already done (use --force to rerun)")
        done, failed, interrupted, timings = [], [], False, {}
        if todo:
            done, failed, interrupted, timings = _run_cases(
                study,
                todo,
                workers,
                scheduler,
                fail_fast,
                threads,
                echo,
                connect_timeout,
                costs,
                task,
            )
        from lsmstudy.study.combine import write_combined

        # every case is in study.nc, done or not (a study whose every case failed has one too,
        # with each failure's message)
        combined = write_combined(study, timings.pop("datasets", None))
    wall = time.perf_counter() - t_start
    n_orphans = len(orphans(study))
    return RunSummary(done, failed, skipped, interrupted, wall, combined, timings, n_orphans)


ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx|inproc)://)?(?:\[[0-9a-fA-F:.]+\]|[\w.\-]+):\d+/?")


def _connect(scheduler: str, connect_timeout: float):
    """A client on ``scheduler``, or SchedulerUnreachable within about ``connect_timeout``.

    The client is made in a thread that is abandoned at the deadline: a service that is not a
    dask scheduler (an HTTP server) accepts the connection and never answers the handshake,
    which distributed's own timeout does not cover. Any error of the attempt (a TLS address
    without certificates, a reply that is not dask's) is the same refusal, as one line."""
    import threading

    from distributed import Client

    if not ADDRESS.fullmatch(scheduler):
        raise SchedulerUnreachable(
            f"--scheduler {scheduler!r}: not a scheduler address; give tcp://HOST:PORT"
        )
    _refused_at_once(scheduler, connect_timeout)
    got: dict = {}

    def attempt():
        try:
            got["client"] = Client(scheduler, timeout=f"{connect_timeout}s", set_as_default=False)
        except BaseException as exc:  # noqa: BLE001 - reported below as one line
            got["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True, name="lsmstudy-connect")
    thread.start()
    thread.join(connect_timeout + 2.0)
    if "client" in got:
        return got["client"]
    exc = got.get("error")
    why = "no answer" if exc is None else f"{type(exc).__name__}: {str(exc)[:200]}"
    raise SchedulerUnreachable(
        f"--scheduler {scheduler}: no dask scheduler answered within {connect_timeout:g} s "
        f"({why}); check the address and that 'dask scheduler' runs there",
        hung=thread.is_alive(),
    )


def _refused_at_once(scheduler: str, connect_timeout: float) -> None:
    """A tcp:// address whose port refuses the connection is said at once: distributed's
    client retries a refused connection until its timeout (issue 36: the whole 20 s)."""
    import socket

    if not scheduler.startswith("tcp://") and "://" in scheduler:
        return  # tls, ws...: their own handshake, left to distributed
    host, _, port = scheduler.split("://", 1)[-1].rstrip("/").rpartition(":")
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port)), timeout=min(connect_timeout, 5.0)):
            return
    except ConnectionRefusedError:
        raise SchedulerUnreachable(
            f"--scheduler {scheduler}: the connection was refused (nothing listens on port "
            f"{port} of {host}); check the address and that 'dask scheduler' runs there"
        ) from None
    except (OSError, ValueError):
        return  # a time-out or a name not found: distributed's attempt says it, in its time


def worker_count(n_tasks: int, workers: int | None, cores: int) -> tuple[int, str]:
    """Local workers: one per core, never more than the tasks; ``workers`` asks for a number,
    which is still capped at the tasks (a worker without a task only costs its start-up).
    Returns (workers, a note when the number asked for was lowered or exceeds the cores)."""
    n_tasks = max(1, n_tasks)
    if not workers:
        return max(1, min(cores, n_tasks)), ""
    n = min(workers, n_tasks)
    note = ""
    if n < workers:
        note = f"--workers {workers}: {plural(n_tasks, 'case')} to run, so {plural(n, 'worker')}"
    elif n > cores:
        note = f"--workers {workers} on {plural(cores, 'core')}: the workers share the cores"
    return n, note


def _variant_names(needed) -> str:
    """("rotation, damped", ...) of (rotation, damping) pairs, for the log."""
    return "; ".join(
        f"{'rotation' if r else 'no rotation'}, {'damped' if d else 'undamped'}" for r, d in needed
    )


def _cluster(n_todo, workers, scheduler, threads, echo, connect_timeout=20.0):
    """A client on the given scheduler, or on a local cluster of processes."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = _connect(scheduler, connect_timeout)
        n_workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
        per_case = threads or 1
        echo(f"scheduler {scheduler}: {plural(n_workers, 'worker')}")
        return client, None, per_case
    cores = os.cpu_count() or 1
    n_workers, note = worker_count(n_todo, workers, cores)
    if note:
        echo(note)
    # one case per core; a study with fewer cases than cores gives each case the spare cores
    per_case = threads or max(1, cores // n_workers)
    # the workers start with Ctrl-C ignored (a Python process keeps an inherited SIG_IGN), so
    # that only this process handles it: it stops the cluster and says so, with no worker's
    # traceback on the terminal
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",
            silence_logs=40,
            # each worker's numba pool is as large as its cases use, so no idle OpenMP thread
            # competes for the cores with the other workers
            env={"NUMBA_NUM_THREADS": str(per_case), "OMP_NUM_THREADS": str(per_case)},
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    # not the default client: xarray would then lock each netCDF write through the scheduler
    client = Client(cluster, set_as_default=False)
    echo(f"local cluster: {plural(n_workers, 'worker')} x {plural(per_case, 'numba thread')} each")
    return client, cluster, per_case


def _case_dataset(study, payload):
    """A finished case's Dataset, with the client's versions and the study's name."""
    from lsmstudy.run.dataset import make_dataset

    attrs = {**versions(), **payload["attrs"]}
    attrs["study_name"] = study.name
    attrs["git_commit"] = git_commit()
    return make_dataset(payload["data"], payload["coords"], payload["case"], attrs)


def _compile_first(todo, echo) -> None:
    """On a local cluster, compile the variants (rotation, damping) these cases run once here,
    into the cache, so that the workers only load them (nothing where the cache is off: a
    compile here would serve no worker)."""
    from lsmstudy.kernels.cache import enabled as cache_enabled
    from lsmstudy.kernels.warm import is_warm
    from lsmstudy.run.simulate import variant, warm_up

    if not cache_enabled():
        echo(
            "LSMSTUDY_NUMBA_CACHE=0: every worker process compiles the numba kernels itself "
            "before its first case (leave the cache on for studies)"
        )
        return
    needed = sorted({variant(c.case) for c in todo})
    if not is_warm(needed):
        echo(
            "compiling the numba kernels into the cache (once per lsmstudy version, machine "
            f"and variant; the workers then load them): {_variant_names(needed)}"
        )
        echo(f"compiled in {warm_up(needed):.0f} s")


def _submit(client, groups, per_case: int, task=None) -> dict:
    """{future: its cases}: a case alone as one task, several small ones as a batch task."""
    futures = {}
    for batch in groups:
        if len(batch) == 1:
            c = batch[0]
            fut = client.submit(
                task or run_case_task, c.case, c.id, per_case, key=f"case-{c.id}", pure=False
            )
        else:
            fut = client.submit(
                run_batch_task,
                [(c.case, c.id) for c in batch],
                per_case,
                task,
                key=f"cases-{batch[0].id}-{len(batch)}",
                pure=False,
            )
        futures[fut] = batch
    return futures


def _file(study, c, kind: str, payload, timings: dict) -> bool:
    """Write one case's result as it came back: its case file (True), or its failure record
    (False)."""
    from lsmstudy.run.dataset import write_netcdf
    from lsmstudy.study.combine import reduced

    if kind != "ok":
        payload["swept"] = c.swept
        atomic_text(study.failed_file(c.id), json.dumps(payload, indent=1))
        return False
    t_w = time.perf_counter()
    ds = _case_dataset(study, payload)
    write_netcdf(ds, study.case_file(c.id))
    timings["write"] += time.perf_counter() - t_w
    timings["case_wall"].append(float(ds["wall_time"]))
    timings["datasets"][c.id] = reduced(ds)
    study.failed_file(c.id).unlink(missing_ok=True)
    return True


def _run_cases(
    study,
    todo,
    workers,
    scheduler,
    fail_fast,
    threads,
    echo,
    connect_timeout=20.0,
    costs=None,
    task=None,
):
    """Submit, collect and write: (done ids, failed ids, interrupted, timings).

    ``timings``: startup, loop, write and per-case wall times (s), and the finished cases'
    reduced datasets for ``study.nc``.
    """
    from distributed import as_completed

    t0 = time.perf_counter()
    done, failed = [], []
    timings = {"write": 0.0, "case_wall": [], "datasets": {}}
    if not scheduler:
        _compile_first(todo, echo)
    client, cluster, per_case = _cluster(
        len(todo), workers, scheduler, threads, echo, connect_timeout
    )
    echo(f"dashboard: {client.dashboard_link}")
    echo(f"{len(todo)} cases to run; results in {study.cases_dir}")
    progress = Progress(len(todo))
    timings["startup"] = time.perf_counter() - t0
    t_loop = last_draw = time.perf_counter()
    futures = {}
    interrupted = False
    try:
        n_workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
        futures = _submit(client, batches(todo, costs, n_workers), per_case, task)
        pending = set(futures)
        timings["tasks"] = len(futures)

        def running() -> int:
            return min(sum(len(futures[f]) for f in pending), n_workers)

        progress.show(0, 0, running())
        ready = as_completed(list(futures), loop=client.loop)
        while pending:
            if not ready.has_ready():
                time.sleep(0.05)
                if time.perf_counter() - last_draw > 1.0:  # the clock of the ETA moves on
                    progress.show(len(done), len(failed), running())
                    last_draw = time.perf_counter()
                continue
            finished = ready.next_batch(block=False)
            pending -= set(finished)
            stop = False
            for fut in finished:
                batch = futures[fut]
                try:
                    results = fut.result()
                    if len(batch) == 1:
                        results = [results]
                except Exception as exc:  # the worker died, or the task could not run
                    results = [("failed", failure_record(c.id, exc, "error")) for c in batch]
                for c, (kind, payload) in zip(batch, results, strict=True):
                    if _file(study, c, kind, payload, timings):
                        done.append(c.id)
                    else:
                        failed.append(c.id)
                        stop = stop or fail_fast
                fut.release()
            progress.show(len(done), len(failed), running())
            last_draw = time.perf_counter()
            if stop:
                for fut in pending:
                    fut.cancel()
                pending = set()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        timings["loop"] = time.perf_counter() - t_loop
        progress.close()
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
    return done, failed, interrupted, timings
