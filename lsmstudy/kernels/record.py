"""Output samples taken inside the compiled loop, for small scenes (``recorder.Recorder``).

``advance_recording`` runs the time loop (``integrate.advance``) up to a step and takes, on the
way, the output sample of every step that is a multiple of the output interval (and of the last
step of the run): the same compiled sample (``sample.take``), the same ledger arithmetic as
``recorder.Recorder.sample`` in the same order (so the same bits), and the same validity checks,
one row of ``log`` per sample. A small scene samples every few steps, and there the Python work
of a sample (and of each call into the loop) costs as much as the steps themselves; here it
costs nothing. Large scenes keep the Python samples, whose cost is small against their steps.

A row of ``log``: at the L_ indices below the step's time, the free-surface velocity, the
ledger's terms (in the order of ``state.LEDGER``), the energy error, the damage fraction, 1 if
every position and velocity is finite (else 0) and the smallest centre distance; then per
probe its mean v_x, then per probe its stress.
"""

import numba as nb

from lsmstudy.kernels.integrate import advance, booked_value, ledger_error
from lsmstudy.kernels.jit import JIT
from lsmstudy.kernels.sample import (
    S_BROKEN,
    S_FINITE,
    S_FREE_SURFACE,
    S_KINETIC,
    S_MIN_SEPARATION,
    S_STRAIN,
    SAMPLE_SIZE,
    take,
)
from lsmstudy.kernels.state import (
    ACC_CONTACT,
    BOOKED_IS_INPUT,
    LEDGER,
    N_BOOKED,
    N_STEPS,
)

# the ledger's sum below takes its "state" terms first, then the booked ones in their order:
# the order of ``LEDGER``, which ``recorder.energy_error`` follows
assert [kind for _, kind, _ in LEDGER[:2]] == ["state", "state"]
assert all(kind != "state" for _, kind, _ in LEDGER[2:])

L_TIME = 0
L_FREE_SURFACE = 1
L_LEDGER = 2  # len(LEDGER) columns
L_ERROR = L_LEDGER + len(LEDGER)
L_DAMAGE = L_ERROR + 1
L_FINITE = L_ERROR + 2
L_MIN_SEPARATION = L_ERROR + 3
L_PROBES = L_ERROR + 4  # n_probes velocities, then n_probes stresses

#: what ``advance_recording`` returns (with the rows of ``log`` then filled)
REACHED = 0  # at ``stop``
SERVE = 1  # the loop returned early: the caller grows the buffers or stops on the guard
INVALID = 2  # the last row's sample fails a validity check: the caller raises


def log_width(n_probes: int) -> int:
    return L_PROBES + 2 * n_probes


@nb.njit(**JIT)
def advance_recording(
    stop,
    per_sample,
    n_max,
    tolerance,
    min_separation,
    particles,
    slots,
    pairs,
    consts,
    boundary,
    books,
    guard,
    guard_every,
    rotation,
    fracture,
    contacts,
    target,
    n_target,
    probes,
    out,
    log,
    n_log,
    damping=None,
):
    """Steps up to step ``stop``, sampling every step that is a multiple of ``per_sample`` or
    is ``n_max`` into log[n_log:]; returns (REACHED, SERVE or INVALID, rows of ``log`` filled).

    A step ends a call of ``integrate.advance`` where the Python loop (``Simulation.run``) would
    end one, and measures for a sample where it would (``Simulation.advance``). A sample is
    ``recorder.Recorder.sample`` with its checks (``Simulation.check_validity``): INVALID where
    a position or velocity is not finite, the energy error exceeds ``tolerance`` or two
    particles are closer than ``min_separation``. The guard's initial total and scale are
    updated as a Python sample updates them; the first sample of a run is the Python one.
    ``target``, ``probes`` (the Probes bundle) and ``out`` as ``sample.take``.
    """
    counts = pairs.counts
    acc = books.acc
    n_probes = probes.member_start.shape[0] - 1
    per_member = probes.per_member
    steps = counts[N_STEPS]
    while steps < stop:
        end = min((steps // per_sample + 1) * per_sample, stop)
        sampled = end % per_sample == 0 or end == n_max
        n = end - steps
        done = advance(
            n_steps=n,
            particles=particles,
            slots=slots,
            pairs=pairs,
            consts=consts,
            boundary=boundary,
            books=books,
            guard=guard,
            guard_every=guard_every,
            rotation=rotation,
            fracture=fracture,
            contacts=contacts,
            measure=sampled,
            damping=damping,
        )
        steps = counts[N_STEPS]
        if done < n:
            return SERVE, n_log
        if not sampled:
            continue
        take(
            particles=particles,
            slots=slots,
            pairs=pairs,
            consts=consts,
            books=books,
            rotation=rotation,
            contacts=contacts,
            target=target,
            rear_idx=boundary.rear_idx,
            probes=probes,
            out=out,
            damping=damping,
        )
        row = log[n_log]
        n_log += 1
        row[L_TIME] = steps * consts.dt
        row[L_FREE_SURFACE] = out[S_FREE_SURFACE]
        kinetic = out[S_KINETIC]
        strain = out[S_STRAIN] + acc[ACC_CONTACT]
        row[L_LEDGER] = kinetic
        row[L_LEDGER + 1] = strain
        total = 0.0
        total += kinetic
        total += strain
        work = 0.0
        for q in range(N_BOOKED):
            value = booked_value(acc, q)
            row[L_LEDGER + 2 + q] = value
            if BOOKED_IS_INPUT[q]:
                work += value
            else:
                total += value
        err = ledger_error(total, work, guard)
        row[L_ERROR] = err
        row[L_DAMAGE] = out[S_BROKEN] / n_target if n_target > 0 else 0.0
        row[L_FINITE] = out[S_FINITE]
        row[L_MIN_SEPARATION] = out[S_MIN_SEPARATION]
        for p in range(n_probes):
            row[L_PROBES + p] = out[SAMPLE_SIZE + p]
            row[L_PROBES + n_probes + p] = -out[SAMPLE_SIZE + n_probes + p] * per_member[p]
        if out[S_FINITE] != 1.0 or err > tolerance or out[S_MIN_SEPARATION] < min_separation:
            return INVALID, n_log
    return REACHED, n_log
