"""The jit flags of every kernel, in one place, and the on-disk cache.

The jit flags live here, in one place. Of ``fastmath`` only ``contract`` is on (fused
multiply-add): it is deterministic for a given machine and keeps round-off invariants; the
reassociating flags stay off, since the tests demand bit-for-bit determinism across thread
counts and reassociation would cost it.

The on-disk cache is on (compiling costs seconds per process) and is kept in a folder named by
a hash of these kernels' source and the numba version. Numba checks only the timestamp of the
file that holds a cached function, not of the kernels it calls in other files, so a plain
``__pycache__`` cache can serve stale machine code after an edit (seen here: a segfault). A
content-named folder cannot. In it, the kernels are filed by content, not by the checkout's
path (``_shared_locator``), so a machine compiles them once for every checkout of the same
source. ``LSMSTUDY_NUMBA_CACHE=0`` turns the cache off.
"""

import os

import numba
import numpy as np

from lsmstudy.kernels.cache import cache_dir, enabled

CACHE = enabled()
if CACHE and not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = str(cache_dir())


def _shared_locator():
    """A numba cache locator that files these kernels by what they are, not where they are.

    Numba's own locator for a user cache folder puts each source file's entries under a hash
    of the file's absolute folder, so a second checkout of the same source (a fresh clone, a
    worktree, a CI clone) compiled every kernel again into the same content-named folder. This
    one files them under ``kernels/`` in the content-named folder (``kernels.cache``), where
    the folder's name already is the hash of every kernel file and the numba version: a
    machine compiles one version of the kernels once, whatever the checkout. Numba's index
    still checks each file's own content hash (its source stamp) and each function's bytecode
    and closure variables. Only for files of this package, and only while numba's cache folder
    is that content-named one (a user's NUMBA_CACHE_DIR keeps numba's own layout)."""
    from pathlib import Path

    from numba.core.caching import UserProvidedCacheLocator

    here = Path(__file__).resolve().parent
    folder = str(cache_dir())

    class SharedLocator(UserProvidedCacheLocator):
        @classmethod
        def get_suitable_cache_subpath(cls, py_file):
            return "kernels"

        @classmethod
        def from_function(cls, py_func, py_file):
            if numba.config.CACHE_DIR != folder:
                return None
            if Path(py_file).resolve().parent != here:
                return None
            return super().from_function(py_func, py_file)

    return SharedLocator


def _install_shared_locator() -> bool:
    """Put the locator first in numba's list; False (numba's own layout stays) where numba's
    source stamps are file times (before numba 0.68 they were (mtime, size): two checkouts
    would then each find the other's entries stale and compile again, taking turns) or where
    NUMBA_CACHE_LOCATOR_CLASSES replaces the list."""
    if os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES"):
        return False
    try:
        from numba.core import caching

        if not hasattr(caching, "_hash_source_file"):  # stamps are not content hashes
            return False
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # 0.68: CacheImpl
        locator = _shared_locator()
        if not any(c.__name__ == locator.__name__ for c in impl._locator_classes):
            impl._locator_classes.insert(0, locator)
        return True
    except (ImportError, AttributeError):  # a numba without these internals: its own layout
        return False


SHARED = CACHE and not os.environ.get("NUMBA_CACHE_DIR") and _install_shared_locator()


def _install_compile_lock() -> bool:
    """One process at a time compiles into the cache folder, or loads from it.

    Numba's cache is not safe for two processes compiling the same functions at once (numba
    issues #4807 and #10128): a compiled function's symbols carry an ABI tag numbered by the
    order of compilation in its process, so two processes give one function different names,
    and where the second overwrites the first's entry for the same signature, a caller that the
    first filed calls a symbol nothing defines. On the development machine (2026-12-18) the
    folder of one version of the kernels, filled by a clone's ``make test`` beside other runs,
    made ``recompute_forces`` (no rotation, undamped) call address 0 on every later load; with
    that one function's entries deleted, it compiled again and ran. Another folder, filled by
    a test file and a case run at the same time, made every later run of an undamped case
    abort with a corrupted heap or a segfault; the same source in a fresh folder ran.

    So every entry into numba's compiler (``numba:compiler_lock``: a load from the cache, a
    compile and its save, nested ones counted once) takes an exclusive ``flock`` on
    ``.compile.lock`` in the cache folder, and so looks at the cache only after any other
    process's compile of the same functions has been filed: it loads what that one compiled
    instead of compiling it again. The operating system drops the lock of a process that dies.
    Not where ``fcntl`` is missing (Windows), nor in a folder this process cannot write (numba
    then caches nothing in it)."""
    try:
        import fcntl
    except ImportError:
        return False
    import threading
    from pathlib import Path

    from numba.core import event

    folder = numba.config.CACHE_DIR
    if not folder:
        return False
    path = Path(folder) / ".compile.lock"

    class CompileLock(event.Listener):
        def __init__(self):
            self.depth = 0
            self.handle = None
            self.pid = None  # the process that opened handle (a forked child opens its own)
            self.held = False
            self.mutex = threading.Lock()

        def _moved(self) -> bool:
            """The open lock file is no longer the folder's (the folder was set aside as
            poisoned, run.cache_check): a few microseconds, against 12 a turn."""
            try:
                return os.stat(path).st_ino != os.fstat(self.handle.fileno()).st_ino
            except OSError:
                return True

        def _file(self):
            if self.handle is None or self.pid != os.getpid() or self._moved():
                try:
                    path.parent.mkdir(parents=True, exist_ok=True)
                    self.handle = open(path, "a")  # noqa: SIM115 (kept open: 12 us a turn, 81 reopened)
                except OSError:  # a folder we cannot write: numba caches nothing there
                    self.handle = None
                self.pid = os.getpid()
            return self.handle

        def on_start(self, ev):
            with self.mutex:
                self.depth += 1
                if self.depth == 1:
                    handle = self._file()
                    if handle is not None:
                        fcntl.flock(handle, fcntl.LOCK_EX)
                        self.held = True

        def on_end(self, ev):
            with self.mutex:
                self.depth -= 1
                if self.depth == 0 and self.held:
                    fcntl.flock(self.handle, fcntl.LOCK_UN)
                    self.held = False

    event.register("numba:compiler_lock", CompileLock())
    return True


LOCKED = CACHE and _install_compile_lock()


def _install_unique_symbols() -> bool:
    """Give this process's compiled functions symbol names no other process gives.

    Numba names a compiled function by its qualified name and a number from a counter that
    starts at 1 in every process (``numba.core.bytecode.FunctionIdentity._unique_ids``), and
    links a cached library's functions by those names. Two different functions with one
    qualified name (here: the bond pass of each damping, made by ``bonds.bond_pass_for`` for
    its literal flag) compiled in two processes in the same order get the same name; a third
    process that loads both from the cache keeps one body under that name for both callers.
    Found 2026-12-25: a cache folder whose no-rotation variants were compiled by two processes
    aborted ("free(): invalid next size") any process that loaded the two together, while each
    alone ran; the compile lock cannot prevent it, since the processes compiled at different
    times. So each process's counter starts at a random multiple of 2^20 below 2^62: names of
    two processes meet only if their starts fall within a million compiles of each other."""
    import itertools
    import secrets

    try:
        from numba.core.bytecode import FunctionIdentity
    except ImportError:  # a numba without it: its own numbering
        return False
    if not isinstance(getattr(FunctionIdentity, "_unique_ids", None), itertools.count):
        return False
    FunctionIdentity._unique_ids = itertools.count((secrets.randbits(42) << 20) + 1)
    return True


UNIQUE_SYMBOLS = CACHE and _install_unique_symbols()

JIT = {
    "nogil": True,
    "fastmath": {"contract"},
    "error_model": "numpy",
    "boundscheck": False,
    "cache": CACHE,
}


#: the flags the kernels are compiled for by value (``call_literal``): every caller passes this
LITERAL = ("rotation", "damping")

_ENTRIES: dict = {}
_PARAMS: dict = {}


def _params(kernel) -> tuple[str, ...]:
    import inspect

    fn = getattr(kernel, "py_func", kernel)
    names = _PARAMS.get(fn)
    if names is None:
        names = _PARAMS[fn] = tuple(inspect.signature(fn).parameters)
    return names


def _memo_key(literal: bool, a):
    """What of an argument decides its numba type, cheaply: a scalar's kind (and a literal's
    value), an array's dtype, dimensions, layout, writeability and alignment (what numba's
    ``typeof`` reads of it), else the object itself (by id: the memo keeps it alive, so the id
    is its own)."""
    if type(a) is np.ndarray:
        f = a.flags
        return ("a", a.dtype, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    if isinstance(a, bool):
        return ("b", a if literal else None)
    if isinstance(a, int):
        return ("i",)
    if isinstance(a, float):
        return ("f",)
    if a is None:
        return ("n",)
    return id(a)


def call_literal(kernel, literal: tuple[str, ...], memo: dict | None = None, **kwargs):
    """``kernel(**kwargs)``, compiled with the parameters named in ``literal`` typed as their
    values (numba's Literal types; bools), the others as numba types them.

    Every parameter is given. A kernel that passes such a flag on passes it as a literal, so
    each kernel on the way is compiled for that value: ``bonds.bond_pass_for`` then links one
    bond pass, not four (the four were most of a cold compile: benchmarks/README.md), and a
    run compiles only the (rotation, damping) it uses. Numba's dispatcher types a Python bool
    as ``bool``, never as a literal, so this compiles (or loads from the cache) the literal
    signature itself and calls its entry point; both are kept per kernel and signature.

    Typing the arguments costs about a millisecond for the bundles (numba's ``typeof`` of a
    namedtuple of arrays, in Python); ``memo``, a dict that lives as long as the arguments do
    (a Simulation's), keeps each call's entry point under the arguments' identities, so a
    loop that calls again with the same bundles skips it."""
    if not hasattr(kernel, "compile"):  # NUMBA_DISABLE_JIT: the Python function
        return kernel(**kwargs)
    names = _params(kernel)
    if set(kwargs) != set(names):
        raise TypeError(f"call_literal needs every parameter of {kernel.__name__}: {names}")
    args = tuple(kwargs[n] for n in names)
    if memo is not None:
        key = (kernel, tuple(_memo_key(n in literal, a) for n, a in zip(names, args, strict=True)))
        hit = memo.get(key)
        if hit is not None:
            return hit[1](*args)
    from numba import typeof, types

    sig = tuple(
        types.literal(bool(a)) if n in literal else typeof(a)
        for n, a in zip(names, args, strict=True)
    )
    entry = _ENTRIES.get((kernel, sig))
    if entry is None:
        entry = _ENTRIES[kernel, sig] = kernel.compile(sig)
    if memo is not None:
        if len(memo) > 32:  # grown pair buffers leave old keys: drop them now and then
            memo.clear()
        memo[key] = (args, entry)  # the arguments kept: their ids stay theirs
    return entry(*args)
