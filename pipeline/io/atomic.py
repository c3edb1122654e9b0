"""Atomic file writing: a stage either writes a complete file or leaves the old one untouched.

Every writer in the project goes through :func:`atomic_path`: the payload is written to a temporary file in
the destination folder and renamed over the target only after the write succeeded, so an interrupted or failed
stage never leaves a half-written output behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator


_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; rename it onto ``target`` when the block succeeds.

    The temporary file keeps the target's suffix (some writers, e.g. matplotlib or scipy.io, pick the format
    from it). On any exception the temporary file is removed and ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or target.suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():
            os.chmod(tmp_path, 0o666 & ~_UMASK)  # mkstemp creates 0600; outputs get the usual permissions
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_json(target: str | os.PathLike, payload: Any) -> None:
    """Write ``payload`` as indented JSON with sorted keys, atomically.

    JSON has no NaN or infinity: non-finite numbers (Python or NumPy floats, also inside arrays) are written as
    ``null``, so every reader -- DVC's metrics, ``jq``, a browser -- parses the file.
    """
    text = json.dumps(json_safe(payload), indent=2, sort_keys=True, allow_nan=False)
    with atomic_path(target) as tmp:
        tmp.write_text(text + "\n")


def json_safe(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays as Python numbers and lists, paths as strings, tuples as lists
    and every non-finite float as ``None``, recursively. Raises ``TypeError`` for anything else JSON cannot hold."""
    if isinstance(value, dict):
        return {_json_key(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return json_safe(_json_default(value))


def _json_key(key: Any) -> Any:
    return key if isinstance(key, (str, int, float, bool)) or key is None else str(json_safe(key))


def write_text(target: str | os.PathLike, text: str) -> None:
    """Write ``text`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)


def csv_text(columns: list[str], rows: list[list]) -> str:
    """A CSV table (header row, then ``rows``; ``\\n`` line ends), cells as :func:`csv_cell` writes them."""
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([csv_cell(v) for v in row] for row in rows)
    return buffer.getvalue()


def csv_cell(value: Any) -> str:
    """One CSV cell: an empty cell for ``None`` and non-finite numbers (what ``dvc plots`` and pandas read as
    missing), ``true``/``false`` for booleans, floats as the shortest text that reads back to the same float."""
    value = json_safe(value)            # NumPy scalars -> Python numbers, NaN/inf -> None
    if value is None or isinstance(value, str):
        return value or ""
    if isinstance(value, bool):
        return str(value).lower()
    # float() / int(): a np.float64 passes json_safe unchanged (a float subclass), and its repr names the type
    return repr(float(value)) if isinstance(value, float) else str(int(value))


def write_csv(target: str | os.PathLike, columns: list[str], rows: list[list]) -> None:
    """Write a CSV table (:func:`csv_text`) atomically."""
    write_text(target, csv_text(columns, rows))


def write_netcdf(dataset, target: str | os.PathLike) -> None:
    """Write an :class:`xarray.Dataset` to netCDF4 atomically, with the CF attributes of
    :func:`pipeline.io.cf.with_cf_attributes`."""
    from pipeline.io.cf import with_cf_attributes

    with atomic_path(target) as tmp:
        with_cf_attributes(dataset).to_netcdf(tmp, engine="netcdf4")


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, (np.generic, np.ndarray)) and np.iscomplexobj(value):
        raise TypeError(f"not JSON serialisable: complex value {value!r}")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
