"""The column, its settings and trajectories, and its engine builds.

Importing the package sets ``OMP_WAIT_POLICY=PASSIVE`` unless the environment sets it. The
batch kernels (``reference._batch_numba``, numba's OpenMP threading layer) and Pinocchio load
GNU OpenMP, whose idle threads otherwise spin-wait after every parallel region: where the
cores are shared (parallel test workers, a pool of processes, other users) that spinning cost
more CPU than a small batch's work -- measured on a loaded 2-core machine, a 12-member batch
took 3x and a one-member batch 15x the CPU it takes with passive waiting. It changes how idle
threads wait, never a result. Set here, in the package every other one imports first,
because libgomp reads the variable once, when it is loaded.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
