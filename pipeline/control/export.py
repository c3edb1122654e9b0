"""Export of the trained SAC actor as a deterministic controller: TorchScript and dependency-free NumPy.

Both forms compute ``delta_cmd = max_deflection * tanh(mean(obs / scale))`` (physical units in, rad out): the
observation normalisation and the action scaling of the training task live inside the exported controller,
so verification and the real-time target feed raw measurements.

The NumPy form is a controller file (kind ``sac_numpy_actor``, see :mod:`pipeline.sim.controller`)
holding the layer weights; :class:`SACNumpyActor` implements the ``Controller`` protocol.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.sim.controllers import SACNumpyActor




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
