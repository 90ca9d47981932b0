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


def compiled(fn: ca.Function) -> ca.Function:
    """`fn` compiled to machine code with the system C compiler, cached on disk; `fn` itself when
    no compiler is available or DOCK_NO_COMPILE=1 (the results agree to rounding).

    The shared library is keyed by the SHA-256 of the generated C code, so a changed model never
    loads a stale build; it lives in $XDG_CACHE_HOME/ferry-dock (default ~/.cache/ferry-dock).
    """
    import os
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    from sim.provenance import sha256_file

    if os.environ.get("DOCK_NO_COMPILE") == "1":
        return fn
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        return fn
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "ferry-dock"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / f"{fn.name()}.c"
            cg = ca.CodeGenerator(src.name, {"with_header": False})
            cg.add(fn)
            cg.generate(tmp + os.sep)
            digest = sha256_file(src)[:16]
            lib = cache / f"{fn.name()}-{digest}.so"
            if not lib.exists():
                cache.mkdir(parents=True, exist_ok=True)
                out = Path(tmp) / lib.name
                subprocess.run(
                    [cc, "-O2", "-fPIC", "-shared", str(src), "-o", str(out), "-lm"],
                    check=True,
                    capture_output=True,
                    timeout=120,
                )
                shutil.move(str(out), lib)  # atomic enough: a reader sees the whole file or none
        return ca.external(fn.name(), str(lib))
    except (OSError, subprocess.SubprocessError, RuntimeError):
        return fn
