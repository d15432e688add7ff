"""One BLAS thread per learning process.

The learners' products are small and latency-bound: a reduced learning step is one rank-one update (BLAS ``dger``)
and one matrix-vector product over a core of a few hundred thousand entries. OpenBLAS splits such products over
its threads, whose hand-offs cost more than they save, and on a loaded machine (the graph's three processes on two
cores, or a sweep's workers) its waiting threads made a step many times dearer (docs/decisions/0020-dense-design.md,
measured). The processes of this package that learn or act (the CLI, the learner and policy nodes, sweep trials)
call :func:`one_blas_thread` once at start; a library user can do the same.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits


def one_blas_thread() -> None:
    """Limit every BLAS library loaded in this process to one thread, for the rest of the process."""
    threadpool_limits(limits=1, user_api="blas")
