"""The one stage runner: every stage's outputs appear together or not at all, wall times go elsewhere, and a
user sees one line per error.

A stage entry point (``python -m pipeline....``) calls :func:`stage_main` with its body; the body declares its
outputs with :class:`Stage` and writes every one of them through :meth:`Stage.out`::

    def run(cfg) -> dict:
        with Stage("assemble", dirs=[cfg.paths.models, plots], files=[metrics_json],
                   timings_dir=Path(cfg.paths.metrics) / "timings") as stage:
            save_ase_model(model, stage.out(cfg.paths.models) / "ase_30ms.nc")
            with stage.timed("rfa_s"):
                ...

    def main() -> None:
        stage_main("assemble", lambda: run(load_params()))

Contract (docs/stage_contracts.md):

- **Atomic per stage.** :meth:`Stage.out` maps a declared output to a path in a staging folder
  ``<parent>/.gla-staging/<stage>.<pid>/`` next to it (so on the same file system). Only when the body
  succeeded are the staged outputs moved into place: a journal is written, then each old output is renamed
  away and the new one renamed in, then the staging folders (and the old generation) are deleted. A failure
  or a kill before the journal leaves the previous outputs untouched; a kill after it is completed (rolled
  forward) by the next run of the stage, which also deletes whatever a killed run left in its staging
  folders, so no temporary file outlives a later run. Writing a path that is not a declared output is an
  error, and so is a declared file the body did not write.
- **Wall times are not results.** The stage's wall time, its parts (:meth:`Stage.timed`) and whatever the body
  hands to :meth:`Stage.record` go to ``<timings_dir>/<stage>.json`` (``train@flap4`` -> ``train_flap4.json``),
  with the run's provenance (host, platform, command, git commit, start time); in ``dvc.yaml`` that file is
  a plain ``cache: false`` output, neither a DVC metric nor inside a cached output, so identical results hash
  identically and ``dvc metrics diff`` stays empty.
- **JSON without NaN.** :func:`pipeline.io.atomic.write_json` writes non-finite numbers as ``null``.
- **Errors for users.** :func:`stage_main` prints one line (``<stage>: <message>``, plus ``  hint: ...`` where
  there is one) and exits with the status of the error's class (:data:`EXIT_STATUS`); ``GLA_DEBUG=1`` adds the
  traceback. SIGTERM and SIGINT end the stage like a failure (outputs untouched).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import platform
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TypeVar

from pipeline.io.atomic import write_json
from pipeline.io.errors import ConfigError, InputError, MissingInputError

T = TypeVar("T")

STAGING = ".gla-staging"      # folder name next to each output; ignored by git (.gitignore)
_JOURNAL = "commit.json"      # present in a staging folder once its stage's outputs are complete
_OWNER = "owner.json"         # which process stages there (pid, host, process start)
_DEBUG_VARIABLE = "GLA_DEBUG"


# ---- errors of the runner ----------------------------------------------------------------------------------
class StageError(RuntimeError):
    """A stage broke its own contract (a bug in the stage, not in the user's input)."""


class StageOutputError(StageError):
    """The stage wrote a path it does not declare, or did not write one it does."""


class OutputNotWritable(StageOutputError):
    """An output (or the folder it goes into) cannot be replaced: read-only, immutable, or on a read-only file
    system. Found before the first rename, or on a failed rename after which the previous generation was restored;
    the message names the path."""

    hint = "make the path writable (chmod u+w, chattr -i) or remove it, then rerun the stage"


class StageBusyError(StageError):
    """Another live process is running the same stage on the same outputs."""


class StageInterrupted(BaseException):
    """SIGTERM (or SIGHUP) arrived; raised in the main thread so that the stage unwinds like a failure."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    def __reduce__(self):
        return type(self), (self.signum,)


# Exit status per error class (the first class in the error's MRO found here); 2 stays argparse's usage error.
EXIT_STATUS: dict[type, int] = {
    ConfigError: 3,            # a configuration value (params.yaml / conf/) is wrong; also Hydra's and OmegaConf's errors
    InputError: 4,             # an input file is malformed or inconsistent
    FileNotFoundError: 5,      # an input file is missing
    MissingInputError: 5,      # the same, found by a reader (names the file and what it should have been)
    StageOutputError: 6,       # an output cannot be written (read-only: OutputNotWritable), or the stage broke its
                               # output contract (a bug: please report)
    StageBusyError: 7,         # the same stage is already running
    KeyboardInterrupt: 130,    # SIGINT (128 + 2)
}
INTERNAL_ERROR_STATUS = 1

_HINTS: dict[type, str] = {
    ConfigError: "fix the value in conf/ and recompose params.yaml (python -m pipeline.config compose ...)",
    FileNotFoundError: "run the stage that writes it first (dvc repro), or check paths.* in params.yaml",
    MissingInputError: "run the stage that writes it first (dvc repro), or check paths.* in params.yaml",
    StageBusyError: "wait for the other run to finish; if it is gone, delete the staging folder named above",
}


def _is_config_library_error(error: BaseException) -> bool:
    """Hydra's and OmegaConf's own errors (a bad override, a missing or mistyped key): configuration errors."""
    return any(cls.__module__.split(".")[0] in ("hydra", "omegaconf") for cls in type(error).__mro__)


def exit_status(error: BaseException) -> int:
    """The exit status a stage ends with for ``error`` (see :data:`EXIT_STATUS`)."""
    if isinstance(error, StageInterrupted):
        return 128 + error.signum
    for cls in type(error).__mro__:
        if cls in EXIT_STATUS:
            return EXIT_STATUS[cls]
    if _is_config_library_error(error):
        return EXIT_STATUS[ConfigError]
    return INTERNAL_ERROR_STATUS


def error_lines(stage: str, error: BaseException) -> list[str]:
    """What the user reads: ``<stage>: <message>`` and, where there is one, ``  hint: <hint>``."""
    message = " ".join(str(error).split()) or type(error).__name__
    if isinstance(error, FileNotFoundError) and error.filename and str(error.filename) not in message:
        message = f"{error.filename}: {message}"
    hint = getattr(error, "hint", None)
    if hint is None:
        hint = next((h for cls, h in _HINTS.items() if isinstance(error, cls)), None)
    if hint is None and _is_config_library_error(error):
        hint = _HINTS[ConfigError]
    status = exit_status(error)
    if isinstance(error, (StageInterrupted, KeyboardInterrupt)):
        how = message if isinstance(error, StageInterrupted) else "interrupted by SIGINT"
        message = f"{how}; outputs left as they were"
    elif status == INTERNAL_ERROR_STATUS:
        message = f"internal error: {type(error).__name__}: {message}"
        hint = hint or f"rerun with {_DEBUG_VARIABLE}=1 for the traceback"
    lines = [f"{stage}: {message}"]
    if hint:
        lines.append(f"  hint: {hint}")
    return lines


def stage_main(name: str, body: Callable[[], T]) -> T:
    """Run a stage entry point: ``body()`` with SIGTERM/SIGHUP turned into :class:`StageInterrupted`; on any
    error print :func:`error_lines` (and the traceback with ``GLA_DEBUG=1``) and exit with
    :func:`exit_status`. ``SystemExit`` (argparse's usage errors, ``--help``) passes through."""
    previous = {}

    def interrupted(signum, frame):
        raise StageInterrupted(signum)

    from pipeline.progress import configure

    configure(name)
    for signum in (signal.SIGTERM, signal.SIGHUP):
        try:
            previous[signum] = signal.signal(signum, interrupted)
        except (ValueError, OSError):   # not the main thread, or not supported here
            pass
    try:
        return body()
    except SystemExit:
        raise
    except BaseException as error:  # noqa: BLE001 -- every error ends the stage with one line and a status
        if os.environ.get(_DEBUG_VARIABLE, "") not in ("", "0"):
            traceback.print_exc()
        for line in error_lines(name, error):
            print(line, file=sys.stderr, flush=True)
        restored = restore_previous_outputs()
        if restored:
            print(f"{name}: previous outputs restored from DVC's cache: {', '.join(restored)}", file=sys.stderr,
                  flush=True)
        raise SystemExit(exit_status(error)) from None
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


# ---- the previous generation under `dvc repro` -----------------------------------------------------------------
def _md5(data: bytes) -> str:
    import hashlib

    return hashlib.md5(data).hexdigest()


def _copy_object(source: Path, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)


def restore_previous_outputs(stage: str | None = None, root: str | os.PathLike | None = None) -> list[str]:
    """Under ``dvc repro``: put back the outputs of DVC stage ``stage`` (default ``$DVC_STAGE``) that DVC deleted
    before running it, as ``dvc.lock`` records them, from DVC's cache (a ``cache: false`` output from git's
    ``HEAD`` if the committed bytes are the recorded ones). Returns the restored paths (relative to ``root``,
    default the working directory, where DVC runs the stage).

    DVC removes a stage's outputs before its command runs (unless ``persist: true``, which also turns off DVC's
    run-cache); :func:`stage_main` calls this when the stage fails, so a rejected input still leaves the previous
    generation, and the outputs stay what ``dvc.lock`` says. An output already present, or recorded nowhere, is
    left alone.
    """
    stage = stage or os.environ.get("DVC_STAGE")
    root = Path(root or os.getcwd())
    lock_file = root / "dvc.lock"
    if not stage or not lock_file.exists():
        return []
    try:
        import yaml

        entry = (yaml.safe_load(lock_file.read_text()) or {}).get("stages", {}).get(stage) or {}
        outs = [o for o in entry.get("outs") or [] if o.get("md5") and not (root / o["path"]).exists()]
        if not outs:
            return []
        from dvc.repo import Repo

        odb = Repo(str(root)).cache.local
    except Exception:   # noqa: BLE001 -- best effort: the failure itself has been reported already
        return []
    restored = []
    for out in outs:
        path, md5 = out["path"], out["md5"]
        target = root / path
        try:
            if md5.endswith(".dir"):
                manifest = json.loads(Path(odb.oid_to_path(md5)).read_text())
                for item in manifest:
                    _copy_object(Path(odb.oid_to_path(item["md5"])), target / item["relpath"])
            elif Path(odb.oid_to_path(md5)).exists():
                _copy_object(Path(odb.oid_to_path(md5)), target)
            else:
                committed = subprocess.run(["git", "-C", str(root), "show", f"HEAD:./{path}"], capture_output=True,
                                           timeout=30)
                if committed.returncode != 0 or _md5(committed.stdout) != md5:
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(committed.stdout)
        except (OSError, ValueError, KeyError, subprocess.SubprocessError):
            continue
        restored.append(path)
    return restored


# ---- atomic outputs ----------------------------------------------------------------------------------------
def _absolute(path: str | os.PathLike) -> Path:
    return Path(os.path.abspath(os.fspath(path)))


def _stage_id(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.@-]", "_", name)


def timings_file_name(name: str) -> str:
    """``train@flap4`` -> ``train_flap4.json``."""
    return _stage_id(name).replace("@", "_") + ".json"


def _process_start(pid: int) -> str | None:
    """The start time of ``pid`` in clock ticks since boot (Linux), to tell a live owner from a reused pid."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def process_identity() -> dict:
    """``{"host", "pid", "started"}`` of this process: enough for :func:`process_alive` to tell later whether
    it still runs (a reused pid has another start time)."""
    return {"host": socket.gethostname(), "pid": os.getpid(), "started": _process_start(os.getpid())}


def process_alive(owner: dict) -> bool:
    """Whether the process described by ``owner`` (:func:`process_identity`) still runs; a process on
    another host counts as alive (it cannot be checked from here)."""
    if owner.get("host") != socket.gethostname():
        return True
    pid = int(owner.get("pid", -1))
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    started = owner.get("started")
    return started is None or _process_start(pid) in (None, started)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _rmdir_if_empty(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.rmdir()


class Stage:
    """Declared outputs of one stage run, written into staging folders and moved into place together.

    ``dirs``: output folders (each replaced as a whole, so files of an earlier generation do not survive);
    ``files``: output files. ``timings_dir``: where ``<stage>.json`` with the wall times goes (an extra
    declared file output; ``None``: no timings file). Use as a context manager; the outputs are committed when
    the block ends without an exception, otherwise the staged files are deleted and the old outputs stay.
    """

    def __init__(self, name: str, dirs: Iterable[str | os.PathLike] = (), files: Iterable[str | os.PathLike] = (),
                 timings_dir: str | os.PathLike | None = None):
        self.name = name
        self._id = _stage_id(name)
        self.dirs = [_absolute(p) for p in dirs]
        self.files = [_absolute(p) for p in files]
        self.timings_path = None if timings_dir is None else _absolute(Path(timings_dir) / timings_file_name(name))
        if self.timings_path is not None:
            self.files.append(self.timings_path)
        outputs = self.dirs + self.files
        if len(set(outputs)) != len(outputs):
            raise StageOutputError(f"stage {name}: an output is declared twice: {[str(p) for p in outputs]}")
        for a in outputs:
            for b in outputs:
                if a != b and a.is_relative_to(b):
                    raise StageOutputError(f"stage {name}: output {a} lies inside output {b}")
        cwd = _absolute(os.getcwd())
        for directory in self.dirs:
            if cwd.is_relative_to(directory) or any((directory / marker).exists()
                                                     for marker in (".git", ".dvc", "dvc.yaml")):
                raise StageOutputError(f"stage {name}: output folder {directory} holds the working directory or "
                                       "a repository; a stage replaces its output folders as a whole")
        self.parts_s: dict[str, float] = {}
        self.recorded: dict[str, Any] = {}
        self._start = time.perf_counter()
        self._started_utc = datetime.now(timezone.utc).isoformat(timespec="seconds")
        self._startup_s = _seconds_since_process_start()
        self._staging: dict[Path, Path] = {}   # output parent -> its staging folder of this run
        self._created_parents: list[Path] = []  # output parents this run created (removed again if it fails)
        self._active = False

    # -- staging ----------------------------------------------------------------------------------------------
    def _staging_base(self, parent: Path) -> Path:
        return parent / STAGING

    def _staged(self, output: Path) -> Path:
        return self._staging[output.parent] / output.name

    def __enter__(self) -> "Stage":
        self._recover()
        owner = {**process_identity(), "stage": self.name}
        try:
            for output in self.dirs + self.files:
                if output.parent not in self._staging:
                    folder = self._staging_base(output.parent) / f"{self._id}.{os.getpid()}"
                    _remove(folder)
                    missing = [p for p in [output.parent, *output.parent.parents] if not p.exists()]
                    self._created_parents += missing
                    folder.mkdir(parents=True)
                    (folder / _OWNER).write_text(json.dumps(owner))
                    self._staging[output.parent] = folder
            for directory in self.dirs:
                self._staged(directory).mkdir()
        except OSError as error:
            self._discard(failed=True)
            if error.errno in (errno.EROFS, errno.EPERM, errno.EACCES):   # an output's folder cannot be written
                raise _not_writable(self.name, Path(error.filename or output.parent), error) from error
            raise
        except BaseException:
            self._discard(failed=True)
            raise
        self._active = True
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._active = False
        if exc_type is not None:
            self._discard(failed=True)
            return
        try:
            self._write_timings()
            self._check_complete()
        except BaseException:
            self._discard(failed=True)
            raise
        self._commit()

    def out(self, path: str | os.PathLike) -> Path:
        """Where to write the declared output ``path`` (or a path inside a declared folder) in this run."""
        if not self._active:
            raise StageOutputError(f"stage {self.name}: out() outside the stage's `with` block")
        target = _absolute(path)
        for output in self.dirs + self.files:
            if target == output:
                return self._staged(output)
            if output in self.dirs and target.is_relative_to(output):
                staged = self._staged(output) / target.relative_to(output)
                staged.parent.mkdir(parents=True, exist_ok=True)
                return staged
        declared = ", ".join(str(p) for p in self.dirs + self.files)
        raise StageOutputError(f"stage {self.name} writes {target}, which is not one of its declared outputs "
                               f"({declared})")

    # -- timings ----------------------------------------------------------------------------------------------
    @contextlib.contextmanager
    def timed(self, part: str) -> Iterator[None]:
        """Add the wall time [s] of the block to ``parts_s[part]`` of the timings file."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.parts_s[part] = round(self.parts_s.get(part, 0.0) + time.perf_counter() - start, 3)

    def record(self, **values: Any) -> None:
        """Keep run-to-run values (wall times, latencies) for the timings file, never for the metrics."""
        self.recorded.update(values)

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self._start

    def _write_timings(self) -> None:
        if self.timings_path is None:
            return
        payload = {"stage": self.name, "stage_wall_s": round(self.elapsed_s, 3), **self.recorded,
                   **_process_times(self._startup_s), "run": run_provenance(self._started_utc)}
        if self.parts_s:
            payload["parts_s"] = dict(self.parts_s)
        write_json(self._staged(self.timings_path), payload)

    # -- commit, discard, recovery ----------------------------------------------------------------------------
    def _check_complete(self) -> None:
        missing = [str(p) for p in self.files if not self._staged(p).exists()]
        if missing:
            raise StageOutputError(f"stage {self.name} did not write its declared outputs {missing}")

    def _commit(self) -> None:
        """Check, journal, then rename. Every target is checked for writability before the first rename
        (:class:`OutputNotWritable` names the first that is not); SIGTERM/SIGINT/SIGHUP wait until the renames are
        done (a handler raising in the middle would leave a mixed generation); should a rename fail all the same,
        the renames already made are undone and the journal deleted, so the previous generation stays whole."""
        outputs = self.dirs + self.files
        try:
            for output in outputs:
                _check_replaceable(self.name, output)
        except BaseException:
            self._discard(failed=True)
            raise
        pairs = [(str(self._staged(p)), str(p)) for p in outputs]
        journal = self._staging[outputs[0].parent] / _JOURNAL
        with _signals_deferred():
            write_json(journal, {"stage": self.name, "pairs": pairs})
            try:
                _roll_forward(pairs, undo_on_error=True)
            except OSError as error:
                journal.unlink(missing_ok=True)
                self._discard(failed=True)
                raise _not_writable(self.name, Path(error.filename or outputs[0]), error) from error
            except BaseException:
                journal.unlink(missing_ok=True)
                self._discard(failed=True)
                raise
            self._discard()

    def _discard(self, failed: bool = False) -> None:
        for folder in self._staging.values():
            _remove(folder)
            _rmdir_if_empty(folder.parent)
        self._staging = {}
        if failed:   # leave no empty output parents behind either
            for parent in sorted(set(self._created_parents), key=lambda p: len(p.parts), reverse=True):
                _rmdir_if_empty(parent)

    def _recover(self) -> None:
        """Finish a committed run that was killed while moving its outputs; delete what killed runs left."""
        leftovers = []
        for parent in sorted({p.parent for p in self.dirs + self.files}):
            base = self._staging_base(parent)
            for folder in sorted(base.glob(f"{self._id}.*")) if base.is_dir() else []:
                if not folder.name[len(self._id) + 1:].isdigit():
                    continue
                try:
                    owner = json.loads((folder / _OWNER).read_text())
                except (OSError, ValueError):
                    owner = {}
                if owner and int(owner.get("pid", -1)) != os.getpid() and process_alive(owner):
                    raise StageBusyError(f"stage {self.name} is already running (pid {owner.get('pid')} on "
                                         f"{owner.get('host')}, staging folder {folder})")
                leftovers.append(folder)
        for folder in leftovers:
            journal = folder / _JOURNAL
            if journal.exists():
                try:
                    pairs = json.loads(journal.read_text())["pairs"]
                except (OSError, ValueError, KeyError):
                    pairs = []
                _roll_forward(pairs)
        for folder in leftovers:
            _remove(folder)
            _rmdir_if_empty(folder.parent)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold back SIGTERM, SIGINT and SIGHUP: their handlers run when the block ends (Python runs signal handlers
    in the main thread only, so elsewhere nothing is held). SIGKILL cannot be held back; the next run's
    recovery covers it."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {}
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        previous[signum] = signal.signal(signum, lambda number, frame: pending.append(number))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        for signum in pending:
            signal.raise_signal(signum)


def _not_writable(stage: str, path: Path, error: OSError) -> OutputNotWritable:
    reason = error.strerror or type(error).__name__
    return OutputNotWritable(f"stage {stage}: cannot replace output {path} ({reason}); the previous outputs are "
                             "left as they were")


def _writable(path: Path) -> bool:
    """Whether this process may write ``path`` (mode bits, and for root the immutable flag: access(2) reports
    EPERM for ``chattr +i`` files even to root)."""
    return os.access(path, os.W_OK)


def _check_replaceable(stage: str, output: Path) -> None:
    """Raise :class:`OutputNotWritable` unless ``output`` can be renamed away and its new version renamed in:
    its folder writable, and an existing output itself writable (a folder moved to another parent rewrites its
    ``..``; a read-only or immutable file is one its owner protected)."""
    parent = output.parent
    if parent.exists() and not _writable(parent):
        raise OutputNotWritable(f"stage {stage}: the folder {parent} of output {output.name} is not writable; "
                                "nothing was replaced")
    if output.exists() and not output.is_symlink() and not _writable(output):
        raise OutputNotWritable(f"stage {stage}: output {output} is read-only; nothing was replaced")


def _roll_forward(pairs: list[tuple[str, str]], undo_on_error: bool = False) -> None:
    """Move each staged path onto its target; an existing target goes into the staging folder first (as
    ``<name>.old``, deleted with it). Pairs whose staged path is gone were moved already. First every old
    target is moved away, then every new one in; with ``undo_on_error`` a failed rename undoes the renames made
    so far (in reverse order) before the error propagates, so the previous generation is whole again."""
    done: list[tuple[Path, Path]] = []

    def move(source: Path, destination: Path) -> None:
        os.replace(source, destination)
        done.append((source, destination))

    todo = [(Path(staged), Path(target)) for staged, target in pairs if Path(staged).exists()]
    try:
        for staged, target in todo:
            if target.exists() or target.is_symlink():
                old = staged.with_name(staged.name + ".old")
                _remove(old)
                move(target, old)
        for staged, target in todo:
            target.parent.mkdir(parents=True, exist_ok=True)
            move(staged, target)
    except BaseException:
        if not undo_on_error:
            raise
        for source, destination in reversed(done):
            with contextlib.suppress(OSError):
                os.replace(destination, source)
        raise


# ---- what the process cost (timings file only) ---------------------------------------------------------------
def _seconds_since_process_start() -> float | None:
    """Wall time [s] from the creation of this process to now (imports, config, numba's cache), or None where
    it cannot be told.

    On Linux from the kernel's own clock: the process's start in clock ticks since boot (``/proc/self/stat``,
    field 22) against ``CLOCK_BOOTTIME``, good to a tick (10 ms). Elsewhere psutil's ``create_time()``, which is
    an epoch time built from the boot time in whole seconds (``btime``): on the machine of issue 24 every
    stage's start-up read 1.0 s too long that way (a bare interpreter: 1.04 s against 0.04 s of ``time python
    -c pass``), ~16 s of the 56 s the pipeline's start-up seemed to cost."""
    try:
        with open("/proc/self/stat", encoding="ascii") as stream:
            fields = stream.read().rpartition(")")[2].split()   # after the command name, which may hold spaces
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")     # field 22 of the whole line
        return max(time.clock_gettime(time.CLOCK_BOOTTIME) - started, 0.0)
    except (OSError, ValueError, IndexError, AttributeError):
        pass
    try:
        import psutil

        return max(time.time() - psutil.Process().create_time(), 0.0)
    except Exception:   # noqa: BLE001 -- a timing, never a reason to fail a stage
        return None


_PROCESS_TIMERS: dict[str, Callable[[], float]] = {}
"""Process-wide times a lower layer keeps (timings key -> reader of seconds so far), registered with
:func:`register_process_timer`: the stage runner cannot import the layers that keep them."""


def register_process_timer(key: str, read: Callable[[], float]) -> None:
    """Report ``read()`` [s] as ``key`` in every timings file this process writes (e.g. ``compile_s``, numba's
    compilation time, registered by :mod:`pipeline.sim.compiled`). A timer registered again replaces the first."""
    _PROCESS_TIMERS[key] = read


def _process_times(startup_s: float | None) -> dict:
    """``startup_s`` (process start to the stage's start), ``cpu_s`` (user + system CPU time of the process
    and its finished children so far) and the registered process timers (:func:`register_process_timer`) for
    the timings file: the split a pipeline benchmark reads."""
    import resource

    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime
    out = {"cpu_s": round(cpu, 3)}
    if startup_s is not None:
        out["startup_s"] = round(startup_s, 3)
    for key, read in _PROCESS_TIMERS.items():
        try:
            out[key] = round(float(read()), 3)
        except Exception:   # noqa: BLE001 -- a timing, never a reason to fail a stage
            continue
    return out


# ---- provenance of a run (timings file only: it is machine-dependent by nature) ------------------------------
def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(Path(__file__).resolve().parents[2]), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def run_provenance(started_utc: str) -> dict:
    """Who ran the stage, where and when (for the timings file)."""
    import pipeline

    return {"started_utc": started_utc, "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
            "dvc_stage": os.environ.get("DVC_STAGE"), "host": socket.gethostname(), "pid": os.getpid(),
            "platform": platform.platform(), "python": platform.python_version(),
            "pipeline_version": pipeline.__version__, "git_commit": _git_commit()}
