"""A process's numba threads for one run, and what its compile took (no numba at import).

``run.simulation`` runs with them and records ``compile_time``; ``run.simulate.warm_up``
measures the compile into ``_COMPILE_TIME``.
"""

from __future__ import annotations

_COMPILE_TIME: list[float] = []


def compile_time() -> float:
    """Seconds this process's warm-ups took, every variant they compiled (NaN before one ran)."""
    return _COMPILE_TIME[0] if _COMPILE_TIME else float("nan")


class numba_threads:
    """Run with numba on ``threads`` threads (None: as many as it has) and give the process back
    its own count."""

    def __init__(self, threads: int | None):
        self.threads = threads
        self.saved: int | None = None

    def __enter__(self):
        import numba

        # saved even without a count: the loop's Governor may change it
        self.saved = numba.get_num_threads()
        if self.threads:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))

    def __exit__(self, *exc):
        if self.saved is not None:
            import numba

            numba.set_num_threads(self.saved)


def free_cores(sample: float = 0.02) -> float:
    """The cores not busy now: the machine's idle share over ``sample`` seconds (Linux's
    /proc/stat) times the cores this process may use; elsewhere, those cores less the 1-minute
    load average."""
    import os
    import time

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cores = cores or 1

    def idle_total():
        with open("/proc/stat") as f:
            v = [float(t) for t in f.readline().split()[1:]]
        return v[3] + (v[4] if len(v) > 4 else 0.0), sum(v)

    try:
        i0, t0 = idle_total()
        time.sleep(sample)
        i1, t1 = idle_total()
        share = (i1 - i0) / (t1 - t0) if t1 > t0 else 1.0
        return min(float(cores), share * (os.cpu_count() or cores))
    except (OSError, ValueError, IndexError):
        try:
            return max(0.0, cores - os.getloadavg()[0])
        except OSError:
            return float(cores)


class Governor:
    """Threads that never make a run slower: the loop's segments run on ``threads`` threads or
    on one, whichever gives more steps a second now.

    Each parallel region waits for its slowest thread, so where another process holds a core a
    region lasts until the descheduled thread is given it again (measured: 25 to 38 times
    slower than one thread on a loaded 2-core machine, issue 22). A run's results are the same
    bits on any number of threads (tests/test_parallel.py), so the count may change between
    any two segments of the loop. The governor starts on ``threads`` where that many cores are
    free (``free_cores``), else on one; it times each segment (wall seconds a step), runs a
    probe of ``PROBE_STEPS`` steps on the other count from time to time, and keeps the faster.
    A count that lost is probed again after twice as many steps as the time before (from
    ``REPROBE_STEPS`` to ``MAX_BACKOFF``), so a stalled probe costs a shrinking share of a run
    that stays loaded; one that won is checked back after ``REPROBE_STEPS``, and a segment on
    several threads ``SLOWDOWN`` times slower a step than the one before brings the next probe
    forward. With ``threads`` <= 1, or with
    ``LSMSTUDY_GOVERNOR=0`` in the environment (what the tests of thread-count invariance and
    the throughput benchmarks set), it does nothing and the count stays the caller's.
    """

    PROBE_STEPS = 4
    REPROBE_STEPS = 1024
    MARGIN = 1.1  # the other count must be this much faster to take over (timing noise)
    MAX_BACKOFF = 16 * 1024
    SLOWDOWN = 2.0  # a segment on several threads this much slower than the last: probe now

    def __init__(self, threads: int, start: int | None = None):
        import os

        self.threads = max(1, int(threads))
        self.held = self.threads == 1 or os.environ.get("LSMSTUDY_GOVERNOR", "1") == "0"
        if self.held:
            start = self.threads  # never switches: the count stays the caller's
        elif start is None:
            start = self._start()
        self.current = start
        self.rate: dict[int, float] = {}  # threads -> the latest seconds a step
        self.probing = False
        self.probe = [0, 0.0]
        # on the requested count, check one thread early; on one (a loaded machine), wait
        self.next_probe = 2 * self.PROBE_STEPS if start > 1 else self.REPROBE_STEPS
        self.backoff = self.REPROBE_STEPS
        self.steps_on: dict[int, int] = {}
        self.switches = 0

    def _start(self) -> int:
        return self.threads if free_cores() >= self.threads - 0.5 else 1

    @property
    def active(self) -> bool:
        return not self.held

    def count(self) -> int:
        """The threads the next segment runs on."""
        if self.probing:
            return 1 if self.current != 1 else self.threads
        return self.current

    def plan(self, step: int, target: int) -> int:
        """The next segment's end: ``target``, or sooner where a probe is due."""
        if not self.active:
            return target
        if not self.probing and step >= self.next_probe:
            self.probing = True
            self.probe = [0, 0.0]  # its steps and seconds so far
        if self.probing:
            return min(target, step + self.PROBE_STEPS - self.probe[0])
        return min(target, self.next_probe)

    def record(self, step0: int, step1: int, seconds: float) -> None:
        """The segment from step0 to step1 took ``seconds`` on ``count()`` threads."""
        if not self.active or step1 <= step0:
            return
        n = self.count()
        self.steps_on[n] = self.steps_on.get(n, 0) + step1 - step0
        if not self.probing:
            before, self.rate[n] = self.rate.get(n), seconds / (step1 - step0)
            if n > 1 and before is not None and self.rate[n] > self.SLOWDOWN * before:
                # a load arrived (or a heavier phase): probe one thread now
                self.next_probe = step1
                self.backoff = self.REPROBE_STEPS
            return
        # a probe may come in several segments where the loop stops often (samples every
        # step or two, snapshots): its steps and seconds add up until it has PROBE_STEPS
        self.probe[0] += step1 - step0
        self.probe[1] += seconds
        if self.probe[0] < self.PROBE_STEPS:
            return
        self.rate[n] = self.probe[1] / self.probe[0]
        self.probing = False
        mine = self.rate.get(self.current)
        if mine is not None and self.rate[n] * self.MARGIN < mine:
            self.current = n  # the probe won: run on it, and check back soon
            self.switches += 1
            self.backoff = self.REPROBE_STEPS
        else:
            # it lost: probe it less often, but at least every MAX_BACKOFF steps (a load may go)
            self.backoff = min(2 * self.backoff, self.MAX_BACKOFF)
        self.next_probe = step1 + self.backoff

    def mean_threads(self) -> float:
        """The steps' mean thread count (what the run used)."""
        total = sum(self.steps_on.values())
        if not total:
            return float(self.current)
        return sum(n * s for n, s in self.steps_on.items()) / total
