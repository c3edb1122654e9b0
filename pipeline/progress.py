"""Progress of long stages, on stderr: a tqdm bar on a terminal, otherwise a log line every ~10 s; quiet under CI.

Every stage that runs longer than ~10 s reports through :func:`logger` and :func:`progress`, so that neither
``dvc repro`` nor a sweep job's log stays silent. The loggers are ``pipeline.<stage>``; in a plain stage
process (no logging configured, e.g. under ``dvc repro``) the first :func:`logger` call sends them to stderr
as ``HH:MM:SS <stage>: message`` (:func:`configure`, which the stage runner calls, gives every logger of the
process that one format); in a Hydra job Hydra's own configuration (console and the job's log file) is used.
Under CI (``CI`` set and not ``0``/``false``) only warnings are shown; ``GLA_PROGRESS=1`` shows progress there
too, ``GLA_PROGRESS=0`` hides it anywhere.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")

_configured = False


def _flag(name: str) -> bool | None:
    value = os.environ.get(name)
    if value is None or value == "":
        return None
    return value.strip().lower() not in ("0", "false", "no", "off")


def enabled() -> bool:
    """Whether progress is shown: ``GLA_PROGRESS`` if set, else not under CI."""
    explicit = _flag("GLA_PROGRESS")
    return explicit if explicit is not None else not _flag("CI")


class _StageFormatter(logging.Formatter):
    """The one log format of the stages: ``HH:MM:SS <stage>: <message>`` (``stage``: the DVC stage when
    :func:`configure` named it, else the logger's name below ``pipeline.``)."""

    def __init__(self, stage: str | None = None):
        super().__init__()
        self.stage = stage

    def format(self, record: logging.LogRecord) -> str:
        stage = self.stage or (record.name.split(".", 1)[1] if record.name.startswith("pipeline.") else record.name)
        text = f"{time.strftime('%H:%M:%S', time.localtime(record.created))} {stage}: {record.getMessage()}"
        if record.exc_info:
            text += "\n" + self.formatException(record.exc_info)
        return text


def configure(stage: str) -> None:
    """Every log record of this process to stderr as ``HH:MM:SS <stage>: <message>`` (the stage runner calls
    this for each stage, :func:`pipeline.io.stage.stage_main`); libraries' INFO chatter (MLflow's, DVC's)
    above WARNING only."""
    global _configured
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_StageFormatter(stage))
    logging.basicConfig(level=logging.WARNING, handlers=[handler], force=True)
    package = logging.getLogger("pipeline")
    package.handlers.clear()
    package.propagate = True
    package.setLevel(logging.INFO if enabled() else logging.WARNING)
    for name in ("assemble", "demonstrator"):
        logging.getLogger(name).setLevel(logging.INFO if enabled() else logging.WARNING)
    _configured = True


class Eta:
    """Time left [s] for work measured in units (steps, items), from the rate *after the first tenth* of the work:
    the first tenth holds compilation and warm-up (numba, the replay buffer's random start), which made the first
    estimates many times too long. ``None`` until a tenth is done."""

    def __init__(self, total: float, start: float | None = None):
        self.total = float(total)
        self.start = time.perf_counter() if start is None else start
        self._tenth: tuple[float, float] | None = None     # (done, time) when a tenth was first reached

    def __call__(self, done: float, now: float | None = None) -> float | None:
        now = time.perf_counter() if now is None else now
        if self.total <= 0 or done < 0.1 * self.total:
            return None
        if self._tenth is None:
            self._tenth = (done, now)
        base_done, base_time = self._tenth
        if done > base_done and now > base_time:
            rate = (done - base_done) / (now - base_time)
        else:
            rate = done / (now - self.start) if now > self.start else 0.0
        return (self.total - done) / rate if rate > 0 else None


def eta_text(eta: float | None) -> str:
    return "ETA after the first tenth" if eta is None else f"ETA {eta:.0f} s"


def logger(stage: str) -> logging.Logger:
    """The logger ``pipeline.<stage>`` (handler to stderr set up once if nothing configured logging)."""
    global _configured
    root = logging.getLogger()
    if not _configured and not root.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_StageFormatter())
        package = logging.getLogger("pipeline")
        package.addHandler(handler)
        package.propagate = False
        package.setLevel(logging.INFO if enabled() else logging.WARNING)
        _configured = True
    elif not enabled():
        logging.getLogger("pipeline").setLevel(logging.WARNING)
    return logging.getLogger(f"pipeline.{stage}")


def progress(items: Iterable[T], desc: str, stage: str, total: int | None = None,
             every_s: float = 10.0) -> Iterator[T]:
    """Iterate over ``items`` reporting progress: a tqdm bar when stderr is a terminal, else a log line
    (``desc: i/n, elapsed, ETA``) at most every ``every_s`` seconds and one at the end."""
    total = total if total is not None else (len(items) if hasattr(items, "__len__") else None)
    if not enabled():
        yield from items
        return
    if sys.stderr.isatty():
        from tqdm import tqdm

        yield from tqdm(items, desc=f"[{stage}] {desc}", total=total, file=sys.stderr, leave=False)
        return
    log = logger(stage)
    start = last = time.perf_counter()
    eta = Eta(total or 0, start)
    done = logged = 0
    for item in items:
        yield item
        done += 1
        now = time.perf_counter()
        if now - last >= every_s:
            last, logged = now, done
            log.info("%s", _line(desc, done, total, now - start, eta(done, now)))
    if logged != done or done == 0:        # the closing line, unless the last one already said it
        log.info("%s", _line(desc, done, total, time.perf_counter() - start, None))


def _line(desc: str, done: int, total: int | None, elapsed: float, eta: float | None = None) -> str:
    if total:
        tail = "done" if done >= total else eta_text(eta)
        return f"{desc}: {done}/{total}, {elapsed:.0f} s elapsed, {tail}"
    return f"{desc}: {done} done, {elapsed:.0f} s elapsed"
