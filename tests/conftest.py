"""Test configuration: single-threaded BLAS, as the command line uses (granular_dating.cli)."""

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
