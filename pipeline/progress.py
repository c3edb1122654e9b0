"""Progress of long stages, on stderr: a tqdm bar on a terminal, otherwise a log line every ~10 s; quiet under CI.

Every stage that runs longer than ~10 s reports through :func:`logger` and :func:`progress`, so that neither
``dvc repro`` nor a sweep job's log stays silent. The loggers are ``pipeline.<stage>``; in a plain stage
process (no logging configured, e.g. under ``dvc repro``) the first :func:`logger` call sends them to stderr
as ``[<stage>] message``; in a Hydra job Hydra's own configuration (console and the job's log file) is used.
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
    def format(self, record: logging.LogRecord) -> str:
        stage = record.name.split(".", 1)[1] if record.name.startswith("pipeline.") else record.name
        return f"[{stage}] {record.getMessage()}"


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
    done = 0
    for item in items:
        yield item
        done += 1
        now = time.perf_counter()
        if now - last >= every_s:
            last = now
            log.info("%s", _line(desc, done, total, now - start))
    log.info("%s", _line(desc, done, total, time.perf_counter() - start))


def _line(desc: str, done: int, total: int | None, elapsed: float) -> str:
    if total:
        eta = elapsed / done * (total - done) if done else float("nan")
        return f"{desc}: {done}/{total}, {elapsed:.0f} s elapsed, ETA {eta:.0f} s"
    return f"{desc}: {done} done, {elapsed:.0f} s elapsed"
