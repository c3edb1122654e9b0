"""Export of the trained SAC actor as a deterministic controller in plain NumPy, and of the SB3 model.

The actor computes ``delta_cmd = max_deflection * tanh(mean(obs / scale))`` (physical units in, rad out): the
observation normalisation and the action scaling of the training task live inside the exported controller,
so verification and the real-time target feed raw measurements. Its deployment forms (ONNX, C99, an MLflow
model) are built from it in :mod:`pipeline.control.deploy`.

The NumPy form (:class:`pipeline.sim.controllers.SACNumpyActor`) is a controller file (kind
``sac_numpy_actor``, see :mod:`pipeline.sim.controller`) holding the layer weights.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.sim.controllers import SACNumpyActor


# ---- from SB3 -----------------------------------------------------------------------------------------
def numpy_actor_from_sb3(model, observation_scale: np.ndarray, max_deflection: float,
                         observation_names, command_names, dt: float, command_history: int = 0,
                         command_filter=None) -> SACNumpyActor:
    """Copy the deterministic actor of an SB3 SAC ``model`` into a :class:`SACNumpyActor`."""
    from pipeline.control.policy import mean_branch_layers

    return SACNumpyActor(mean_branch_layers(model.actor), observation_scale, max_deflection, observation_names,
                         command_names, dt, command_history, command_filter)


def task_actor(model, task) -> SACNumpyActor:
    """The deterministic actor of a SAC ``model`` trained on ``task`` (a :class:`~pipeline.control.task.GLATask`:
    its normalisation, action scaling, signals, command register and filter) as a :class:`SACNumpyActor`."""
    return numpy_actor_from_sb3(model, task.observation_scale, task.max_deflection, task.observation_names,
                                task.command_names, task.dt, task.command_history, task.command_filter)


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
