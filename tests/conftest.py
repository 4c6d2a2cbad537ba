"""Test configuration.

The machines this suite runs on have two cores; the dense eigenvalue problems of the tests are
small, and multithreaded BLAS only adds contention there. Keep BLAS single-threaded, as set
before numpy is first imported.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
