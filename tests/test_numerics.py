"""The numerical-kernel pin (pipeline/numerics.py): one BLAS thread and the AVX2 + FMA code path everywhere."""

import json
import os
import subprocess
import sys

import pytest

from pipeline.config import REPO_ROOT
from pipeline.numerics import AVX2_KERNELS, NUMPY_ABOVE_X86_V3, cpu_flags, kernel_pins, pin_numerical_kernels


def test_avx2_machine_gets_the_avx2_kernels_and_numpy_keeps_its_dispatch():
    assert kernel_pins("x86_64", {"sse2", "avx", "avx2", "fma"}) == AVX2_KERNELS
    assert kernel_pins("x86_64", {"avx2", "fma"})["OPENBLAS_CORETYPE"] == "Haswell"


def test_avx512_machine_also_switches_numpys_wider_loops_off():
    pins = kernel_pins("x86_64", {"avx2", "fma", "avx512f", "avx512bw"})
    assert pins["NPY_DISABLE_CPU_FEATURES"] == NUMPY_ABOVE_X86_V3
    assert pins["OPENBLAS_CORETYPE"] == "Haswell"


@pytest.mark.parametrize("machine, flags", [("x86_64", {"avx", "sse4_2"}),      # no AVX2: would not run
                                            ("x86_64", {"avx2"}),               # no FMA
                                            ("aarch64", {"asimd", "fp"})])      # not x86-64
def test_no_kernel_pin_where_the_avx2_path_cannot_run(machine, flags):
    assert kernel_pins(machine, flags) == {}


def test_cpu_flags_read_from_cpuinfo(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nflags\t\t: fpu sse2 avx2 fma\n\nprocessor\t: 1\n"
                    "flags\t\t: fpu\n")
    assert cpu_flags(str(info)) == {"fpu", "sse2", "avx2", "fma"}
    assert cpu_flags(str(tmp_path / "missing")) == set()


def test_the_users_settings_are_kept():
    environ = {"OPENBLAS_CORETYPE": "SandyBridge", "OMP_NUM_THREADS": "4"}
    added = pin_numerical_kernels(environ)
    assert environ["OPENBLAS_CORETYPE"] == "SandyBridge" and environ["OMP_NUM_THREADS"] == "4"
    assert "OPENBLAS_CORETYPE" not in added and added["OPENBLAS_NUM_THREADS"] == "1"


def _blas_in_a_fresh_interpreter(environ: dict) -> list[dict]:
    code = ("import pipeline, numpy, threadpoolctl, json; numpy.ones(3) @ numpy.ones(3); "
            "print(json.dumps([{'api': i['internal_api'], 'arch': i.get('architecture'), 'threads': i['num_threads']}"
            " for i in threadpoolctl.threadpool_info() if i['user_api'] == 'blas']))")
    out = subprocess.run([sys.executable, "-c", code], env=environ, cwd=REPO_ROOT, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout)


def _clean_environ() -> dict:
    names = set(AVX2_KERNELS) | {"NPY_DISABLE_CPU_FEATURES", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                 "MKL_NUM_THREADS"}
    return {k: v for k, v in os.environ.items() if k not in names}


def test_a_stage_process_loads_numpy_with_one_thread_and_the_pinned_kernels():
    """What a stage (`python -m pipeline....`) gets: the pin is in place before NumPy loads OpenBLAS."""
    blas = _blas_in_a_fresh_interpreter(_clean_environ())
    openblas = [b for b in blas if b["api"] == "openblas"]
    assert openblas and all(b["threads"] == 1 for b in openblas)
    expected = kernel_pins(os.uname().machine, cpu_flags()).get("OPENBLAS_CORETYPE")
    if expected:
        assert {b["arch"] for b in openblas} == {expected}
    environ = _clean_environ() | {"OPENBLAS_CORETYPE": "SandyBridge"}
    if "avx" in cpu_flags():
        assert {b["arch"] for b in _blas_in_a_fresh_interpreter(environ) if b["api"] == "openblas"} == {"Sandybridge"}
