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

from pipeline.numerics import pin_numerical_kernels

__version__ = "0.1.0"

# Reproducible numbers on any machine: one BLAS thread and one SIMD code path (pipeline/numerics.py says why).
# Stages are started as `python -m pipeline....`, so this runs before NumPy, SciPy or PyTorch load their
# libraries; variables the user has set are kept.
pin_numerical_kernels()
