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
# The seeds' median and range of the moving-average reward at each point (empty where a seed's curve is shorter).
SEED_BAND_COLUMNS = ("reward_moving_average_seed_median", "reward_moving_average_seed_low",
                     "reward_moving_average_seed_high")


def training_curve_csv(history_file: Path) -> str:
    """One row per point of the exported seed's training curve (one episode's worth of collected steps): reward,
    its moving average, Q0 and peak-to-peak loads, and the seeds' median and range of the moving average
    (``per_seed[*].episodes``; the exported seed's own values where the file has no per-seed curves).
    Refuses a curve of fewer than two points: a plot of one point is an empty plot."""
    from pipeline.control.seeds import curve_band

    try:
        history = json.loads(Path(history_file).read_text())
        episodes = history["episodes"]
        curves = [entry["episodes"] for entry in history.get("per_seed", []) if "episodes" in entry] or [episodes]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise InputError(str(history_file), "episodes", "a JSON object with a list 'episodes'", str(err)) from None
    if len(episodes) < 2:
        raise InputError(str(history_file), "episodes", "a training curve of at least 2 points (one per episode's "
                         "worth of collected steps)", f"{len(episodes)} point(s)")
    rows = []
    for i, entry in enumerate(episodes):
        missing = [c for c in TRAINING_COLUMNS if c not in entry]
        if missing:
            raise InputError(str(history_file), f"episodes[{i}]", f"keys {list(TRAINING_COLUMNS)}",
                             f"missing {missing}")
        rows.append([entry[c] for c in TRAINING_COLUMNS])
    median, low, high = curve_band([[h["reward_moving_average"] for h in curve] for curve in curves if curve])
    for i, row in enumerate(rows):
        row.extend([median[i], low[i], high[i]] if i < median.size else [None, None, None])
    return csv_text([*TRAINING_COLUMNS, *SEED_BAND_COLUMNS], rows)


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
