"""One thread for the linear algebra library, unless the user asked for another number.

The matrices here have a few rows: a second BLAS thread only contends with the first (OpenBLAS
starts one per core; with one, ``ctrlgen run`` took 40 % less CPU and planning 31 % less wall
time). Imported by the command line before anything loads numpy, since the libraries read
these variables once, when they load.
"""

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
