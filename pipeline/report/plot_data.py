"""CSV exports of stage outputs for ``dvc plots``: training curves and WRBM attenuation spectra.

The train stage keeps its per-episode history in ``training_history.json`` (next to the policy) and the verify
stage its spectra in netCDF; ``dvc plots`` reads flat CSV/JSON tables, so these functions flatten them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.io.atomic import csv_text
from pipeline.io.errors import InputError

TRAINING_COLUMNS = ("episode", "env_steps", "reward", "reward_moving_average", "q0", "wrbm_p2p", "acc_5a_p2p")


def training_curve_csv(history_file: Path) -> str:
    """One row per complete training episode: reward, its moving average, Q0 and peak-to-peak loads."""
    try:
        episodes = json.loads(Path(history_file).read_text())["episodes"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise InputError(str(history_file), "episodes", "a JSON object with a list 'episodes'", str(err)) from None
    rows = []
    for i, entry in enumerate(episodes):
        missing = [c for c in TRAINING_COLUMNS if c not in entry]
        if missing:
            raise InputError(str(history_file), f"episodes[{i}]", f"keys {list(TRAINING_COLUMNS)}",
                             f"missing {missing}")
        rows.append([entry[c] for c in TRAINING_COLUMNS])
    return csv_text(list(TRAINING_COLUMNS), rows)


def attenuation_csv(spectra_file: Path, case_dim: str, case_format: str) -> str:
    """A spectrum dataset ``wrbm_attenuation(case_dim, frequency)`` [dB] as columns per case.

    ``case_format`` turns a coordinate value into a column suffix, e.g. ``"{:g}ms"`` -> ``attenuation_db_30ms``.
    """
    import xarray as xr

    with xr.open_dataset(spectra_file) as ds:
        if "wrbm_attenuation" not in ds or set(ds.wrbm_attenuation.dims) != {case_dim, "frequency"}:
            raise InputError(str(spectra_file), "wrbm_attenuation", f"a variable with dims ({case_dim}, frequency)",
                             str(dict(ds.sizes)))
        att = ds.wrbm_attenuation.transpose(case_dim, "frequency")
        cases = [case_format.format(v.item() if hasattr(v, "item") else v) for v in att[case_dim].values]
        frequency = np.asarray(att.frequency.values, dtype=float)
        values = np.asarray(att.values, dtype=float)
    columns = ["frequency_hz"] + [f"attenuation_db_{c}" for c in cases]
    rows = [[f"{f:.6g}"] + [f"{v:.6g}" for v in values[:, j]] for j, f in enumerate(frequency)]
    return csv_text(columns, rows)
