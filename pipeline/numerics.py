"""Machine-independent floating-point results: one BLAS thread and one SIMD code path on every x86-64 machine.

Why this exists: the same config and seed must give the same matrices, policies and metrics on any machine. Two
things in the numerical libraries break that without any bug in our code:

- a multi-threaded BLAS sums in an order that depends on the thread count;
- OpenBLAS, MKL, oneDNN, PyTorch's ATen and NumPy pick their kernels by the CPU they find (AVX2, AVX-512, ...),
  and kernels of different vector widths sum in different orders. Measured (identify stage, commit 29ff7e5): the
  identified actuator parameters move in the 15th digit between ``OPENBLAS_CORETYPE=Haswell`` and
  ``SandyBridge`` on one machine; the assembled model moved by ~1e-8 relative between an AMD EPYC (Haswell
  kernels) and the machine of the committed run, and the chaotic RL training turned that into other policies
  (seed median 79.3 % instead of 83.1 %, every training and downstream metric different).

So, before NumPy, SciPy or PyTorch load their libraries (``pipeline/__init__.py`` calls :func:`pin_numerical_kernels`
first; stages start as ``python -m pipeline....``), each library's documented switch is set to one thread and
to the AVX2 + FMA code path (x86-64-v3, every x86-64 CPU since ~2013-2015), unless the user has set the
variable (then the numbers are reproducible for that setting). On a CPU without AVX2 and FMA, or not x86-64,
nothing is pinned but the threads: the libraries' own choice there is the only one that runs.

The hot loops are single-threaded anyway (small matrices, many steps). On the AVX2 machines this project is
measured on (AMD EPYC) the pin selects the kernels the libraries pick there anyway, MKL's excepted; what it costs
on an AVX-512 machine has not been measured.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Iterable, MutableMapping

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: The AVX2 + FMA code path of each library, by its documented environment variable.
AVX2_KERNELS = {
    "OPENBLAS_CORETYPE": "Haswell",       # OpenBLAS (NumPy's and SciPy's wheels): kernel family
    "MKL_CBWR": "AVX2",                   # MKL (PyTorch's BLAS): conditional numerical reproducibility
    "ONEDNN_MAX_CPU_ISA": "AVX2",         # oneDNN (PyTorch's CPU layers)
    "ATEN_CPU_CAPABILITY": "avx2",        # PyTorch's own vectorised kernels
}
#: NumPy's (>= 2.0) dispatched targets above x86-64-v3, switched off where the CPU has AVX-512.
NUMPY_ABOVE_X86_V3 = "X86_V4 AVX512_ICL AVX512_SPR"


def cpu_flags(cpuinfo: str = "/proc/cpuinfo") -> set[str]:
    """The instruction-set flags the kernel reports for the first CPU (empty where the file does not exist)."""
    try:
        with open(cpuinfo, encoding="ascii", errors="replace") as stream:
            for line in stream:
                if line.startswith("flags"):
                    return set(line.partition(":")[2].split())
    except OSError:
        pass
    return set()


def kernel_pins(machine: str, flags: Iterable[str]) -> dict[str, str]:
    """Environment variables that put every numerical library on the AVX2 + FMA path.

    ``machine``: ``platform.machine()``; ``flags``: the CPU's flags (:func:`cpu_flags`). Empty where that path
    cannot run (not x86-64, or no AVX2/FMA).
    """
    flags = set(flags)
    if machine not in ("x86_64", "AMD64") or not {"avx2", "fma"} <= flags:
        return {}
    pins = dict(AVX2_KERNELS)
    if any(flag.startswith("avx512") for flag in flags):
        pins["NPY_DISABLE_CPU_FEATURES"] = NUMPY_ABOVE_X86_V3
    return pins


def pin_numerical_kernels(environ: MutableMapping[str, str] = os.environ) -> dict[str, str]:
    """Set one BLAS thread and the AVX2 + FMA kernels in ``environ`` where the user has not set them.

    Must run before NumPy, SciPy or PyTorch are imported (they read the variables when their libraries load).
    Returns the variables this call set.
    """
    wanted = {name: "1" for name in THREAD_VARIABLES}
    wanted.update(kernel_pins(platform.machine(), cpu_flags()))
    added = {name: value for name, value in wanted.items() if name not in environ}
    environ.update(added)
    return added
