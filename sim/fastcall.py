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
