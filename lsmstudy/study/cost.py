"""What a study will cost before it runs: each case's size, its core-seconds, the flyer notes.

The one estimate that ``plan`` prints, that ``run`` and ``converge`` batch by, and that the
runner's guided scheduling shrinks its batches with. Cases are described (``model.scene.
describe``: sites, particles, steps; it raises what building would) once per swept point.
"""

from __future__ import annotations

import json
import os

# particle-steps per second of one core with rotation, fracture and contacts on.
# benchmarks/README.md: 16 M for the 160,000-site lattice with rotation, 1.12x that with
# fracture and contacts; a small case (3,300 sites, 400 output samples) runs at about 6 M in its
# time loop, the outputs weighing more. 8 M is between the two.
PLAN_RATE = 8e6


def expected_steps(size: dict) -> int:
    """The steps a case is expected to take (``plan``'s "steps").

    An explicit end time is its steps. An auto end (``run.simulation``) is checked every
    quarter of the settling window ``2 L / c_L`` and stops at the first check, once the
    free-surface record is complete, whose end state equals the state one window before: so
    no earlier than the record's end or one window, whichever is later, rounded up to a check;
    and the damage still moving then (the release waves' last breaks) takes about two more
    checks. The estimate is that, capped at max_end_time. Measured over 34 settled runs
    (docs/study-file.md, "Commands"): they took 0.5 to 6.8 times it (1.06 to 14.5 times the
    earliest end alone): an undamaged run settles at the record's end, a porous one still
    breaking settles windows later.
    """
    n_min = size["n_steps"]
    if not size.get("auto_end"):
        return n_min
    per_check = max(1, round(size["settle_window"] / 4 / size["time_step"]))
    first = -(-max(n_min, 4 * per_check) // per_check) * per_check
    return int(min(first + 2 * per_check, size["max_steps"]))


def case_cost(size: dict) -> float:
    """Estimated core-seconds of one case from its description (the sites that run x expected
    steps / PLAN_RATE): a case on a periodic strip (``model.strip``) runs the strip's sites."""
    return size.get("run_sites", size["n_sites"]) * expected_steps(size) / PLAN_RATE


def case_costs(sizes: dict) -> dict:
    """{case id: :func:`case_cost`} of :func:`describe_cases`' sizes, each size costed once
    (a swept point's cases share theirs: the same dict)."""
    memo, out = {}, {}
    for cid, size in sizes.items():
        cost = memo.get(id(size))  # every size is alive in ``sizes``: no id is reused
        if cost is None:
            cost = memo[id(size)] = case_cost(size)
        out[cid] = cost
    return out


def strip_lines(sizes: dict) -> list[str]:
    """What the narrowest periodic strip saves a study, for ``plan`` (no line where no case
    runs on one). ``sizes``: {case id: ``model.scene.describe``}."""
    on = [s for s in sizes.values() if s.get("run_sites", s["n_sites"]) < s["n_sites"]]
    if not on:
        return []
    full = sum(s["n_sites"] * expected_steps(s) for s in on) / PLAN_RATE
    run = sum(s["run_sites"] * expected_steps(s) for s in on) / PLAN_RATE
    widths = sorted({(s["strip_columns"], s["n_cols"]) for s in on})
    cols = ", ".join(f"{m} of {n}" for m, n in widths[:3]) + (", ..." if len(widths) > 3 else "")
    n = len(on)
    return [
        f"strip: {n} case{'s' if n != 1 else ''} with nothing random across the width "
        f"{'run' if n != 1 else 'runs'} on a periodic strip ({cols} columns; outputs reported "
        f'for the whole width; numerics.strip = "off" runs the whole width): about '
        f"{full:.3g} core-s become {run:.3g}, saving {full - run:.3g} core-s "
        f"({1 - run / full:.0%} of theirs)"
    ]


# bytes per particle of a running case (benchmarks/README.md, "Memory": 260 measured, 300 the
# target), plus its records: 8 bytes per value per sample, 24 per particle per snapshot
BYTES_PER_PARTICLE = 300
SNAPSHOT_BYTES = 24
SERIES = 12  # the time series of a case besides its probes' two each (the energy ledger...)


def case_memory(case: dict, size: dict) -> float:
    """Estimated peak bytes of one case: its particles, its time series, its snapshots."""
    out = case["outputs"]
    end = size["max_end_time"]
    interval = out["output_interval"]
    if interval == "auto":
        interval = end / 400
    samples = end / max(float(interval), size["time_step"]) + 2
    series = samples * (SERIES + 2 * out["n_probes"]) * 8
    snaps = out["snapshots"]
    n_snaps = len(snaps) if isinstance(snaps, list) else int(snaps)
    return size["n_sites"] * (BYTES_PER_PARTICLE + n_snaps * SNAPSHOT_BYTES) + series


def physical_memory() -> float:
    """This machine's memory in bytes (16 GiB where it cannot be read)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 16.0 * 2**30


def point_key(case) -> str:
    """A case's swept point: the JSON of its parameters but the seed."""
    return json.dumps({k: v for k, v in case.case.items() if k != "seed"}, sort_keys=True)


def flyer_key(case) -> str:
    """What a case's flyer note is made of: the JSON of its drive, material and d."""
    c = case.case
    return json.dumps([c["drive"], c["material"], c["sample"]["particle_diameter"]], sort_keys=True)


def describe_cases(cases, where, max_memory: float | None = None, key=point_key) -> dict:
    """{case id: scene.describe(case)}, described once per swept point.

    The seeds of a point share the lattice and the clock, and their voids differ only by
    chance, so each point's first seed places its voids (which checks that the porosity can be
    reached) and stands for the particle count of the others. A seed that cannot reach it fails
    alone in the run. ``where(case, exc)`` turns a CaseError into the caller's error.
    ``key(case)``: equal exactly where :func:`point_key` is (``spec.Study.point_key``: the
    same, cheaper).
    """
    from lsmstudy.model.case import CaseError
    from lsmstudy.model.scene import describe

    sizes, memo = {}, {}
    for c in cases:
        point = key(c)
        try:
            if point not in memo:
                if max_memory is not None:  # the size first, before voids allocate anything
                    _check_memory(c.case, describe(c.case, check_voids=False), max_memory)
                memo[point] = describe(c.case)
        except CaseError as exc:
            raise where(c, exc) from None
        except (ArithmeticError, ValueError) as exc:  # numbers the model cannot compute with
            raise where(
                c,
                CaseError(
                    "",
                    f"the case cannot be built ({type(exc).__name__}: {exc}); a value is far "
                    "outside what the model takes (a unit slip?)",
                ),
            ) from None
        sizes[c.id] = memo[point]
    return sizes


def _check_memory(case: dict, size: dict, limit: float) -> None:
    from lsmstudy.model.case import CaseError

    need = case_memory(case, size)
    if need > limit:
        raise CaseError(
            "sample",
            f"{size['n_sites']:,} particles and {size['max_steps']:,} steps need about "
            f"{need / 2**30:.3g} GiB, more than the limit of {limit / 2**30:.3g} GiB "
            "(--max-memory GIB raises it; the default is this machine's memory)",
        )


def flyer_notes(cases, key=flyer_key) -> list[str]:
    """One line per distinct flyer of another material: what the lattice made of it (each
    distinct drive and material built once: a study may hold many thousand cases).
    ``key(case)``: equal exactly where :func:`flyer_key` is."""
    from lsmstudy.model.scene import flyer_note

    seen, said = set(), []
    for c in cases:
        flyer = key(c)
        if flyer in seen:
            continue
        seen.add(flyer)
        note = flyer_note(c.case)
        if note and note not in said:
            said.append(note)
    return said
