"""Numba compile time on first use, and the cold start a user waits for.

    python benchmarks/compile.py            # the warm-up: cache off, into an empty cache, from it
    python benchmarks/compile.py --run      # a whole cold `lsmstudy run studies/quick.toml`
    python benchmarks/compile.py --run --tree /path/to/other/checkout   # the same for another
    python benchmarks/compile.py --beside /path/to/other/checkout   # both cold warm-ups at once

The warm-up (``run.simulate.warm_up``, the tiny case that compiles every kernel of the default
variant, rotation and damping) runs in fresh
subprocesses: once with the cache off (a pure compile), once into an empty cache folder
(compile and write), once more from that folder (load).

``--run`` runs the quick study from an empty kernel cache (a fresh machine) in a temporary
folder, on 2 workers, and times from the command to the client's compile, to the first case
done, and to the end; then once more with the cache warm (``--force``), the same cases. With
``--tree`` the checkout at that path is imported instead (PYTHONPATH), for before and after.

``--beside`` runs the cold warm-up of this checkout and of another at the same time, each into
an empty cache on a core of its own (``taskset``) with one numba thread: before and after under
the same load, as this shared machine needs; each with the CPU seconds its warm-up took, which
another process's load on the core stretches less than the wall clock. A checkout whose
``warm_up`` takes variants warms up the default one (what a study of default cases compiles),
or all four with ``--variants all``; an older one compiles them all. ``--rounds`` repeats it.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SNIPPET = "from lsmstudy.run.simulate import warm_up; print(f'{warm_up():.2f}')"
#: the same, with the CPU seconds of the warm-up (the process's, on one numba thread): what a
#: shared machine's load does not stretch the way it stretches the wall clock
CPU_SNIPPET = (
    "import time; from lsmstudy.run import simulate; c = time.process_time(); "
    "w = simulate.warm_up({which}); print(f'{{w:.2f}} {{time.process_time() - c:.2f}}')"
)
ROOT = Path(__file__).resolve().parent.parent


def timed(env: dict) -> float:
    out = subprocess.run(
        [sys.executable, "-c", SNIPPET], env=env, check=True, capture_output=True, text=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def warm_up_times() -> None:
    base = dict(os.environ)
    base.pop("NUMBA_CACHE_DIR", None)
    with tempfile.TemporaryDirectory() as cache:
        no_cache = timed({**base, "LSMSTUDY_NUMBA_CACHE": "0"})
        first = timed({**base, "XDG_CACHE_HOME": cache})
        second = timed({**base, "XDG_CACHE_HOME": cache})
    print(
        f"compile, cache off: {no_cache:.1f} s; first use with an empty cache: {first:.1f} s; "
        f"from the cache: {second:.1f} s"
    )


def cold_run(tree: Path, cache: str, folder: Path, force: bool = False) -> dict:
    """One `lsmstudy run` of the quick study; seconds from the command to each milestone."""
    env = {**os.environ, "XDG_CACHE_HOME": cache, "PYTHONPATH": str(tree)}
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-c", "from lsmstudy.cli import app; app()", "run", "quick.toml"]
    cmd += ["--workers", "2"] + (["--force"] if force else [])
    t0 = time.perf_counter()
    p = subprocess.Popen(
        cmd, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    marks: dict[str, float] = {}
    for line in p.stdout:
        now = time.perf_counter() - t0
        if line.startswith("compiled in"):
            marks["compiled"] = now
        if "cases to run" in line:
            marks["submitted"] = now
        m = re.search(r"\] (\d+) done", line)
        if m and int(m.group(1)) >= 1 and "first case" not in marks:
            marks["first case"] = now
    p.wait()
    marks["end"] = time.perf_counter() - t0
    if p.returncode:
        raise SystemExit(f"lsmstudy run failed ({p.returncode}) in {folder}")
    return marks


def run_times(tree: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder, cache = Path(tmp) / "study", str(Path(tmp) / "cache")
        folder.mkdir()
        shutil.copy(ROOT / "studies" / "quick.toml", folder / "quick.toml")
        cold = cold_run(tree, cache, folder)
        warm = cold_run(tree, cache, folder, force=True)
    for name, marks in (("cold cache", cold), ("warm cache", warm)):
        print(f"{tree} {name}: " + ", ".join(f"{k} {v:.1f} s" for k, v in marks.items()))


def beside(other: Path, which: str) -> None:
    trees = {"this": ROOT, "other": other}
    arg = "simulate.ALL_VARIANTS" if which == "all" else ""
    with tempfile.TemporaryDirectory() as tmp:
        procs = {}
        t0 = time.perf_counter()
        for core, (name, tree) in enumerate(trees.items()):
            env = {**os.environ, "XDG_CACHE_HOME": str(Path(tmp) / name), "PYTHONPATH": str(tree)}
            env["NUMBA_NUM_THREADS"] = "1"
            env.pop("NUMBA_CACHE_DIR", None)
            cmd = ["taskset", "-c", str(core % (os.cpu_count() or 1)), sys.executable, "-c"]
            procs[name] = subprocess.Popen(
                [*cmd, CPU_SNIPPET.format(which=arg)],
                cwd=tmp,
                env=env,
                stdout=subprocess.PIPE,
                text=True,
            )
        for name, proc in procs.items():
            out, _ = proc.communicate()
            if proc.returncode:
                raise SystemExit(f"the warm-up of {trees[name]} failed ({proc.returncode})")
            wall, cpu = out.strip().splitlines()[-1].split()
            print(f"{trees[name]}: cold warm-up {float(wall):.1f} s, {float(cpu):.1f} s of CPU")
        print(f"both done {time.perf_counter() - t0:.1f} s after the start")


# ---- the compile profile (--profile) ----------------------------------------------------------
#
# numba.core.event (numba 0.68.1, numba/core/event.py) broadcasts "numba:compile" around each
# dispatcher compile (dispatcher.py, Dispatcher.compile: after the on-disk cache missed; the
# nested compiles of callees run inside the caller's type inference), "numba:run_pass" around
# each compiler pass (compiler_machinery.py, PassManager._runPass; data["name"] is
# "<pass> [<qualname>]"), and "numba:llvm_lock" around each call into LLVM (base.py,
# llvmlite's ffi lock callback: parsing, optimising, code generation, linking). One listener
# keeps a stack of the open compiles and passes and charges each its time less that of its
# children, so every second is counted once; the seconds are the CPU time of the thread that
# compiles (numba compiles on the caller's thread; a shared machine's load stretches the wall
# clock, much less this): to the kernel compiled from Python (the top
# level), to the dispatcher whose compile it was, and to a stage.

STAGES = ("typing", "parfors", "inlining", "lowering", "llvm", "other")


def _stage(pass_name: str) -> str:
    if pass_name == "native_lowering" or "lowering" in pass_name:
        return "parfors" if "parfor" in pass_name else "lowering"
    if "parfor" in pass_name:
        return "parfors"
    if "type_inference" in pass_name:
        return "typing"
    if "inline" in pass_name:
        return "inlining"
    return "other"


def _name(dispatcher) -> str:
    fn = getattr(dispatcher, "py_func", None)
    if fn is None:
        return str(dispatcher)
    return f"{fn.__module__.rsplit('.', 1)[-1]}.{fn.__qualname__}"


def _install_profile():
    """Register the listener; returns the dict it fills."""
    from numba.core import event

    prof = {
        "top": {},  # top-level kernel -> {stage: s, "inclusive": s, "compiles": n, "passes": n}
        "disp": {},  # dispatcher -> {"self": s, "compiles": n}
        "pass": {},  # pass name -> s (exclusive)
        "llvm_outside": 0.0,
    }
    stack: list = []  # [kind, name, t0, child seconds]
    llvm = {"depth": 0, "t0": 0.0}
    top = {"name": None}

    def charge(seconds: float, stage: str, owner: str | None) -> None:
        row = prof["top"].setdefault(top["name"], dict.fromkeys(STAGES, 0.0))
        row[stage] += seconds
        if owner is not None:
            d = prof["disp"].setdefault(owner, {"self": 0.0, "compiles": 0})
            d["self"] += seconds
            d[stage] = d.get(stage, 0.0) + seconds

    def owner() -> str | None:
        for frame in reversed(stack):
            if frame[0] == "compile":
                return frame[1]
        return None

    class Profile(event.Listener):
        def on_start(self, ev):
            now = time.thread_time()
            if ev.kind == "numba:llvm_lock":
                llvm["depth"] += 1
                if llvm["depth"] == 1:
                    llvm["t0"] = now
                return
            if ev.kind == "numba:compile":
                name = _name(ev.data["dispatcher"])
                if not stack:
                    top["name"] = name
                    row = prof["top"].setdefault(name, dict.fromkeys(STAGES, 0.0))
                    row["calls"] = row.get("calls", 0) + 1
                row = prof["top"].setdefault(top["name"], dict.fromkeys(STAGES, 0.0))
                row["compiles"] = row.get("compiles", 0) + 1
                prof["disp"].setdefault(name, {"self": 0.0, "compiles": 0})["compiles"] += 1
                stack.append(["compile", name, now, 0.0])
            else:  # numba:run_pass
                if not stack:  # a pipeline outside any dispatcher's compile
                    top["name"] = "(no dispatcher)"
                row = prof["top"].setdefault(top["name"], dict.fromkeys(STAGES, 0.0))
                row["passes"] = row.get("passes", 0) + 1
                stack.append(["pass", ev.data["name"].split(" [")[0], now, 0.0])

        def on_end(self, ev):
            now = time.thread_time()
            if ev.kind == "numba:llvm_lock":
                llvm["depth"] -= 1
                if llvm["depth"] == 0:
                    dt = now - llvm["t0"]
                    if stack:
                        stack[-1][3] += dt
                        charge(dt, "llvm", owner())
                    else:  # outside any compile: loading from the cache, linking at a call
                        prof["llvm_outside"] += dt
                return
            if not stack or (ev.kind == "numba:run_pass") != (stack[-1][0] == "pass"):
                return
            kind, name, t0, child = stack.pop()
            dt = now - t0
            if stack:
                stack[-1][3] += dt
            if kind == "pass":
                prof["pass"][name] = prof["pass"].get(name, 0.0) + dt - child
                charge(dt - child, _stage(name), owner())
            else:
                charge(dt - child, "other", name)  # the compile's own time outside its passes
                if not stack:
                    prof["top"][name]["inclusive"] = prof["top"][name].get("inclusive", 0) + dt

    listener = Profile()
    for kind in ("numba:compile", "numba:run_pass", "numba:llvm_lock"):
        event.register(kind, listener)
    _split_llvm(prof, top)
    return prof


#: numba's steps in a library's LLVM work (numba/core/codegen.py, CPUCodeLibrary): each
#: dispatcher's own functions optimised, then, in ``finalize``, every library it calls linked
#: in and the whole module optimised again (cheap then full module passes), and machine code
#: made of it all (``_finalize_specific``)
LLVM_STEPS = {
    "_optimize_functions": "function passes",
    "_optimize_final_module": "module passes",
    "_finalize_specific": "machine code",
}


def _split_llvm(prof: dict, top: dict) -> None:
    """Time those steps (inside the llvm column) per top-level kernel."""
    from numba.core import codegen

    prof["llvm_steps"] = {}

    def timed_step(fn, step):
        def wrapper(*args, **kwargs):
            t0 = time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                row = prof["llvm_steps"].setdefault(
                    top["name"], dict.fromkeys(LLVM_STEPS.values(), 0.0)
                )
                row[step] += time.thread_time() - t0

        return wrapper

    for cls in (codegen.CPUCodeLibrary, codegen.JITCodeLibrary):
        for method, step in LLVM_STEPS.items():
            if method in cls.__dict__:
                setattr(cls, method, timed_step(cls.__dict__[method], step))


def profile_child(rotation: bool, damping: bool, out: Path) -> None:
    """In a fresh process: warm up one variant into the (empty) cache, under the listener."""
    import json

    prof = _install_profile()
    from lsmstudy.run.simulate import warm_up

    t0, c0 = time.perf_counter(), time.thread_time()
    warm_up(((rotation, damping),))
    prof["warm_up"] = time.perf_counter() - t0
    prof["warm_up_cpu"] = time.thread_time() - c0
    out.write_text(json.dumps(prof))


def _variant_name(v) -> str:
    return f"rotation {'on' if v[0] else 'off'}, {'damped' if v[1] else 'undamped'}"


def print_profile(prof: dict, title: str) -> None:
    rows = sorted(prof["top"].items(), key=lambda kv: -kv[1].get("inclusive", 0.0))
    total = {s: sum(r[s] for _, r in rows) for s in STAGES}
    print(
        f"\n### {title}: warm-up {prof['warm_up']:.1f} s ({prof.get('warm_up_cpu', 0.0):.1f} s "
        f"CPU), {sum(r.get('inclusive', 0.0) for _, r in rows):.1f} s CPU in numba's compiles\n"
    )
    head = "| kernel compiled from Python | total s | " + " | ".join(STAGES)
    print(head + " | compiles | passes |")
    print("|" + " --- |" * (len(STAGES) + 4))
    for name, r in rows:
        cells = " | ".join(f"{r[s]:.1f}" for s in STAGES)
        print(
            f"| {name} | {r.get('inclusive', 0.0):.1f} | {cells} | "
            f"{r.get('compiles', 0)} | {r.get('passes', 0)} |"
        )
    cells = " | ".join(f"**{total[s]:.1f}**" for s in STAGES)
    inclusive = sum(r.get("inclusive", 0.0) for _, r in rows)
    print(
        f"| all | **{inclusive:.1f}** | {cells} | "
        f"{sum(r.get('compiles', 0) for _, r in rows)} | "
        f"{sum(r.get('passes', 0) for _, r in rows)} |"
    )
    steps = prof.get("llvm_steps", {})
    if steps:
        names = list(LLVM_STEPS.values())
        print("\nthe llvm column by numba's steps (codegen.CPUCodeLibrary), s:\n")
        print("| kernel compiled from Python | " + " | ".join(names) + " |")
        print("|" + " --- |" * (len(names) + 1))
        for name, _ in rows:
            r = steps.get(name)
            if r:
                print(f"| {name} | " + " | ".join(f"{r[k]:.1f}" for k in names) + " |")
        tot = [sum(r[k] for r in steps.values()) for k in names]
        print("| all | " + " | ".join(f"**{t:.1f}**" for t in tot) + " |")
    print("\nthe dispatchers' own time (their passes and LLVM, not their callees'), the largest:\n")
    print("| dispatcher | own s | " + " | ".join(STAGES) + " | compiles |")
    print("|" + " --- |" * (len(STAGES) + 3))
    disp = sorted(prof["disp"].items(), key=lambda kv: -kv[1]["self"])
    for name, d in disp[:15]:
        cells = " | ".join(f"{d.get(s, 0.0):.1f}" for s in STAGES)
        print(f"| {name} | {d['self']:.1f} | {cells} | {d['compiles']} |")
    print("\nthe passes, summed over every compile (own time), the largest:\n")
    print("| pass | own s |\n| --- | --- |")
    for name, s in sorted(prof["pass"].items(), key=lambda kv: -kv[1])[:10]:
        print(f"| {name} | {s:.1f} |")


def profile(tree: Path, which: str, save: Path | None) -> None:
    import json

    from_simulate = {
        "default": [(True, True)],
        "all": [(True, True), (True, False), (False, True), (False, False)],
    }[which]
    results = {}
    for v in from_simulate:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "profile.json"
            env = {**os.environ, "XDG_CACHE_HOME": str(Path(tmp) / "cache")}
            env["PYTHONPATH"] = str(tree)
            env.pop("NUMBA_CACHE_DIR", None)
            cmd = [
                sys.executable,
                str(Path(__file__).resolve()),
                "--profile-child",
                str(int(v[0])),
                str(int(v[1])),
                str(out),
            ]
            subprocess.run(cmd, env=env, check=True, cwd=tmp)
            prof = json.loads(out.read_text())
        results[_variant_name(v)] = prof
        print_profile(prof, f"{tree}, {_variant_name(v)}, an empty cache")
        sys.stdout.flush()
    if save:
        save.write_text(json.dumps(results, indent=1))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", action="store_true", help="a whole cold lsmstudy run")
    ap.add_argument("--tree", type=Path, default=ROOT, help="the checkout to import")
    ap.add_argument("--beside", type=Path, help="another checkout, compiled at the same time")
    ap.add_argument("--profile", action="store_true", help="each kernel's compile, by stage")
    ap.add_argument(
        "--variants",
        choices=("default", "all"),
        help="which variants: --profile all of them unless told, --beside the default",
    )
    ap.add_argument("--rounds", type=int, default=1, help="--beside this many times")
    ap.add_argument("--save", type=Path, help="--profile's numbers as JSON")
    ap.add_argument("--profile-child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.profile_child:
        r, d, out = args.profile_child
        profile_child(r == "1", d == "1", Path(out))
    elif args.profile:
        profile(args.tree.resolve(), args.variants or "all", args.save)
    elif args.beside:
        for _ in range(args.rounds):
            beside(args.beside.resolve(), args.variants or "default")
    elif args.run:
        run_times(args.tree.resolve())
    else:
        warm_up_times()


if __name__ == "__main__":
    main()
