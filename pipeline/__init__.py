"""Learning-based gust load alleviation for flexible wings.

Sub-packages, one per domain:

- :mod:`pipeline.model` -- structure, aerodynamics, RFA, gust, ASE assembly, stability
- :mod:`pipeline.actuators` -- nonlinear actuator/sensor blocks, ground-test rig, identification
- :mod:`pipeline.control` -- gymnasium environment, SAC policy, training, export, baselines
- :mod:`pipeline.verification` -- nonlinear closed-loop scenarios and their metrics
- :mod:`pipeline.windtunnel` -- campaign data format, virtual wind tunnel, sim-vs-experiment comparison
- :mod:`pipeline.io` -- file formats, their validation and atomic writing
- :mod:`pipeline.report` -- the self-contained HTML report
"""

import os

__version__ = "0.1.0"

# Reproducible numbers: a multi-threaded BLAS sums in an order that depends on the thread count, which moves
# e.g. the mode shapes by ~1e-10 and, through the chaotic RL training, the trained policy itself. Stages are
# started as `python -m pipeline....`, so this runs before NumPy loads its BLAS: one thread unless the user
# sets the variables (then the numbers are reproducible for that setting). The stages' hot loops are
# single-threaded anyway (small matrices, many steps).
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
