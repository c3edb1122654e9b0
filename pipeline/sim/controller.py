"""The controller interface shared by SAC policies and model-based baselines.

A controller is what runs on the real-time computer: physical measurements in, flap commands out. Everything
that closes a loop (verification, the virtual wind tunnel, baselines' design checks) talks to this interface
only, so a trained SAC actor and an H-infinity design are interchangeable in every scenario.

Conventions
-----------
- ``observation_names``: signal names of the ASE model outputs the controller reads, in order, e.g.
  ``("acc_4a", "acc_4b", "acc_5a", "acc_5b", "flap4")`` (m/s^2 and rad, as measured: no normalisation; a
  controller that needs normalisation carries its own scales).
- ``command_names``: the ASE model inputs it drives, e.g. ``("flap4_cmd",)`` [rad].
- ``__call__(obs)`` takes ``obs`` of shape ``(n_runs, n_obs)`` and returns ``(n_runs, n_cmd)``; it is called
  once per controller sample ``dt`` (1 ms). Dynamic controllers keep their state per run and are reset with
  ``reset(n_runs)`` before a simulation.
- ``compiled_form`` (optional class attribute): the name of the controller's form in the compiled engine
  (:mod:`pipeline.sim.compiled`). Only a class that sets it *itself* runs compiled -- a subclass that changes the
  behaviour and does not declare it runs in the NumPy engine, never as its parent's compiled copy.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    observation_names: tuple[str, ...]
    command_names: tuple[str, ...]
    dt: float

    def reset(self, n_runs: int) -> None:
        """Clear internal states for ``n_runs`` parallel runs (no-op for static maps)."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Flap commands [rad], shape (n_runs, n_cmd), for measurements ``obs``, shape (n_runs, n_obs)."""


def active_flaps(controller: Controller) -> tuple[str, ...]:
    """Flap names a controller commands, e.g. ``("flap3", "flap4")``."""
    return tuple(name.removesuffix("_cmd") for name in controller.command_names)


# ---- persistence ---------------------------------------------------------------------------------------
# A controller file is one ``.npz``: its arrays plus a JSON string ``meta`` holding ``kind``,
# ``observation_names``, ``command_names``, ``dt`` and kind-specific fields. This module writes it (every kind's
# ``save`` calls :func:`save_controller_file`); :func:`pipeline.sim.controllers.load_controller` reads any kind
# through the registry of loaders beside the kinds that register in it (kept here, the registry had to name
# pipeline.sim.controllers for importlib: a circle between the protocol and its implementations).


def save_controller_file(path, kind: str, meta: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write a controller file atomically (used by each controller's ``save``)."""
    import json

    from pipeline.io.atomic import atomic_path

    payload = {"kind": kind, **meta}
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(payload)), **arrays)
