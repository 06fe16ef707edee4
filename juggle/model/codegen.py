"""Generated C, compiled once per machine and cached: CasADi functions called through ctypes.

:func:`load` turns CasADi functions into C (``casadi.CodeGenerator``), compiles it with the
system's C compiler into a shared library under :func:`cache_dir`, keyed by a hash of the
source's inputs (a second process finds it there without casadi or a compiler; parallel first
builds are serialised by a lock file and the library appears by an atomic rename), and returns
:class:`Kernel` objects that call the functions with preallocated numpy buffers: a call costs
a few microseconds plus the function's own work, where ``casadi.external`` spends about
100 us converting its arguments.

Nothing here is needed for correctness: every user has a numpy path, and :func:`load` returns
None with a reason (:data:`last_error`) when there is no compiler, casadi is missing, or the
build fails; ``JUGGLE_NO_CODEGEN=1`` forces that path.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

CFLAGS = ("-O1", "-shared", "-fPIC")  # -O2 runs 10 % faster here and builds 2x longer
GENERATOR_VERSION = 1  # bump when the generated interface changes
last_error = ""  # why the last load() returned None
_DP = ctypes.POINTER(ctypes.c_double)


def cache_dir() -> Path:
    """Where compiled kernels are kept: ``$JUGGLE_CACHE`` or ``~/.cache/juggle``."""
    root = os.environ.get("JUGGLE_CACHE")
    if root:
        return Path(root) / "kernels"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(base) / "juggle" / "kernels"


def compiler() -> list[str] | None:
    """The C compiler command (``$CC``, else cc or gcc on the PATH), or None."""
    cc = os.environ.get("CC")
    if cc:
        return shlex.split(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    return None


class Kernel:
    """One generated function: dense numpy inputs in, dense numpy outputs out.

    Attributes:
        name: the function's name. in_shapes, out_shapes: the (rows, cols) of each argument
        and result, read from the library (CasADi's column-major layout: pass and read arrays
        as ``order='F'``; every argument must be dense).
    """

    def __init__(self, lib: ctypes.CDLL, name: str) -> None:
        self.name = name
        self.in_shapes = _shapes(lib, name, "in")
        self.out_shapes = _shapes(lib, name, "out")
        fn = getattr(lib, name)
        work = getattr(lib, name + "_work")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        work(*[ctypes.byref(s) for s in sizes])
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        self._inputs = [np.zeros(s, order="F") for s in self.in_shapes]
        self._outputs = [np.zeros(s, order="F") for s in self.out_shapes]
        self._arg = (_DP * max(n_arg, 1))()
        self._res = (_DP * max(n_res, 1))()
        for i, a in enumerate(self._inputs):
            self._arg[i] = a.ctypes.data_as(_DP)
        for i, r in enumerate(self._outputs):
            self._res[i] = r.ctypes.data_as(_DP)
        self._iw = (ctypes.c_longlong * max(n_iw, 1))()
        self._w = np.zeros(max(n_w, 1))
        fn.argtypes = [ctypes.POINTER(_DP), ctypes.POINTER(_DP), ctypes.c_void_p,
                       ctypes.c_void_p, ctypes.c_int]
        fn.restype = ctypes.c_int
        self._fn = fn
        self._iw_ptr = ctypes.addressof(self._iw)
        self._w_ptr = self._w.ctypes.data

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        """The function at ``args`` (each of its input's shape); returns the output buffers
        (overwritten by the next call: copy what you keep)."""
        for buf, a in zip(self._inputs, args, strict=True):
            buf[...] = a
        if self._fn(self._arg, self._res, self._iw_ptr, self._w_ptr, 0):
            raise FloatingPointError(f"generated function {self.name} failed")
        return self._outputs


def _shapes(lib: ctypes.CDLL, name: str, kind: str) -> list[tuple[int, int]]:
    """(rows, cols) of each input or output, from the library's sparsity functions (which
    must be dense: nonzeros = rows * cols)."""
    count = getattr(lib, f"{name}_n_{kind}")
    count.restype = ctypes.c_longlong
    sparsity = getattr(lib, f"{name}_sparsity_{kind}")
    sparsity.restype = ctypes.POINTER(ctypes.c_longlong)
    sparsity.argtypes = [ctypes.c_longlong]
    out = []
    for i in range(int(count())):
        sp = sparsity(i)
        rows, cols = int(sp[0]), int(sp[1])
        # CasADi writes a dense pattern as (rows, cols, 1); a general one as (rows, cols,
        # colind[0] = 0, ..., colind[cols] = nonzeros, row indices)
        dense = int(sp[2]) == 1 or int(sp[2 + cols]) == rows * cols
        if not dense:
            raise ValueError(f"{name}: {kind}put {i} is not dense")
        out.append((rows, cols))
    return out


def load(tag: str, key: str, names: Sequence[str],
         build: Callable[[], Sequence]) -> dict[str, Kernel] | None:
    """Kernels ``names`` from the cached library for ``tag`` and ``key`` (everything the
    generated code depends on, as text), or, if there is none yet, from ``build()`` (the
    CasADi functions, dense inputs and outputs) generated and compiled now. None if they
    cannot be had (see :data:`last_error`)."""
    global last_error
    if os.environ.get("JUGGLE_NO_CODEGEN"):
        last_error = "JUGGLE_NO_CODEGEN is set"
        return None
    digest = hashlib.sha256("\n".join([key, " ".join(CFLAGS),
                                        str(GENERATOR_VERSION)]).encode()).hexdigest()[:16]
    name = f"juggle_{tag}"
    lib_path = cache_dir() / f"{name}-{digest}.so"
    if not lib_path.exists():
        cc = compiler()
        if cc is None:
            last_error = "no C compiler found (set CC, or install gcc)"
            return None
        try:
            import casadi as ca
        except ImportError:
            last_error = "casadi is not installed"
            return None
        try:
            with tempfile.TemporaryDirectory() as tmp:
                gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
                for f in build():
                    gen.add(f)
                source = Path(gen.generate(tmp + os.sep))
                _build(cc, source, lib_path)
        except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
            last_error = f"building {lib_path.name} with {' '.join(cc)} failed: {exc}"
            return None
    try:
        lib = ctypes.CDLL(str(lib_path))
        kernels = {n: Kernel(lib, n) for n in names}
    except (OSError, AttributeError, ValueError) as exc:
        last_error = f"loading {lib_path} failed: {exc}"
        return None
    last_error = ""
    return kernels


def _build(cc: list[str], source: Path, target: Path) -> None:
    """Compile ``source`` into ``target``, once across processes (a lock file; the library
    appears by rename, so a reader never sees half of it)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    lock = target.with_suffix(".lock")
    fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX)
        if target.exists():  # another process built it while we waited
            return
        start = time.perf_counter()
        print(f"juggle: compiling {target.name} (once per machine, a few seconds) ...",
              file=sys.stderr, flush=True)
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        proc = subprocess.run([*cc, *CFLAGS, "-o", str(partial), str(source)],
                              capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            partial.unlink(missing_ok=True)
            raise subprocess.SubprocessError(proc.stderr.strip()[-400:] or "compiler failed")
        partial.replace(target)
        print(f"juggle: compiled in {time.perf_counter() - start:.1f} s", file=sys.stderr,
              flush=True)
    finally:
        os.close(fd)
