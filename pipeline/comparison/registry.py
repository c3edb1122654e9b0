"""Which controllers the comparison runs: every SAC policy and every baseline, loaded through one interface.

A :class:`ComparedController` is a controller (:class:`~pipeline.sim.controller.Controller`, loaded with
:func:`~pipeline.sim.controllers.load_controller` whatever its file kind) with what the table needs beside
its behaviour: ``kind`` (``sac`` or ``baseline``), ``family`` (``sac``, ``static_gain``, ``damper``, ``lqg``),
the actuator set, the file it came from and where its design effort is recorded -- the wall time of the SAC
training loop (``train_wall_s`` of ``metrics/timings/train_<set>.json``) or of the baseline's synthesis
(``controllers.<name>.design_wall_time_s`` of ``metrics/timings/baselines.json``). Wall times are timings,
not results: the comparison names the file and key (``design_source``) and does not read them, so a rerun
with the same results gives the same comparison (the report reads them).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.sim.controller import Controller, active_flaps
from pipeline.sim.controllers import load_controller
from pipeline.io.errors import InputError, MissingInputError
from pipeline.io.headline import summaries_dir
from pipeline.settings import ControllersConfig, PathsConfig
from pipeline.report.inputs import load_metrics_file

SAC, BASELINE = "sac", "baseline"


@dataclass(frozen=True)
class ComparedController:
    """One controller of the comparison and its provenance. ``design_source``: ``<timings file>:<key>`` of the
    wall time [s] that ``design_effort`` describes."""

    name: str
    kind: str              # "sac" | "baseline"
    family: str            # "sac" | "static_gain" | "damper" | "lqg"
    actuator_set: str
    controller: Controller
    file: str
    design_effort: str     # what the wall time at design_source measures
    design_source: str

    @property
    def flaps(self) -> tuple[str, ...]:
        return active_flaps(self.controller)


def _read_json(path: Path) -> dict:
    if not path.exists():
        raise MissingInputError(path, "(file)", "the baselines stage's summary (JSON)", "no such file")
    return load_metrics_file(path)


def sac_policies(sets, policies_dir: Path, policy_file: str, timings_dir: Path) -> list[ComparedController]:
    """The exported SAC actors ``<policies_dir>/<set>/<policy_file>``, each with where its training time is."""
    out = []
    for name in sets:
        path = Path(policies_dir) / str(name) / policy_file
        out.append(ComparedController(
            name=str(name), kind=SAC, family=SAC, actuator_set=str(name), controller=load_controller(path),
            file=str(path), design_effort="SAC training loop",
            design_source=f"{Path(timings_dir) / f'train_{name}.json'}:train_wall_s"))
    return out


def baselines(summary_file: Path, root: Path, timings_file: Path | None = None) -> list[ComparedController]:
    """Every controller listed in the baselines stage's summary (``controllers.<name>``: ``family``,
    ``actuator_set``, ``controller_file`` relative to ``root``), each with where its synthesis time is in
    ``timings_file`` (default ``metrics/timings/baselines.json``)."""
    metrics_file = summary_file
    if timings_file is None:
        timings_file = Path("metrics") / "timings" / "baselines.json"
    payload = _read_json(Path(metrics_file))
    listed = payload.get("controllers")
    if not isinstance(listed, dict) or not listed:
        raise InputError(metrics_file, "controllers", "a non-empty mapping of baseline names", repr(listed))
    out = []
    for name, entry in listed.items():
        for key in ("family", "actuator_set", "controller_file"):
            if not isinstance(entry.get(key), str):
                raise InputError(metrics_file, f"controllers.{name}.{key}", "a string", repr(entry.get(key)))
        path = Path(root) / entry["controller_file"]
        out.append(ComparedController(
            name=str(name), kind=BASELINE, family=entry["family"], actuator_set=entry["actuator_set"],
            controller=load_controller(path), file=str(path), design_effort="synthesis",
            design_source=f"{timings_file}:controllers.{name}.design_wall_time_s"))
    return out


def compared_controllers(c: ControllersConfig, paths: PathsConfig, root: Path) -> list[ComparedController]:
    """SAC policies (``controllers.sac_sets``) then baselines (``controllers.baselines_metrics``), from the typed
    ``controllers`` group ``c`` and ``paths`` group (relative to ``root``); names must be unique because they
    label the table rows and the MLflow runs."""
    metrics_dir = Path(root) / paths.metrics
    timings_dir = metrics_dir / "timings"
    found = (sac_policies(list(c.sac_sets), Path(root) / paths.policies, str(c.policy_file), timings_dir)
             + baselines(summaries_dir(metrics_dir) / str(c.baselines_metrics), Path(root),
                         timings_dir / "baselines.json"))
    names = [entry.name for entry in found]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise InputError("controllers.sac_sets", "name", "controller names distinct from the baselines'",
                         str(duplicated))
    return found
