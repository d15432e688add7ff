"""One BLAS thread per learning process.

The learners' products are small and latency-bound: a reduced learning step is one rank-one update (BLAS ``dger``)
and one matrix-vector product over a core of a few hundred thousand entries. OpenBLAS splits such products over
its threads, whose hand-offs cost more than they save, and on a loaded machine (the graph's three processes on two
cores, or a sweep's workers) its waiting threads made a step many times dearer (docs/decisions/0020-dense-design.md,
measured). The processes of this package that learn or act (the CLI, the learner and policy nodes, sweep trials)
call :func:`one_blas_thread` once at start; a library user can do the same.

threadpoolctl limits only the libraries already loaded, and numpy and scipy each bring their own OpenBLAS (scipy's
on the first import of ``scipy.linalg``): both are loaded first, so that a call before any other import limits the
BLAS the learners use.
"""

from __future__ import annotations

import importlib

from threadpoolctl import threadpool_limits

BLAS_MODULES = ("numpy", "scipy.linalg")
"""The modules whose BLAS libraries the learners call (numpy's matrix products, scipy's ``dger``)."""


def one_blas_thread() -> None:
    """Load the BLAS libraries of :data:`BLAS_MODULES` and limit every BLAS library loaded in this process to one
    thread, for the rest of the process."""
    for name in BLAS_MODULES:
        importlib.import_module(name)
    threadpool_limits(limits=1, user_api="blas")
