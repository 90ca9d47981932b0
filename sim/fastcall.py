"""Low-overhead evaluation of a numeric CasADi Function from Python.

A plain `f(x, y)` call from Python costs ~150 us of conversions, more than the evaluation itself for
the small functions of the simulation loop. `Function.buffer()` binds preallocated numpy arrays to
the function's inputs and outputs once, so each evaluation is a copy into those arrays and one call.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class FastFunction:
    def __init__(self, fn: ca.Function):
        self.fn = fn
        self.args = [np.zeros(fn.size1_in(i) * fn.size2_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.size1_out(i) * fn.size2_out(i)) for i in range(fn.n_out())]
        self._buf, self._eval = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *inputs) -> list[np.ndarray]:
        """Evaluate; returns the output arrays (owned by this object: copy what you keep)."""
        for a, x in zip(self.args, inputs):
            a[:] = x if np.ndim(x) <= 1 else np.ravel(x, order="F")
        self._eval()
        return self.res


# What IPOPT's MX NLP asks of a mapped stage function: its Jacobian (jac_g), reverse sweep (gradient of
# the Lagrangian) and forward-over-reverse (Hessian of the Lagrangian). A compiled library that holds
# these is used by CasADi for the derivatives too, so the mapped calls never fall back to the VM.
NLP_DERIVATIVES = ("jac", "adj1", "fwd1_adj1")


def _derivative(fn: ca.Function, name: str) -> ca.Function:
    """The derivative function CasADi looks up as `<name>_<fn>` in an external library."""
    if name == "jac":
        return fn.jacobian()
    if name == "adj1":
        return fn.reverse(1)
    if name == "fwd1_adj1":
        return fn.reverse(1).forward(1)
    raise ValueError(f"unknown derivative {name!r} (one of {', '.join(NLP_DERIVATIVES)})")


def _run_compiler(cmd: list[str], timeout_s: float) -> None:
    """Run the compiler in a process group of its own, without pipes: past the time limit the whole
    group is killed (gcc's cc1 and as too, which would otherwise hold a pipe open and keep the
    caller waiting), so a request's deadline is kept during a compile."""
    import os
    import signal
    import subprocess

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        code = proc.wait(timeout=max(timeout_s, 0.1))
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:  # the group ended meanwhile
            pass
        proc.wait()
        raise
    if code:
        raise subprocess.CalledProcessError(code, cmd)


def _compiler() -> tuple[str, list[str]] | None:
    """The C compiler and its flags, or None when none is found or DOCK_NO_COMPILE=1."""
    import os
    import shutil

    if os.environ.get("DOCK_NO_COMPILE") == "1":
        return None
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    return None if cc is None else (cc, ["-O2", "-fPIC", "-shared"])


def compile_environment() -> tuple[str | None, ...]:
    """What, besides the function, decides what `compiled` returns (the compiler, whether to compile,
    the cache folder): part of the key of any in-process memo of compiled functions."""
    import os

    return tuple(os.environ.get(v) for v in ("DOCK_NO_COMPILE", "XDG_CACHE_HOME", "CC"))


def can_compile() -> bool:
    """Whether `compiled` builds machine code here (a C compiler, and DOCK_NO_COMPILE unset)."""
    return _compiler() is not None


def _library(fn: ca.Function, derivatives: tuple[str, ...], compiler: tuple[str, list[str]]):
    """The cache path of fn's library (see `compiled`)."""
    import hashlib
    import platform

    cc, flags = compiler
    where = [platform.machine(), platform.system(), cc]  # a home shared by other machines keeps theirs apart
    key = "\n".join([*where, ca.__version__, " ".join(flags), ",".join(derivatives), fn.serialize()])
    return _library_home() / f"{fn.name()}-{hashlib.sha256(key.encode()).hexdigest()[:16]}.so"


def _build(todo: list, compiler: tuple[str, list[str]], timeout_s: float) -> list[bool]:
    """Generate and compile the libraries of `todo` [(fn, derivatives, library path)], one compiler
    per core at once, every one within `timeout_s` of the start; which of them were built."""
    import os
    import subprocess
    import tempfile
    import time
    from concurrent.futures import ThreadPoolExecutor
    from pathlib import Path

    if not todo:
        return []
    cc, flags = compiler
    deadline = time.monotonic() + timeout_s
    cache = todo[0][2].parent
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache) as tmp:  # in the cache: the renames are atomic
        jobs = []
        for i, (fn, derivatives, lib) in enumerate(todo):
            cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
            cg.add(fn)
            for name in derivatives:
                cg.add(_derivative(fn, name))
            where = Path(tmp) / str(i)
            where.mkdir()
            cg.generate(str(where) + os.sep)
            jobs.append(
                ([cc, *flags, str(where / f"{fn.name()}.c"), "-o", str(where / lib.name), "-lm"], lib)
            )

        def run(cmd: list[str]) -> bool:
            try:
                _run_compiler(cmd, deadline - time.monotonic())
                return True
            except (OSError, subprocess.SubprocessError):
                return False

        with ThreadPoolExecutor(max_workers=max(os.cpu_count() or 1, 1)) as pool:  # threads wait on processes
            built = list(pool.map(run, [cmd for cmd, _ in jobs]))
        for ok, (cmd, lib) in zip(built, jobs):
            if ok:
                os.replace(cmd[-2], lib)  # a reader sees the whole library or none
    return built


def compile_ahead(items: list[tuple[ca.Function, tuple[str, ...]]], timeout_s: float = 120.0) -> None:
    """Build the libraries of `items` [(fn, derivatives)] that are not cached yet, a compiler per core
    at once (a plan's first use on a machine waits for the slowest, not the sum); `compiled` then
    loads them. Failures are left to `compiled` (it falls back to the VM)."""
    compiler = _compiler()
    if compiler is None:
        return
    todo = [(fn, d, lib) for fn, d in items if not (lib := _library(fn, d, compiler)).exists()]
    try:
        _build(list({lib: (fn, d, lib) for fn, d, lib in todo}.values()), compiler, timeout_s)
    except (OSError, RuntimeError):
        pass


def compiled_from(name: str, recipe: tuple, sources: tuple[str, ...], build, timeout_s: float = 120.0) -> ca.Function:
    """`compiled(build())`, found at a later start without building the expression graph: the
    library is looked up by `recipe` (the values the function is built from, with a deterministic
    repr) and the SHA-256 of the `sources` (the modules whose code builds it), beside `compiled`'s
    own key (CasADi, the compiler, the machine). A changed value or module builds it anew; `build()`
    must return a function named `name`. What building a model costs at every `dock simulate`
    (~0.1 s for the plant and the allocation) is paid once per machine."""
    import hashlib
    import importlib.util
    import os
    from pathlib import Path

    compiler = _compiler()
    if compiler is None:
        return build()
    code = []
    for module in sources:
        spec = importlib.util.find_spec(module)
        code.append(Path(spec.origin).read_bytes() if spec and spec.origin else module.encode())
    import platform

    where = (platform.machine(), platform.system(), *compiler[:1], *compiler[1], ca.__version__)
    key = hashlib.sha256(repr((where, recipe)).encode() + b"\0".join(code)).hexdigest()[:16]
    alias = _library_home() / f"{name}-from-{key}.so"
    if alias.exists():
        try:
            return ca.external(name, str(alias))
        except (OSError, RuntimeError):
            pass  # a damaged alias: build it again
    fn = build()
    out = compiled(fn, (), timeout_s)
    lib = _library(fn, (), compiler)
    if out.class_name() == "External" and lib.exists():
        tmp = alias.with_name(f"{alias.name}.{os.getpid()}.tmp")
        try:
            tmp.unlink(missing_ok=True)
            os.link(lib, tmp)  # the same file under a second name, put in place atomically
            os.replace(tmp, alias)
        except OSError:
            pass  # a read-only or cross-device cache: found by the expression's key next time
    return out


def _library_home():
    import os
    from pathlib import Path

    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "ferry-dock"


def compiled(fn: ca.Function, derivatives: tuple[str, ...] = (), timeout_s: float = 120.0) -> ca.Function:
    """`fn` compiled to machine code with the system C compiler, cached on disk; `fn` itself when
    no compiler is available, compiling fails or takes over `timeout_s`, or DOCK_NO_COMPILE=1 (the
    results agree to rounding). `derivatives` (names of NLP_DERIVATIVES) go into the same library,
    where CasADi finds them by name (jac_<f>, adj1_<f>, fwd1_adj1_<f>).

    The library is keyed by the SHA-256 of the function's serialized expression graph, the
    derivatives asked for, CasADi's version, the compiler, its flags and the machine's kind, so a
    changed model never loads a stale build and a cached one is found without generating its code;
    it lives in $XDG_CACHE_HOME/ferry-dock (default ~/.cache/ferry-dock).
    """
    compiler = _compiler()
    if compiler is None:
        return fn
    lib = _library(fn, derivatives, compiler)
    try:
        if not lib.exists() and not _build([(fn, derivatives, lib)], compiler, timeout_s)[0]:
            return fn
        return ca.external(fn.name(), str(lib))
    except (OSError, RuntimeError):
        return fn
