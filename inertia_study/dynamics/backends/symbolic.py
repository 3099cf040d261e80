"""The closed-form Lagrange-Euler (Uicker-Kahn) inertia matrix, derived per robot, as backends.

The matrix is derived by computer algebra (:mod:`inertia_study.dynamics.backends.closedform.derive`), turned
into straight-line code with shared subexpressions (:mod:`inertia_study.dynamics.backends.closedform.codegen`)
and cached per robot (:mod:`inertia_study.io.closedform_cache`). The same generated program runs
on three engines:

* ``symbolic``: the per-sample function compiled by numba, parallel over samples;
* ``symbolic-numpy``: the vectorised numpy function, a whole sub-chunk of samples per line;
* ``symbolic-c``: the generated C source, compiled with the system compiler, called through
  ctypes on parallel threads (ctypes releases the GIL).

Fixed-base chains and trees; the derivation grows quickly with the number of generic joints
(about 7 s for a random 6-joint chain, well under a second for the shipped 6-axis arms).
"""

from __future__ import annotations

import ctypes
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from inertia_study.dynamics import opcount
from inertia_study.dynamics.backends.linkframe import link_chain_from_model
from inertia_study.dynamics.opcount import Operations, Tally
from inertia_study.errors import UnsupportedModel
from inertia_study.model.limits import MAX_SYMBOLIC_JOINTS, LimitExceeded

SUBCHUNK = 512  # samples per numpy pass: keeps the temporaries in cache


def check_derivable(joints: int, method: str) -> None:
    """Refuse a derivation the computer algebra cannot finish in reasonable time and memory.

    The work grows steeply with the number of joints (seconds for 6 generic joints, far
    beyond any budget for 30), so the number is bounded by :data:`MAX_SYMBOLIC_JOINTS`.

    Raises:
        UnsupportedModel: more joints than the limit, naming it and the other methods.

    """
    try:
        MAX_SYMBOLIC_JOINTS.check(joints, f"method {method!r} derives H by computer algebra, whose work grows steeply "
                                          "with the joints: the model has ")
    except LimitExceeded as err:
        raise UnsupportedModel(f"{err}; choose another {{method}} (crba-batched computes any chain)",
                               parameters=("method",)) from None


class Symbolic:
    """Generated closed-form code compiled by numba (fixed-base chains and trees)."""

    name = "symbolic"

    def __init__(self, model) -> None:
        from inertia_study.io.closedform_cache import cache_dir, load_module, model_key, module_path

        self.links = link_chain_from_model(model, self.name)
        if not (cache_dir() / f"{model_key(self.links)}.py").is_file():  # a derivation to come: bounded
            check_derivable(self.links.n, self.name)
        self.path = module_path(self.links)
        self.module = load_module(self.path)

    @property
    def size(self) -> int:
        """Rows of H."""
        return self.links.n

    @property
    def strategy(self) -> str:
        """How the code was built: ``horner`` or ``monomials``."""
        return self.module.STRATEGY

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``."""
        self.module.inertia_batch(np.ascontiguousarray(q, dtype=np.float64), out)

    def count_operations(self, q: np.ndarray) -> Operations:
        """Count one sample by running the generated numpy function on counted numbers."""
        n = self.links.n
        out = opcount.scratch((1, n, n))
        with opcount.counting() as tally:
            self.module.inertia_matrix(opcount.counted(np.asarray(q, dtype=float)[None]), out)
        return Operations({"closed form": tally}, opcount.values(out[0]))

    def static_operations(self) -> Tally:
        """The operation counts written in the generated code."""
        return Tally(self.module.MULTIPLICATIONS, self.module.ADDITIONS, self.module.TRIG)


class SymbolicNumpy(Symbolic):
    """Generated closed-form code as vectorised numpy (one array operation per line)."""

    name = "symbolic-numpy"

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``."""
        function = self.module.inertia_matrix
        for start in range(0, len(q), SUBCHUNK):
            function(q[start:start + SUBCHUNK], out[start:start + SUBCHUNK])


class SymbolicC(Symbolic):
    """Generated closed-form C code, compiled once per robot and called through ctypes."""

    name = "symbolic-c"

    def __init__(self, model) -> None:
        from inertia_study.io.closedform_cache import shared_library

        super().__init__(model)
        self.library = ctypes.CDLL(str(shared_library(self.path)))
        self.function = self.library.inertia_matrix
        self.function.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        self.function.restype = None
        self.threads = max(1, min(os.cpu_count() or 1, 8))

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        target = out if (out.flags.c_contiguous and out.dtype == np.float64) else np.empty(out.shape)
        bounds = np.linspace(0, len(q), self.threads + 1).astype(int)

        def run(part: int) -> None:
            lo, hi = bounds[part], bounds[part + 1]
            if hi > lo:
                self.function(hi - lo, q[lo:hi].ctypes.data, target[lo:hi].ctypes.data)

        if self.threads == 1 or len(q) < 1024:
            run_all = range(self.threads)
            for part in run_all:
                run(part)
        else:
            with ThreadPoolExecutor(self.threads) as pool:
                list(pool.map(run, range(self.threads)))
        if target is not out:
            out[...] = target
