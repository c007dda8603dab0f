"""The speed-accuracy trade, measured: ``lsmstudy converge`` (issue 9).

A convergence file is a study file whose ``[sweep]`` is replaced by a ``[converge]`` section::

    [converge]
    particles_per_void = [3.54, 5, 7.07, 10, 14.1]  # d = voids.diameter / n
    conventions = ["griffith", "strength"]         # the d lever under each refinement rule
    time_step_factor = [0.05, 0.1, 0.2, 0.4, "limit"]  # C; "limit": 0.98 of the base's limit
    end_transits = [2, 4, 8, 16]                   # explicit end times, in L / c_L
    settle_tolerance = [1e-2, 1e-3, 1e-4]          # the auto end's settling test
    contact_skin = [0.1, 0.3, 1.0]                 # in d
    friction_velocity = [0.2, 0.05, 0.01]          # v_eps / drive velocity
    damping_ratio = [0.0, 0.05, 0.2]
    samples_per_record = [50, 100, 400, 1600]      # output interval = record time / n
    voids_across = [2, 4, 8]                       # width = n voids.diameter ...
    width_seeds = 3                                # ... each with this many seeds
    seeds = 8                                      # seeds 0 .. 7 of the base scene
    [[converge.combine]]                           # two levers on a grid
    particles_per_void = [5, 10]
    time_step_factor = [0.05, 0.2, 0.4]
    [[converge.tolerance]]                         # a recommendation for each set
    name = "paper figure"
    shielded_depth = 0.05                          # error in units of the output's scale
    fs_l2 = 0.03

Each lever is varied alone about the base scene (the file's scene sections); the base value
is added to each lever's levels. The finest level of a lever (most particles per void,
smallest C, longest end, tightest settling, widest skin, smallest v_eps, no damping, most
samples) is its reference; errors are against it, and against a Richardson extrapolation
where the three finest levels are in a constant ratio and converge monotonically.

The cases run on the platform of ``lsmstudy run`` (``runner.run_study``): one netCDF file per
case under ``<output>/cases``, ``study.nc``, the lock, and resume (a case is done when its
file exists). Each case's peak memory is measured on its worker (resident set high-water mark
over the process's resident set before the case, ``/proc/self/status``).

The report step writes ``<output>/converge/``: ``converge.nc`` (the whole table),
``converge.md`` (the Markdown tables and the recommendation), ``error_cost.png`` and
``pareto.png``, and ``recommendation.json``.

The package, one job per module (issue 21): ``plan`` (the levers and outputs, a convergence
file read and expanded), ``run`` (the cases on the platform, their peak memory), ``measure``
(a case's outputs, the error formulas), ``table`` (the table and its statistics),
``recommend`` (the estimated total errors and the recommendation), ``report`` (Markdown, the
plots, the report step), ``document`` (docs/accuracy.md) and ``__main__`` (its command).
"""

from __future__ import annotations

from lsmstudy.analysis.converge.document import DOC_OUTPUTS, document
from lsmstudy.analysis.converge.measure import (
    ARRIVAL_LEVEL,
    PRECURSOR_WINDOW,
    RICHARDSON_RATIO_TOL,
    measure,
    observed_order,
    relative_l2,
    richardson,
    scalar_error,
)
from lsmstudy.analysis.converge.plan import (
    CONVENTIONS,
    LEVERS,
    OUTPUTS,
    STATISTICAL,
    ConvergeError,
    Plan,
    Run,
    apply_level,
    base_level,
    finest,
    load_plan,
    order_length,
    record_time,
)
from lsmstudy.analysis.converge.recommend import (
    BASE_CONVENTION,
    conventions_of,
    format_recommendation,
    recommend,
    total_errors,
)
from lsmstudy.analysis.converge.report import (
    FLOOR,
    PLOT_OUTPUTS,
    SUMMARY_OUTPUTS,
    markdown,
    pareto_front,
    plot_error_cost,
    plot_pareto,
    report,
    summary,
)
from lsmstudy.analysis.converge.run import costs_of, measured_case_task, run_plan
from lsmstudy.analysis.converge.table import build_table, statistics

__all__ = [
    "ARRIVAL_LEVEL",
    "BASE_CONVENTION",
    "CONVENTIONS",
    "DOC_OUTPUTS",
    "FLOOR",
    "LEVERS",
    "OUTPUTS",
    "PLOT_OUTPUTS",
    "PRECURSOR_WINDOW",
    "RICHARDSON_RATIO_TOL",
    "STATISTICAL",
    "SUMMARY_OUTPUTS",
    "ConvergeError",
    "Plan",
    "Run",
    "apply_level",
    "base_level",
    "build_table",
    "conventions_of",
    "costs_of",
    "document",
    "finest",
    "format_recommendation",
    "load_plan",
    "markdown",
    "measure",
    "measured_case_task",
    "observed_order",
    "order_length",
    "pareto_front",
    "plot_error_cost",
    "plot_pareto",
    "recommend",
    "record_time",
    "relative_l2",
    "report",
    "richardson",
    "run_plan",
    "scalar_error",
    "statistics",
    "summary",
    "total_errors",
]
