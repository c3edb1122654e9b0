"""Every project exception survives a process pool: it pickles and unpickles with its message and fields."""

from __future__ import annotations

import pickle
import signal

import pytest

from pipeline.control.tracking import TrackingServerUnreachable
from pipeline.control.training import GatesNotPassed
from pipeline.io.errors import ConfigError, InputError, MissingInputError
from pipeline.io.stage import OutputNotWritable, StageBusyError, StageError, StageInterrupted, StageOutputError

ERRORS = [
    InputError("data/raw/rig/flap4.nc", "time", "uniform sampling", "a gap at 1.2 s"),
    InputError("file.nc", "x", "a number"),
    ConfigError("flow.airspeed_ms", "airspeed_ms", "> 0", "0.0"),
    StageError("broke its contract"), StageOutputError("wrote /tmp/x"), StageBusyError("busy"),
    StageInterrupted(signal.SIGTERM), GatesNotPassed("no checkpoint passed"),
    MissingInputError("data/raw/rig/flap4.nc"), OutputNotWritable("metrics/model.json is read-only"),
    TrackingServerUnreachable("mlflow.tracking_uri", "tracking_uri", "a server that answers in 30 s",
                              "http://127.0.0.1:9: connection refused"),
]


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: type(e).__name__)
def test_every_project_error_pickles_with_its_message(error):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error)
    assert str(back) == str(error)
    assert vars(back) == vars(error)


def test_the_list_above_covers_every_project_exception_class():
    import importlib
    import inspect
    import pkgutil

    import pipeline

    found = set()
    for info in pkgutil.walk_packages(pipeline.__path__, "pipeline."):
        if info.name.startswith("pipeline.settings.hydra_plugin") or info.name.endswith("__main__"):
            continue
        try:
            module = importlib.import_module(info.name)
        except Exception:   # noqa: BLE001 -- a module that needs an optional extra
            continue
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, BaseException) and cls.__module__.startswith("pipeline."):
                found.add(cls)
    assert found <= {type(e) for e in ERRORS}, found - {type(e) for e in ERRORS}
