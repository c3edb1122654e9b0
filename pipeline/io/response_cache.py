"""A content-keyed disk memo for frequency responses that take seconds: computed once for the whole pipeline.

Why: the checkpoint gates of every ``train`` stage, ``verify``, ``baselines`` and ``controllers`` analyse the
implementation loops of the same airspeed models on the same 20 000-point grid (``verify.stability``). The loop's
``A`` is defective (shift registers for the delays, the gust-delay chain), so one response is a Schur form and a
triangular solve per point: 5-18 s for a 313-state loop on the shared 2 cores, tens of them per default run, each
stage in its own process. DVC cannot share such an intermediate between stages; this memo does, without changing
a bit: the key is the SHA-256 of the inputs' bytes (matrices, points, their shapes and dtypes) and of
:data:`FORMAT`, the value is the array the computation returned (``np.save``/``np.load`` round-trip exactly), so
an entry cannot be stale, only absent.

Location: ``$GLA_RESPONSE_CACHE_DIR``, else ``$XDG_CACHE_HOME/gla-pipeline/responses`` (``~/.cache``), next to
numba's kernels (:mod:`pipeline.sim.compiled`). ``GLA_RESPONSE_CACHE=off`` turns it off. Entries are written
atomically (a temporary file, then a rename), unreadable ones are recomputed and replaced, and the folder is kept
under :data:`MAX_BYTES` (oldest entries first).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

FORMAT = "transfer-matrix-v1"   # change when the computation behind the cached values changes
MAX_BYTES = 2 * 1024**3


def cache_dir() -> Path | None:
    """The memo's folder, or None when ``GLA_RESPONSE_CACHE=off``."""
    if os.environ.get("GLA_RESPONSE_CACHE", "").lower() in ("off", "0", "false", "no"):
        return None
    if os.environ.get("GLA_RESPONSE_CACHE_DIR"):
        return Path(os.environ["GLA_RESPONSE_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "gla-pipeline" / "responses"


def content_key(*arrays: np.ndarray) -> str:
    """SHA-256 (hex) of :data:`FORMAT` and every array's dtype, shape and bytes."""
    digest = hashlib.sha256(FORMAT.encode())
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def memoised(compute: Callable[[], np.ndarray], *inputs: np.ndarray) -> np.ndarray:
    """``compute()``, or the array it returned before for the same ``inputs`` (a fresh, writable copy)."""
    folder = cache_dir()
    if folder is None:
        return compute()
    path = folder / f"{content_key(*inputs)}.npy"
    try:
        value = np.load(path, allow_pickle=False)
        os.utime(path)                                # recently used: evicted last
        return value
    except (OSError, ValueError, EOFError):           # absent, unreadable or truncated: compute it again
        pass
    value = compute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, suffix=".tmp", delete=False) as handle:
            np.save(handle, value, allow_pickle=False)
        os.replace(handle.name, path)
        _evict(folder, MAX_BYTES, keep=path)
    except OSError:                                   # a read-only or full disk costs the memo, not the result
        try:
            os.unlink(handle.name)
        except (OSError, NameError):
            pass
    return value


def _evict(folder: Path, max_bytes: int, keep: Path) -> None:
    """Remove the least recently used entries (never ``keep``, the one just written) until the folder holds at
    most ``max_bytes``."""
    entries = []
    for path in folder.glob("*.npy"):
        try:
            stat = path.stat()
        except OSError:
            continue
        entries.append((stat.st_mtime, stat.st_size, path))
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries):
        if total <= max_bytes:
            break
        if path == keep:
            continue
        try:
            path.unlink()
            total -= size
        except OSError:
            pass
