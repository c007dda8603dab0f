"""``lsmstudy explore FILE``: find where shielding happens in fewer runs than a grid (issue 20).

An explore file is a study file whose ``[sweep]`` is replaced by an ``[explore]`` section::

    [explore]
    parameters = { "voids.porosity" = [0.0, 0.3], "drive.velocity" = [300.0, 1200.0] }
    points = { "voids.porosity" = 7, "drive.velocity" = 4 }   # the finest grid it may sample
    quantity = "shielded_depth"      # a scalar output, or a time series' end value; lengths are
                                     # divided by the sample length
    goal = "contour"                 # or "maximum"
    level = 0.1                      # contour: where the seed mean first reaches this
    seeds = { min = 2, max = 8, start = 0 }
    budget = 80                      # cases (or core_hours = 2.0)
    confidence = 1.96                # z of the side test (mean - level against z standard errors)
    tolerance = 0.05                 # optional: stop when every line's band is this narrow
                                     # (contour: in units of the first parameter's range;
                                     # maximum: the best node's SE, in the quantity's units)

**What it searches.** The first parameter is the one the answer lies along; every combination
of the others is a *line* (one per velocity above). The candidates are the nodes of a regular
grid (``points`` per parameter, ends included, values rounded to 12 digits so that a grid
study's cases are the same cases). Each node holds seeds ``start``, ``start + 1``, ...

- ``goal = "contour"``: on each line, the first node (in increasing order of the first
  parameter) where the seed mean reaches ``level``; the boundary is the linear interpolation
  of the means between it and the node before. A node's side is *known* when its mean is more
  than ``confidence`` standard errors from the level (the standard error from its own seeds'
  spread with 3 or more, else from the median spread of all nodes with 2 or more), or when it
  has ``max`` seeds. Each round asks, on each line, for a seed more at every node before the
  first known-above node whose side is not known, and for ``min`` seeds at the middle node of
  the bracket (the last known-below and first known-above nodes) while the bracket has nodes
  not yet sampled. It starts from both ends and the middle of every line. Between two nodes
  known below the level it samples nothing: it assumes the mean does not rise above the level
  and fall back between them (a quantity that peaks and falls, as the shielded depth can, may
  hide a crossing there; a finer ``points`` or the maximum goal is the check).
- ``goal = "maximum"``: on each line, the node of the largest seed mean; every node is sampled
  with ``min`` seeds, then a node gets a seed more while its mean plus ``confidence``
  standard errors reaches the best node's mean minus its own.

It asks for the most uncertain first (the smallest ``|mean - level| / standard error``), a
batch of two cases per worker at a time (``--workers``, else the machine's cores; with
``--scheduler`` give ``--workers`` the cluster's worker count), and stops
when nothing is asked for or the budget is spent. Every point is a case like any other (its
file under ``<output>/cases``, its id, the same cache): ``status``, ``report``, ``show``,
``open_study`` and a later ``run`` see and reuse it, and a killed run resumes without
repeating a finished case. **Determinism**: the sequence
of cases depends on the file and the batch size (twice the number of workers), not on the
order in which cases finish (each round waits for its batch).

No library fits this well enough to take on a dependency (python-adaptive's Learner2D refines
where a function changes, not where a noisy mean crosses a level, and it has no averaging
learner in two dimensions; a Gaussian-process optimiser answers the maximum goal, not the
contour one): the sampler is a bracketing search on the grid, about 150 lines.

``lsmstudy.analysis.explore.report`` writes ``<output>/explore/``: ``explore.nc`` (the
estimate on the grid: mean, standard error and seeds per node; the boundary per line with its
band; the best node per line), ``explore.md`` (the table) and ``map.png``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lsmstudy.model.case import TOP_LEVEL, CaseError, param, resolve_case
from lsmstudy.study.header import StudyError, read_file, read_header

GOALS = ("contour", "maximum")
KEYS = {
    "parameters", "points", "quantity", "goal", "level", "seeds", "budget", "core_hours",
    "confidence", "tolerance",
}  # fmt: skip
#: outputs that are lengths: divided by the sample length
LENGTHS = {"shielded_depth", "damaged_depth", "rear_crack_depth", "compressive_depth"}


class ExploreError(StudyError):
    """Bad input in an explore file: names the file and the key."""


def scalar_outputs() -> list[str]:
    """The outputs explore can search: the scalars, and the time series (their end value)."""
    from lsmstudy.run.dataset import VARIABLES

    return sorted(k for k, (dims, _, _) in VARIABLES.items() if dims in ((), ("time",)))


@dataclass
class Spec:
    """The [explore] section, checked."""

    keys: list  # dotted parameter keys, the first the one the answer lies along
    axes: list  # [np.ndarray of candidate values] per key
    quantity: str
    goal: str
    level: float
    min_seeds: int
    max_seeds: int
    seed_start: int
    budget: int | None
    core_hours: float | None
    confidence: float
    tolerance: float | None = None  # stop when every line's band is this narrow (see parse_spec)


def _grid_values(lo: float, hi: float, n: int) -> np.ndarray:
    return np.array([float(f"{v:.12g}") for v in np.linspace(lo, hi, n)])


#: the most grid points an explore file may name (as ``plan`` refuses more cases), and the
#: most that its estimate describes one by one (an even sample of a larger grid stands for it)
MAX_GRID = 100_000
ESTIMATE_POINTS = 256


def parse_spec(path, section) -> Spec:
    """Check an [explore] section; every message names the key at fault."""
    if not isinstance(section, dict):
        raise ExploreError(path, "explore", "expected a table")
    for k in section:
        if k not in KEYS:
            raise ExploreError(
                path, f"explore.{k}", f"unknown key; known: {', '.join(sorted(KEYS))}"
            )
    params = section.get("parameters")
    if not isinstance(params, dict) or not params:
        raise ExploreError(path, "explore.parameters", "name one to three keys with their bounds")
    if len(params) > 3:
        raise ExploreError(path, "explore.parameters", "at most three parameters")
    points = section.get("points", {}) or {}
    if not isinstance(points, dict):
        raise ExploreError(path, "explore.points", "expected a table of counts per parameter")
    keys, axes = [], []
    for key, bounds in params.items():
        where = f"explore.parameters.{key}"
        try:
            p = param(key)
        except CaseError as exc:
            raise ExploreError(path, where, f"is not a key: {exc.message}") from None
        if key in TOP_LEVEL or p.kind != "float" or p.choices:
            raise ExploreError(path, where, f"is not continuous (a {p.kind} key); explore "
                               "searches float keys, sweep the others")  # fmt: skip
        if (
            not isinstance(bounds, list) or len(bounds) != 2
            or any(isinstance(b, bool) or not isinstance(b, int | float) for b in bounds)
            or not bounds[0] < bounds[1]
        ):  # fmt: skip
            raise ExploreError(path, where, f"expected [low, high] with low < high, got {bounds!r}")
        lo, hi = float(bounds[0]), float(bounds[1])
        for b in (lo, hi):
            bad = (
                (p.low is not None and (b < p.low or (p.low_open and b == p.low)))
                or (p.high is not None and (b > p.high or (p.high_open and b == p.high)))
            )  # fmt: skip
            if bad:
                rng = f"{'(' if p.low_open else '['}{p.low}, {p.high}{')' if p.high_open else ']'}"
                raise ExploreError(path, where, f"{b:g} is outside the key's range {rng}")
        n = points.get(key, 9)
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ExploreError(path, f"explore.points.{key}", f"expected a count >= 2, got {n!r}")
        keys.append(key)
        axes.append(_grid_values(lo, hi, n))
    for key in points:
        if key not in params:
            raise ExploreError(path, f"explore.points.{key}", "is not one of the parameters")
    n_grid = math.prod(a.size for a in axes)
    if n_grid > MAX_GRID:
        raise ExploreError(
            path, "explore.points", f"a grid of {n_grid:,} points, more than {MAX_GRID:,}"
        )
    quantity = section.get("quantity", "shielded_depth")
    if quantity not in scalar_outputs():
        raise ExploreError(path, "explore.quantity", f"{quantity!r} is not a scalar output; "
                           f"outputs: {', '.join(scalar_outputs())}")  # fmt: skip
    goal = section.get("goal", "contour")
    if goal not in GOALS:
        raise ExploreError(path, "explore.goal", f"{goal!r} is not one of {', '.join(GOALS)}")
    level = section.get("level")
    if goal == "contour" and (
        isinstance(level, bool) or not isinstance(level, int | float) or not math.isfinite(level)
    ):
        raise ExploreError(
            path, "explore.level", f"a contour needs a level (a number), got {level!r}"
        )
    seeds = section.get("seeds", {}) or {}
    if not isinstance(seeds, dict) or not set(seeds) <= {"min", "max", "start"}:
        raise ExploreError(path, "explore.seeds", "expected {min, max, start}")
    lo_s, hi_s, start = seeds.get("min", 2), seeds.get("max", 8), seeds.get("start", 0)
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (lo_s, hi_s, start)) or not (
        1 <= lo_s <= hi_s
    ):
        raise ExploreError(path, "explore.seeds", f"need 1 <= min <= max, got {seeds!r}")
    budget, hours = section.get("budget"), section.get("core_hours")
    if budget is None and hours is None:
        raise ExploreError(path, "explore.budget", "give a budget in cases or core_hours")
    if budget is not None and (
        isinstance(budget, bool) or not isinstance(budget, int) or budget < 1
    ):
        raise ExploreError(path, "explore.budget", f"a count of cases >= 1, got {budget!r}")
    if hours is not None and (isinstance(hours, bool) or not isinstance(hours, int | float)
                              or hours <= 0):  # fmt: skip
        raise ExploreError(path, "explore.core_hours", f"must be > 0, got {hours!r}")
    z = section.get("confidence", 1.96)
    if isinstance(z, bool) or not isinstance(z, int | float) or z <= 0:
        raise ExploreError(path, "explore.confidence", f"must be > 0, got {z!r}")
    tol = section.get("tolerance")
    if tol is not None and (isinstance(tol, bool) or not isinstance(tol, int | float) or tol <= 0):
        raise ExploreError(path, "explore.tolerance", f"must be > 0, got {tol!r}")
    return Spec(keys, axes, quantity, goal, float(level or 0.0), lo_s, hi_s, start,
                None if budget is None else int(budget), hours, float(z),
                None if tol is None else float(tol))  # fmt: skip


@dataclass
class Sampler:
    """The bracketing search on the grid (see the module's docstring); pure, no I/O."""

    spec: Spec
    values: dict = field(default_factory=dict)  # node (index tuple) -> [values in seed order]
    _pooled: float | None = None  # the median spread, kept until the next tell
    failed: dict = field(default_factory=dict)  # node -> seeds whose case failed

    @property
    def shape(self) -> tuple:
        return tuple(len(a) for a in self.spec.axes)

    def lines(self) -> list[tuple]:
        """The index tuples of the other parameters (one line per combination)."""
        return list(itertools.product(*[range(n) for n in self.shape[1:]]))

    def node(self, i: int, line: tuple) -> tuple:
        return (i, *line)

    def n(self, node) -> int:
        return len(self.values.get(node, []))

    def tell(self, node, value: float, failed: bool = False) -> None:
        """A seed's value (NaN: the quantity is not defined there); ``failed``: its case
        failed (the node is then not asked again and is left out of the estimate)."""
        self.values.setdefault(node, []).append(math.nan if failed else float(value))
        if failed:
            self.failed[node] = self.failed.get(node, 0) + 1
        self._pooled = None

    def _finite(self, node) -> list:
        return [x for x in self.values.get(node, []) if math.isfinite(x)]

    def _pooled_sd(self) -> float:
        if self._pooled is None:
            sds = [np.std(f, ddof=1) for f in map(self._finite, self.values) if len(f) >= 2]
            self._pooled = float(np.median(sds)) if sds else math.inf
        return self._pooled

    def undefined(self, node) -> bool:
        """Sampled, and the quantity is NaN at every seed (shielded_depth without severe
        fracture), or a case of it failed: not asked again, left out of the interpolation."""
        return self.n(node) > 0 and (not self._finite(node) or node in self.failed)

    def stats(self, node) -> tuple[float, float]:
        """(mean, standard error) of a node's finite values (NaN, inf: none)."""
        v = self._finite(node)
        if not v:
            return math.nan, math.inf
        sd = float(np.std(v, ddof=1)) if len(v) >= 3 else self._pooled_sd()
        return float(np.mean(v)), sd / math.sqrt(len(v))

    def side(self, node) -> int | None:
        """+1 known above the level, -1 known below, 0 not known (or not sampled); None for
        an undefined node (``undefined``), which takes no side."""
        if self.undefined(node):
            return None
        m, se = self.stats(node)
        if math.isnan(m):
            return 0
        if self.n(node) >= self.spec.max_seeds:
            return 1 if m >= self.spec.level else -1
        if m - self.spec.confidence * se >= self.spec.level:
            return 1
        if m + self.spec.confidence * se < self.spec.level:
            return -1
        return 0

    def _urgency(self, node) -> float:
        m, se = self.stats(node)
        return abs(m - self.spec.level) / se if se > 0 else math.inf

    def requests(self) -> list[tuple]:
        """[(urgency, node, seeds wanted)] of this round, most urgent first."""
        out = []
        m_nodes = self.shape[0]
        lo = self.spec.min_seeds
        for line in self.lines():
            nodes = [self.node(i, line) for i in range(m_nodes)]
            if self.spec.goal == "maximum":
                short = [nd for nd in nodes if self.n(nd) < lo and not self.undefined(nd)]
                for nd in short:
                    out.append((-1.0, nd, lo - self.n(nd)))
                if short:
                    continue
                means = [self.stats(nd) for nd in nodes]
                if all(math.isnan(m) for m, _ in means):
                    continue
                b = int(np.nanargmax([m for m, _ in means]))
                mb, sb = means[b]
                z = self.spec.confidence
                for nd, (m, se) in zip(nodes, means, strict=True):
                    contender = not math.isnan(m) and m + z * se >= mb - z * sb
                    contender = contender and not self.undefined(nd)
                    if contender and self.n(nd) < self.spec.max_seeds:
                        out.append((abs(mb - m) / max(se + sb, 1e-300), nd, 1))
                continue
            sampled = [i for i in range(m_nodes) if self.n(nodes[i]) > 0]
            for i in sorted({0, m_nodes // 2, m_nodes - 1}):  # the start of every line
                if self.n(nodes[i]) < lo and not self.undefined(nodes[i]):
                    out.append((-1.0, nodes[i], lo - self.n(nodes[i])))
            if len(sampled) < 2:
                continue
            above = [i for i in sampled if self.side(nodes[i]) == 1]
            first = above[0] if above else m_nodes
            for i in sampled:
                if i < first and self.side(nodes[i]) == 0 and not self.undefined(nodes[i]):
                    out.append((self._urgency(nodes[i]), nodes[i], 1))
            if first < m_nodes:
                below = [i for i in sampled if i < first and self.side(nodes[i]) == -1]
                last = below[-1] if below else -1
                gap = [i for i in range(last + 1, first) if self.n(nodes[i]) == 0]
                if gap:
                    mid = gap[len(gap) // 2]
                    out.append((-0.5, nodes[mid], lo))
            else:
                # nothing known above: the nodes not sampled between sampled ones may hide a
                # crossing only where a neighbour is not known below; sample such gaps
                for a, b in zip(sampled, sampled[1:], strict=False):
                    if b - a > 1 and (self.side(nodes[a]) != -1 or self.side(nodes[b]) != -1):
                        out.append((-0.5, nodes[(a + b) // 2], lo))
        out.sort(key=lambda r: (r[0], r[1]))
        seen, uniq = set(), []
        for r in out:
            if r[1] not in seen:
                seen.add(r[1])
                uniq.append(r)
        return uniq

    def ask(self, n_cases: int) -> list[tuple]:
        """The next batch: [(node, seed index)], at most ``n_cases`` (fewer at the end)."""
        batch = []
        for _, nd, k in self.requests():
            for j in range(k):
                if len(batch) >= n_cases:
                    return batch
                batch.append((nd, self.n(nd) + j))
        return batch

    # ---- the estimate ----
    def boundary(self, line: tuple, shift: float = 0.0) -> float:
        """contour: the first-parameter value where the line's interpolated means (plus
        ``shift`` standard errors) first reach the level; inf where they never do (the error
        counts it one step past the upper bound), NaN where nothing is sampled."""
        axis = self.spec.axes[0]
        pts = [(i, *self.stats(self.node(i, line))) for i in range(len(axis))
               if not self.undefined(self.node(i, line))]  # fmt: skip
        pts = [(i, m + shift * se if shift else m) for i, m, se in pts if not math.isnan(m)]
        if not pts:
            return math.nan
        c = self.spec.level
        if pts[0][1] >= c:
            return float(axis[pts[0][0]])
        for (i0, m0), (i1, m1) in zip(pts, pts[1:], strict=False):
            if m1 >= c:
                f = (c - m0) / (m1 - m0)
                return float(axis[i0] + f * (axis[i1] - axis[i0]))
        return math.inf

    def best(self, line: tuple) -> tuple[float, float, float, float, float]:
        """(value of the best node, its mean, its standard error, and the lowest and highest
        value of the nodes that contend with it: mean + z SE reaching its mean - z SE)."""
        axis = self.spec.axes[0]
        st = [(math.nan, math.inf) if self.undefined(self.node(i, line))
              else self.stats(self.node(i, line)) for i in range(len(axis))]  # fmt: skip
        means = np.array([m for m, _ in st])
        if np.all(np.isnan(means)):
            return math.nan, math.nan, math.nan, math.nan, math.nan
        b = int(np.nanargmax(means))
        z = self.spec.confidence
        floor = means[b] - z * st[b][1]
        near = [float(axis[i]) for i, (m, se) in enumerate(st) if not math.isnan(m)
                and m + z * se >= floor]  # fmt: skip
        return float(axis[b]), float(means[b]), float(st[b][1]), min(near), max(near)

    def settled(self) -> bool:
        """Every line within ``spec.tolerance``: the contour's band (in units of the first
        parameter's range; a line that never reaches the level, at either end of its band,
        counts as settled) or the best node's standard error (in the quantity's units)."""
        tol = self.spec.tolerance
        if tol is None:
            return False
        span = float(self.spec.axes[0][-1] - self.spec.axes[0][0])
        for row in self.estimate()["lines"]:
            if self.spec.goal == "contour":
                lo, hi = row["low"], row["high"]
                if math.isinf(lo) and math.isinf(hi):
                    continue
                if not (hi - lo <= tol * span):
                    return False
            elif not (row["best_se"] <= tol):
                return False
        return True

    def estimate(self) -> dict:
        """Per line: boundary and band (contour) or best node and spread (maximum)."""
        z = self.spec.confidence
        out = []
        for line in self.lines():
            other = {k: float(self.spec.axes[j + 1][i]) for j, (k, i) in
                     enumerate(zip(self.spec.keys[1:], line, strict=True))}  # fmt: skip
            cases = sum(self.n(self.node(i, line)) for i in range(self.shape[0]))
            row = {"line": line, "at": other, "cases": cases}
            if self.spec.goal == "contour":
                # a higher mean reaches the level sooner: the band's low end is mean + z se
                row.update(boundary=self.boundary(line), low=self.boundary(line, z),
                           high=self.boundary(line, -z))  # fmt: skip
            # the best node, for both goals (for a contour: of the nodes run)
            row.update(zip(("best", "best_mean", "best_se", "best_low", "best_high"),
                           self.best(line), strict=True))  # fmt: skip
            out.append(row)
        return {"lines": out, "cases": sum(len(v) for v in self.values.values())}


def boundary_error(est: dict, truth: dict, axis: np.ndarray) -> float:
    """Mean over lines of |boundary - true boundary| / the range (a boundary past the upper
    bound counts as one grid step past it)."""
    span = float(axis[-1] - axis[0])
    step = float(axis[1] - axis[0])

    def finite(v):
        return float(axis[-1] + step) if math.isinf(v) else v

    errs = []
    for a, b in zip(est["lines"], truth["lines"], strict=True):
        key = "boundary" if "boundary" in a else "best"
        errs.append(abs(finite(a[key]) - finite(b[key])) / span)
    return float(np.mean(errs))


# ---- the platform ----
@dataclass
class Plan:
    path: Path
    text: str
    name: str
    output: Path
    base: dict
    spec: Spec


def load(path, text: str | None = None) -> Plan:
    from lsmstudy.model.case import SCHEMA

    path, text, data = read_file(path, text)
    if "sweep" in data:
        raise ExploreError(path, "sweep", "an explore file has [explore] instead of [sweep]")
    if "explore" not in data:
        raise ExploreError(path, "explore", "an explore file needs an [explore] section")
    spec = parse_spec(path, data.pop("explore"))
    name, output = read_header(path, data)
    for key in data:
        if key not in SCHEMA and key not in TOP_LEVEL:
            raise ExploreError(path, key, "unknown section")
    plan = Plan(path, text, name, output, data, spec)
    # the corners of the domain must be cases the model can build
    for corner in itertools.product(*[(a[0], a[-1]) for a in spec.axes]):
        try:
            resolve_case(case_at(plan, corner, spec.seed_start))
        except CaseError as exc:
            at = ", ".join(f"{k} = {v:g}" for k, v in zip(spec.keys, corner, strict=True))
            raise ExploreError(path, exc.key, f"{exc.message} (at {at})") from None
    return plan


def case_at(plan: Plan, values, seed: int) -> dict:
    import copy

    case = copy.deepcopy(plan.base)
    for key, v in zip(plan.spec.keys, values, strict=True):
        section, name = key.split(".", 1)
        case.setdefault(section, {})[name] = float(v)
    case["seed"] = int(seed)
    return case


def _factors(plan: Plan) -> list:
    seeds = range(plan.spec.seed_start, plan.spec.seed_start + plan.spec.max_seeds)
    return [([k], [(float(v),) for v in a]) for k, a in zip(plan.spec.keys, plan.spec.axes,
                                                            strict=True)] + [
        (["seed"], [(s,) for s in seeds])
    ]  # fmt: skip


def _study(plan: Plan, batch: list[tuple]):
    """A Study of these (node, seed index) pairs: the platform's view of explore's cases."""
    from lsmstudy.study.spec import CaseSet

    found, ids = CaseSet(plan.path, ExploreError), []
    for node, k in batch:
        values = [plan.spec.axes[j][i] for j, i in enumerate(node)]
        at = ", ".join(f"{key} = {v:g}" for key, v in zip(plan.spec.keys, values, strict=True))
        swept = {key: float(v) for key, v in zip(plan.spec.keys, values, strict=True)}
        swept["seed"] = plan.spec.seed_start + k
        case = case_at(plan, values, plan.spec.seed_start + k)
        ids.append(found.add(case, swept, f"at {at}"))
    return found.study(plan.text, plan.name, plan.output, plan.base, _factors(plan)), ids


def as_study(path, text: str | None = None):
    """The explore file as a Study for ``status``, ``report``, ``show`` and ``open_study``:
    every grid point and seed whose case has run (or failed) in its output, in grid order (the
    sequence explore ran them in depends on the batch size; the set does not)."""
    plan = load(path, text)
    nodes = itertools.product(*[range(len(a)) for a in plan.spec.axes])
    pairs = [(nd, k) for nd in nodes for k in range(plan.spec.max_seeds)]
    study, _ = _study(plan, pairs)
    names = {f.name for f in study.cases_dir.glob("*")} if study.cases_dir.is_dir() else set()
    study.cases = [c for c in study.cases
                   if f"{c.id}.nc" in names or f"{c.id}.failed.json" in names]  # fmt: skip
    for i, c in enumerate(study.cases):
        c.index = i
    return study


def value_of(ds, quantity: str) -> float:
    arr = np.asarray(ds[quantity].values, float)
    v = float(arr[-1] if arr.ndim else arr)  # a time series: its end value
    if quantity in LENGTHS:
        v /= float(ds["sample_length"].values)
    return v


def estimate(plan: Plan) -> dict:
    """What a search will cost, before it starts: every grid point's case (its first seed; an
    even sample of ``ESTIMATE_POINTS`` of a larger grid) costed by ``study.cost`` (``lsmstudy
    plan``'s estimate), and the most cases it can run
    (every point at its most seeds, or the budget, whichever is less) at their mean cost; and
    the cases of a round (``2 x workers``, as ``explore`` asks them)."""
    from lsmstudy.study.cost import case_cost, describe_cases

    nodes = list(itertools.product(*[range(len(a)) for a in plan.spec.axes]))
    shown = nodes
    if len(nodes) > ESTIMATE_POINTS:  # an even sample, the corners among them
        pick = np.unique(np.linspace(0, len(nodes) - 1, ESTIMATE_POINTS).round().astype(int))
        shown = [nodes[i] for i in pick]
    study, _ = _study(plan, [(nd, 0) for nd in shown])

    def where(c, exc):
        return ExploreError(plan.path, exc.key, f"{exc.message} (at {c.swept})")

    costs = [case_cost(sz) for sz in describe_cases(study.cases, where).values()]
    mean = sum(costs) / len(costs)
    most = len(nodes) * plan.spec.max_seeds
    if plan.spec.budget is not None:
        most = min(most, plan.spec.budget)
    core_s = most * mean
    if plan.spec.core_hours is not None:
        core_s = min(core_s, plan.spec.core_hours * 3600)
    return {"points": len(nodes), "per_case": (min(costs), mean, max(costs)), "most": most,
            "core_s": core_s}  # fmt: skip


def explore(plan: Plan, workers=None, scheduler=None, threads=None, echo=print) -> Sampler:
    """Run the search on the platform (resumable); returns the sampler with every value."""
    import os

    from lsmstudy.run.dataset import open_dataset
    from lsmstudy.study.cost import case_cost, describe_cases
    from lsmstudy.study.provenance import failure_line
    from lsmstudy.study.runner import run_study

    sp = Sampler(plan.spec)
    n_workers = workers or (os.cpu_count() or 1)
    batch_size = 2 * n_workers
    spent_cases, spent_core_s = 0, 0.0
    round_no = 0
    visited: list[tuple] = []
    failed_pairs: set = set()
    while True:
        left = math.inf if plan.spec.budget is None else plan.spec.budget - spent_cases
        if left <= 0:
            echo(f"budget of {plan.spec.budget} cases spent")
            break
        if sp.settled():
            echo(f"every line within the tolerance ({plan.spec.tolerance:g})")
            break
        batch = sp.ask(int(min(batch_size, left)))
        if not batch:
            break
        visited += batch
        # every case so far, in grid order (as_study's): run_study skips the finished ones,
        # and study.nc holds them all; a failed one is not run again
        order = sorted(p for p in visited if p not in failed_pairs)
        order = sorted({*order, *batch})
        study, all_ids = _study(plan, order)
        id_of = dict(zip(order, all_ids, strict=True))
        ids = [id_of[pair] for pair in batch]
        if plan.spec.core_hours is not None:
            new = [c for c in study.cases if c.id in set(ids)]

            def where(c, exc):
                return ExploreError(plan.path, exc.key, f"{exc.message} (at {c.swept})")

            costs = {cid: case_cost(sz) for cid, sz in describe_cases(new, where).items()}
            if spent_core_s + sum(costs.values()) > plan.spec.core_hours * 3600 and spent_cases:
                echo(f"core-hour budget ({plan.spec.core_hours:g} h) reached")
                break
            spent_core_s += sum(costs.values())
        # the platform's own lines would repeat every round; its compile notice is kept
        summary = run_study(study, workers=workers, scheduler=scheduler, threads=threads,
                            echo=lambda line: echo(line) if "compil" in line else None)  # fmt: skip
        if summary.interrupted:
            raise KeyboardInterrupt
        failed_ids = set(summary.failed)
        for pair, cid in zip(batch, ids, strict=True):
            f = study.case_file(cid)
            if cid in failed_ids or not f.exists():
                status, first = failure_line(study, cid)
                echo(f"  failed {cid} ({status}): {first}; its point is left out")
                sp.tell(pair[0], math.nan, failed=True)
                failed_pairs.add(pair)
                continue
            sp.tell(pair[0], value_of(open_dataset(f), plan.spec.quantity))  # NaN stays NaN
        spent_cases += len(batch)
        round_no += 1
        echo(f"round {round_no}: {len(batch)} cases ({len(summary.done)} run now), "
             f"{spent_cases} in all; {progress_line(sp)}")  # fmt: skip
    return sp


def progress_line(sp: Sampler) -> str:
    est = sp.estimate()["lines"]
    parts = []
    for row in est:
        at = ", ".join(f"{v:g}" for v in row["at"].values()) or "-"
        if sp.spec.goal == "contour":
            b = row["boundary"]
            parts.append(f"{at}: {'none' if math.isinf(b) else f'{b:.3g}'}")
        else:
            parts.append(f"{at}: best {row['best']:.3g}")
    return "; ".join(parts)


# ---- what it writes ----
def dataset(sp: Sampler):
    """explore.nc: the estimate on the grid and per line."""
    import xarray as xr

    spec = sp.spec
    dims = [k.replace(".", "_") for k in spec.keys]
    shape = sp.shape
    mean = np.full(shape, np.nan)
    se = np.full(shape, np.nan)
    n = np.zeros(shape, np.int64)
    for node in itertools.product(*[range(k) for k in shape]):
        m, e = sp.stats(node)
        mean[node], se[node], n[node] = m, e if math.isfinite(e) else np.nan, sp.n(node)
    coords = {d: a for d, a in zip(dims, spec.axes, strict=True)}
    ds = xr.Dataset(
        {
            "mean": (dims, mean, {"long_name": f"seed mean of {spec.quantity}"}),
            "standard_error": (dims, se, {"long_name": "standard error of the mean"}),
            "seeds": (dims, n, {"long_name": "seeds run at the node"}),
        },
        coords=coords,
    )
    est = sp.estimate()["lines"]
    line_dims = dims[1:] or ["line"]
    line_shape = shape[1:] or (1,)
    keys = ("best", "best_mean", "best_se", "best_low", "best_high")
    if spec.goal == "contour":
        keys = ("boundary", "low", "high", *keys)
    for key in keys:
        arr = np.array([row[key] for row in est], float).reshape(line_shape)
        ds[key] = (line_dims, arr)
    ds.attrs.update(
        quantity=spec.quantity, goal=spec.goal, level=spec.level, cases=sp.estimate()["cases"],
        parameters=", ".join(spec.keys), confidence=spec.confidence,
        note="boundary: inf where the level is never reached on the line",
    )  # fmt: skip
    return ds


def markdown(sp: Sampler) -> str:
    spec = sp.spec
    est = sp.estimate()
    scale = " / L" if spec.quantity in LENGTHS else ""
    lines = [f"# explore: {spec.quantity}{scale}, goal {spec.goal}"
             + (f" (level {spec.level:g})" if spec.goal == "contour" else ""),
             "", f"{est['cases']} cases.", ""]  # fmt: skip
    others = spec.keys[1:]

    def f(v):
        return "not reached" if math.isinf(v) else "-" if math.isnan(v) else f"{v:.4g}"

    head = f"| {' | '.join(others) or '-'} | "
    cols = 4
    if spec.goal == "contour":
        head += f"{spec.keys[0]} at the level | band (+-{spec.confidence:g} SE) | "
        cols += 2
    head += f"best {spec.keys[0]} (contenders) | its mean +- SE | cases |"
    rule = "| " + " | ".join(["---"] * (len(others) or 1)) + " |" + " --- |" * (cols - 1)
    lines += [head, rule]
    for row in est["lines"]:
        at = " | ".join(f"{v:g}" for v in row["at"].values()) or "-"
        cells = [at]
        if spec.goal == "contour":
            cells += [f(row["boundary"]), f"{f(row['low'])} to {f(row['high'])}"]
        cells += [
            f"{f(row['best'])} ({f(row['best_low'])} to {f(row['best_high'])})",
            f"{f(row['best_mean'])} +- {f(row['best_se'])}",
            str(row["cases"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def least_certain(sp: Sampler) -> str:
    est = sp.estimate()["lines"]
    if sp.spec.goal == "contour":

        def width(r):
            lo, hi = r["low"], r["high"]
            return (hi - lo) if math.isfinite(hi) and math.isfinite(lo) else math.inf

        row = max(est, key=width)
        at = ", ".join(f"{k} = {v:g}" for k, v in row["at"].items()) or "the line"
        return f"the boundary is least certain at {at} (band {row['low']:.3g} to {row['high']:.3g})"
    row = max(est, key=lambda r: r["best_se"] if math.isfinite(r["best_se"]) else -1)
    at = ", ".join(f"{k} = {v:g}" for k, v in row["at"].items()) or "the line"
    return f"the best value is least certain at {at} (SE {row['best_se']:.3g})"
