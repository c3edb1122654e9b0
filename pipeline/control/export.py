"""Export of the trained SAC actor as a deterministic controller: TorchScript and dependency-free NumPy.

Both forms compute ``delta_cmd = max_deflection * tanh(mean(obs / scale))`` (physical units in, rad out): the
observation normalisation and the action scaling of the training task live inside the exported controller,
so verification and the real-time target feed raw measurements.

The NumPy form is a controller file (kind ``sac_numpy_actor``, see :mod:`pipeline.control.controller`)
holding the layer weights; :class:`SACNumpyActor` implements the ``Controller`` protocol.
"""

from __future__ import annotations

import functools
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


def torchscript_actor_from_sb3(model, observation_scale: np.ndarray, max_deflection: float):
    """The deterministic actor as a scripted ``torch.nn.Module``: physical observation (n, n_obs) -> rad (float64).

    Built from the same layers as the NumPy form (:func:`pipeline.control.policy.mean_branch_layers`), so an
    odd-symmetric actor exports as its equivalent plain network.
    """
    from pipeline.control.policy import mean_branch_layers

    return torchscript_actor(mean_branch_layers(model.actor), observation_scale, max_deflection)


def torchscript_actor(layers: list[tuple[np.ndarray, np.ndarray]], observation_scale: np.ndarray,
                      max_deflection: float):
    """Scripted actor from ``layers`` [(W (n_in, n_out), b (n_out,)), ...] (ReLU between them, tanh, scaling)."""
    import torch as th
    from torch import nn

    Linear, DeterministicActor = _torchscript_classes()
    modules: list[nn.Module] = []
    for i, (W, b) in enumerate(layers):
        linear = Linear(W.shape[0], W.shape[1])
        with th.no_grad():
            linear.weight.copy_(th.as_tensor(W.T, dtype=th.float32))
            linear.bias.copy_(th.as_tensor(b, dtype=th.float32))
        modules += [linear] if i == len(layers) - 1 else [linear, nn.ReLU()]
    module = DeterministicActor(nn.Sequential(*modules),
                                th.as_tensor(np.asarray(observation_scale), dtype=th.float64),
                                float(max_deflection))
    return th.jit.script(module.eval())


@functools.lru_cache(maxsize=None)
def _torchscript_classes():
    """The module classes of the scripted actor, created once per process (torch is imported only when an actor
    is exported): TorchScript gives a class it has compiled before under another Python class object a mangled
    name (``___torch_mangle_N``), so classes defined anew in every call made a second export in the same process
    differ in bytes from the first."""
    import torch as th
    from torch import nn

    class Linear(nn.Linear):
        # nn.Linear's TorchScript constants are written in set order, which follows Python's per-process string
        # hashing: without them (plain int attributes) the saved code is the same in every process.
        __constants__ = []

    class DeterministicActor(nn.Module):
        def __init__(self, network: nn.Module, scale: th.Tensor, max_deflection: float):
            super().__init__()
            self.network = network
            self.register_buffer("scale", scale)
            self.max_deflection = max_deflection

        def forward(self, obs: th.Tensor) -> th.Tensor:
            # Normalise in float64 as the training environment does, evaluate the network in float32.
            normalised = (obs.to(th.float64) / self.scale).to(th.float32)
            return th.tanh(self.network(normalised)).to(th.float64) * self.max_deflection

    return Linear, DeterministicActor


def save_torchscript(module, path: str | Path) -> None:
    """Write a scripted module; the same module gives the same bytes, wherever the project is installed.

    Saved through a buffer: given a file name, TorchScript names the archive's top folder after it (the atomic
    writer's temporary name is random). The ``*.debug_pkl`` records (source ranges for error messages, holding
    the absolute paths of the installed torch and project sources) are left out; ``torch.jit.load`` does not
    need them.
    """
    import io

    import torch as th

    from pipeline.io.atomic import atomic_path

    buffer = io.BytesIO()
    th.jit.save(module, buffer)
    reader = th._C.PyTorchFileReader(io.BytesIO(buffer.getvalue()))
    kept = io.BytesIO()
    writer = th._C.PyTorchFileWriter(kept)   # the writer torch.save uses: aligned records, its own checksum id
    for name in reader.get_all_records():
        if not name.endswith(".debug_pkl") and name != ".data/serialization_id":
            record = reader.get_record(name)
            writer.write_record(name, record, len(record))
    writer.write_end_of_file()
    del writer
    with atomic_path(path) as tmp:
        tmp.write_bytes(kept.getvalue())


# Zip entry time stamp written for every member of a saved SB3 model (the earliest a zip file can hold).
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


# system_info.txt lines kept by save_sb3_model: the versions that decide a saved model's bytes (all pinned in
# constraints.txt). OS (kernel version), GPU Enabled and OpenAI Gym (present or not) describe the machine.
_SYSTEM_INFO_KEPT = ("Python", "Stable-Baselines3", "PyTorch", "Numpy", "Cloudpickle", "Gymnasium")


def machine_independent_system_info(text: str) -> str:
    """SB3's ``system_info.txt`` (``- Key: value`` lines) without the machine: only :data:`_SYSTEM_INFO_KEPT`,
    Python as major.minor and torch without its build tag (``2.13.0+cpu`` and ``2.13.0+cu121`` compute the
    same on the CPU)."""
    kept = []
    for line in text.splitlines():
        key, _, value = line.removeprefix("- ").partition(": ")
        if key not in _SYSTEM_INFO_KEPT:
            continue
        if key == "Python":
            value = ".".join(value.split(".")[:2])
        elif key == "PyTorch":
            value = value.split("+")[0]
        kept.append(f"- {key}: {value}")
    return "\n".join(kept) + "\n"


def save_sb3_model(model, path: str | Path) -> None:
    """Write an SB3 model (``model.save``) so that the same trained model gives the same bytes.

    SB3 stores three run-dependent values: ``start_time`` (ns at the start of ``learn``; left out, a loaded
    model has 0 and ``learn`` sets it again), the write time of its text members in the zip directory (set to
    1980-01-01 here) and, in the ``data`` member, the ``repr`` of class attributes (``<function ... at
    0x7f...>``: memory addresses; removed, SB3 loads the classes from their ``:serialized:`` entries).
    And one machine-dependent member, ``system_info.txt``: the kernel's version string, the Python patch level,
    whether a GPU is present and torch's build tag; it keeps only what decides the model's bytes
    (:func:`machine_independent_system_info`). SB3 reads it only to print it (``load(print_system_info=True)``).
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
            elif info.filename == "system_info.txt":
                payload = machine_independent_system_info(payload.decode()).encode()
            member = zipfile.ZipInfo(info.filename, date_time=_ZIP_EPOCH)
            member.compress_type, member.external_attr = info.compress_type, info.external_attr
            dst.writestr(member, payload)
    with atomic_path(path) as tmp:
        tmp.write_bytes(fixed.getvalue())
