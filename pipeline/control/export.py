"""Export of the trained SAC actor as a deterministic controller in plain NumPy, and of the SB3 model.

The actor computes ``delta_cmd = max_deflection * tanh(mean(obs / scale))`` (physical units in, rad out): the
observation normalisation and the action scaling of the training task live inside the exported controller,
so verification and the real-time target feed raw measurements. Its deployment forms (ONNX, C99, an MLflow
model) are built from it in :mod:`pipeline.control.deploy`.

The NumPy form is a controller file (kind ``sac_numpy_actor``, see :mod:`pipeline.control.controller`)
holding the layer weights; :class:`SACNumpyActor` implements the ``Controller`` protocol.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.control.controller import register_controller_kind, save_controller_file

KIND = "sac_numpy_actor"


class SACNumpyActor:
    """Deterministic SAC actor in plain NumPy: ReLU trunk, ReLU mean branch, tanh, scaling.

    ``layers``: list of ``(W (n_in, n_out), b (n_out,))`` in evaluation order; ReLU after every layer except
    the last. The network is evaluated in float32, the precision it was trained in (so that it reproduces the
    SB3 policy to round-off); normalisation and scaling are float64. ``observation_scale`` (n_obs,) divides the physical observation; ``max_deflection`` [rad]
    multiplies the squashed action.
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], observation_scale: np.ndarray,
                 max_deflection: float, observation_names: tuple[str, ...], command_names: tuple[str, ...],
                 dt: float):
        self.layers = [(np.ascontiguousarray(W, dtype=np.float32), np.asarray(b, dtype=np.float32))
                       for W, b in layers]
        self._hidden, self._output = self.layers[:-1], self.layers[-1]
        self.observation_scale = np.asarray(observation_scale, dtype=float)
        self.max_deflection = float(max_deflection)
        self.observation_names = tuple(observation_names)
        self.command_names = tuple(command_names)
        self.dt = float(dt)

    def reset(self, n_runs: int) -> None:
        """Static map: nothing to reset."""

    def action(self, normalised_obs: np.ndarray) -> np.ndarray:
        """Squashed mean action in [-1, 1], shape (n, n_a), for normalised observations (n, n_obs)."""
        x = np.asarray(normalised_obs, dtype=np.float32)
        for W, b in self._hidden:
            x = x @ W
            x += b
            np.maximum(x, 0.0, out=x)
        x = x @ self._output[0]
        x += self._output[1]
        return np.tanh(x, out=x).astype(float)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Flap commands [rad], shape (n_runs, n_cmd), for physical measurements (n_runs, n_obs)."""
        return self.action(obs / self.observation_scale) * self.max_deflection

    def save(self, path: str | Path) -> None:
        arrays = {}
        for i, (W, b) in enumerate(self.layers):
            arrays[f"W{i}"], arrays[f"b{i}"] = W, b
        arrays["observation_scale"] = self.observation_scale
        meta = {"observation_names": list(self.observation_names), "command_names": list(self.command_names),
                "dt": self.dt, "max_deflection_rad": self.max_deflection, "n_layers": len(self.layers),
                "activation": "relu", "output": "tanh"}
        save_controller_file(path, KIND, meta, arrays)


def _load(arrays: dict, meta: dict) -> SACNumpyActor:
    layers = [(arrays[f"W{i}"], arrays[f"b{i}"]) for i in range(int(meta["n_layers"]))]
    return SACNumpyActor(layers, arrays["observation_scale"], meta["max_deflection_rad"],
                         tuple(meta["observation_names"]), tuple(meta["command_names"]), meta["dt"])


register_controller_kind(KIND, _load)


# ---- from SB3 -----------------------------------------------------------------------------------------
def numpy_actor_from_sb3(model, observation_scale: np.ndarray, max_deflection: float,
                         observation_names, command_names, dt: float) -> SACNumpyActor:
    """Copy the deterministic actor of an SB3 SAC ``model`` into a :class:`SACNumpyActor`."""
    from pipeline.control.policy import mean_branch_layers

    return SACNumpyActor(mean_branch_layers(model.actor), observation_scale, max_deflection, observation_names,
                         command_names, dt)


# Zip entry time stamp written for every member of a saved SB3 model (the earliest a zip file can hold).
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def save_sb3_model(model, path: str | Path) -> None:
    """Write an SB3 model (``model.save``) so that the same trained model gives the same bytes.

    SB3 stores three run-dependent values: ``start_time`` (ns at the start of ``learn``; left out, a loaded
    model has 0 and ``learn`` sets it again), the write time of its text members in the zip directory (set to
    1980-01-01 here) and, in the ``data`` member, the ``repr`` of class attributes (``<function ... at
    0x7f...>``: memory addresses; removed, SB3 loads the classes from their ``:serialized:`` entries).
    Everything else (weights, optimiser states, last observations, episode buffer) follows from config and seed.
    """
    import io
    import re
    import zipfile

    from pipeline.io.atomic import atomic_path

    raw = io.BytesIO()
    model.save(raw, exclude=["start_time"])
    fixed = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(raw.getvalue())) as src, zipfile.ZipFile(fixed, "w") as dst:
        for info in src.infolist():
            payload = src.read(info)
            if info.filename == "data":
                payload = re.sub(rb" at 0x[0-9a-fA-F]+", b"", payload)
            member = zipfile.ZipInfo(info.filename, date_time=_ZIP_EPOCH)
            member.compress_type, member.external_attr = info.compress_type, info.external_attr
            dst.writestr(member, payload)
    with atomic_path(path) as tmp:
        tmp.write_bytes(fixed.getvalue())
