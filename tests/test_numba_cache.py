"""numba's on-disk cache is shared by copies of the project in other folders (DVC's temporary experiment copies,
CI checkouts): pipeline/sim/compiled.py keys it by the module's source, not by its folder."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

MODULE = textwrap.dedent("""
    import sys
    if sys.argv[1] == "project":
        import pipeline.sim.compiled  # noqa: F401  (registers the project's cache locator)
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return 2.0 * x

    twice(1.0)
    print(twice.stats.cache_hits and sum(twice.stats.cache_hits.values()) or 0)
""")


def _hits(folder, cache, mode: str) -> int:
    folder.mkdir()
    (folder / "kernel.py").write_text(MODULE)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    done = subprocess.run([sys.executable, str(folder / "kernel.py"), mode], env=env, capture_output=True,
                          text=True, timeout=300, check=True)
    return int(done.stdout.strip().splitlines()[-1])


def test_a_copy_in_another_folder_loads_the_compiled_kernel(tmp_path):
    cache = tmp_path / "numba-cache"
    assert _hits(tmp_path / "checkout", cache, "project") == 0           # compiled and cached
    assert _hits(tmp_path / "exp-copy-1", cache, "project") >= 1         # the same source elsewhere: loaded
    # numba's own locator (keyed by the folder) compiles again in a new folder: what the project's avoids
    assert _hits(tmp_path / "exp-copy-2", cache, "numba") == 0


TIMED = textwrap.dedent("""
    import pipeline.sim.compiled  # noqa: F401  (registers the compile timer with the stage runner)
    from numba import njit
    from pipeline.io.stage import _process_times

    @njit(cache=True)
    def thrice(x):
        return 3.0 * x

    thrice(1.0)
    print(_process_times(None)["compile_s"])
""")


def test_the_timings_report_compilation_only_where_the_cache_missed(tmp_path):
    folder, cache = tmp_path / "checkout", tmp_path / "numba-cache"
    folder.mkdir()
    (folder / "kernel.py").write_text(TIMED)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}

    def compile_s() -> float:
        done = subprocess.run([sys.executable, str(folder / "kernel.py")], env=env, capture_output=True, text=True,
                              timeout=300, check=True)
        return float(done.stdout.strip().splitlines()[-1])

    assert compile_s() > 0.0           # compiled: the time is there
    assert compile_s() == 0.0          # loaded from the cache: nothing compiled
