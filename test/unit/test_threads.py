"""one_blas_thread limits the BLAS of numpy and of scipy (each its own OpenBLAS) even when called before they are
imported, as the processes of this package call it first thing."""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
from fuzzy_q_ros.core.threads import one_blas_thread
one_blas_thread()
import json
import fuzzy_q_ros.reduced_learning.learning
from threadpoolctl import threadpool_info
print(json.dumps([[info["filepath"], info["num_threads"]] for info in threadpool_info()
                  if info["user_api"] == "blas"]))
"""


def test_every_blas_the_learners_use_runs_one_thread_after_an_early_call() -> None:
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "4", "OMP_NUM_THREADS": "4"})
    assert done.returncode == 0, done.stderr
    libraries = json.loads(done.stdout)
    assert any("scipy" in path for path, _ in libraries), "scipy's OpenBLAS is loaded by the reduced learner"
    assert libraries and all(threads == 1 for _, threads in libraries), libraries
