"""Opening user-supplied netCDF files with an error that says which file and what was expected."""

from __future__ import annotations

from pathlib import Path

from pipeline.io.errors import InputError, MissingInputError


def open_netcdf(path: str | Path, what: str):
    """Open ``path`` read-only with the plain netCDF4 library; ``what`` describes the expected file
    (e.g. ``"a rig-data netCDF file"``). Raises :class:`InputError` if it is missing or unreadable."""
    import netCDF4

    path = Path(path)
    if not path.exists():
        raise MissingInputError(path, "(file)", what, "no such file")
    try:
        return netCDF4.Dataset(path, "r")
    except OSError as error:
        raise InputError(path, "(file)", f"{what} readable by netCDF4", str(error)) from None


def masked_samples(variable) -> tuple["np.ndarray", int]:
    """The samples of a netCDF4 variable as floats with every masked one -- ``_FillValue``, ``missing_value``,
    outside ``valid_range``/``valid_min``/``valid_max``, or the type's default fill where no ``_FillValue`` is
    set -- as NaN, and how many were masked. The one rule of every reader of user data (rig files, campaign):
    a fill value is a missing sample, never a number."""
    import numpy as np

    variable.set_auto_mask(True)
    data = np.ma.asarray(variable[:])
    if data.dtype.kind not in "iuf":
        return np.asarray(data), 0
    mask = np.ma.getmaskarray(data)
    return np.ma.filled(data.astype(float), np.nan), int(mask.sum())
