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
