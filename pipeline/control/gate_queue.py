"""The checkpoint gates of a training on the second core: evaluated in a worker process while learning goes on.

A training evaluates the deployment gates (:mod:`pipeline.control.gates`) at every checkpoint of every seed, and
those evaluations cost more than the learning itself (issue 24: ~27 s of gates against ~10 s of learning per seed
of the default recipe). The learner takes one core (its numba threads only the cores the workers leave,
:func:`pipeline.control.training.train_policies`, and the others too while the workers have nothing to do,
:meth:`GateQueue.busy`), so on a two-core machine the second core would be idle while it learns.
:class:`GateQueue` sends each checkpoint's actor to a worker process that holds its own
:class:`~pipeline.control.gates.GateEvaluator` (models, plant, settings; it keeps its gust responses between
calls) and hands back a :class:`PendingGates` of ``(quantities, missed)``. With a ``record`` (the checkpoint's
own record on the training model, :class:`~pipeline.control.chirp_check.ChirpCheck`: the training chirp's traces
and the linearised spectral radii) the worker computes that too, so that it costs the learner nothing either
(flap4: ~12 s of the learner's process). When the training wants
the answers (at its end, for the policy selection) and one is not there yet, the training's own process takes back
the *newest* evaluation the worker has not started and does it itself, again until the wanted one is done: the
worker works through the queue from the oldest end, the training's process from the newest, so both cores work
through what is left. (Taking back only the wanted one would leave the second core idle: the answers are wanted
oldest first, and the oldest one is always the one the worker has already started -- measured on the flaps1234
stage: 91 s of waiting for 30 evaluations the worker did alone, 13 of them after the learning.)

The numbers are those of the in-process evaluation, bit for bit: a gate evaluation depends only on the actor and
the evaluator's settings (the plant's noise generator restarts from its seed at every call; the gust memo changes
no result, ``tests/test_policy_gates.py``), the worker is a fresh interpreter of the same code (``spawn``, with the
environment :mod:`pipeline.numerics` pinned the kernels in), and ``tests/test_gate_queue.py`` holds a training's
checkpoints equal with and without the worker. ``workers=0`` is the plain in-process path; a worker that cannot
start or dies leaves the remaining evaluations to the training's process (with a warning).

Why a process and not a thread: the gate evaluation is mostly Python and NumPy small-matrix work that holds the
GIL; why not ``joblib``: one long-lived worker with state (the evaluator and its memo) is what
:class:`~concurrent.futures.ProcessPoolExecutor`'s ``initializer`` gives directly.
"""

from __future__ import annotations

import multiprocessing
import os
import warnings
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

import numba

from pipeline.control.gates import GateEvaluator, Gates
from pipeline.sim.compiled import compile_seconds

_WORKER_EVALUATOR: GateEvaluator | None = None
"""The evaluator of a worker process (set by :func:`_start_worker`)."""
_WORKER_RECORD: Callable[[object], dict] | None = None
"""The checkpoint record function of a worker process (None: the gates only)."""


def _start_worker(evaluator: GateEvaluator, record: Callable[[object], dict] | None = None) -> None:
    global _WORKER_EVALUATOR, _WORKER_RECORD
    numba.set_num_threads(1)   # a worker is one core's work: its compiled batches do not thread beside the learner
    _WORKER_EVALUATOR, _WORKER_RECORD = evaluator, record


def _evaluate_in_worker(actor) -> tuple[dict, dict | None, tuple[int, float]]:
    """The gates and the record of ``actor``, and which worker it was with its numba compilation time so far."""
    quantities = _WORKER_EVALUATOR(actor)
    record = None if _WORKER_RECORD is None else _WORKER_RECORD(actor)
    return quantities, record, (os.getpid(), compile_seconds())


class PendingGates:
    """One submitted gate evaluation (:meth:`GateQueue.submit`): :meth:`done` says whether its answer is there,
    :meth:`result` gives ``(quantities, missed)`` and :meth:`record` the queue's record of the actor (None
    without one), waiting for the worker or, if no worker has started it, evaluating it in this process."""

    def __init__(self, queue: "GateQueue", actor, future: Future | None = None,
                 answer: tuple[dict, list[str], dict | None] | None = None):
        self._queue, self._actor, self._future, self._answer = queue, actor, future, answer

    def done(self) -> bool:
        return self._answer is not None

    def result(self) -> tuple[dict, list[str]]:
        return self._complete()[:2]

    def record(self) -> dict | None:
        return self._complete()[2]

    def _complete(self) -> tuple[dict, list[str], dict | None]:
        if self._answer is None:
            self._answer = self._queue.collect(self._future, self._actor)
        return self._answer

    def finished(self) -> bool:
        """Whether its answer is there or a worker has finished it (without waiting)."""
        return self._answer is not None or self._future is None or self._future.done()

    def take_back(self) -> bool:
        """Evaluate it in this process if no worker has started it (True); False if it is done or running."""
        if self._answer is not None or self._future is None or not self._future.cancel():
            return False
        self._answer = self._queue.evaluate(self._actor)
        return True


class GateQueue:
    """``submit(actor) -> PendingGates`` of ``(quantities, missed)`` (:meth:`Gates.check`) for the checkpoints of
    one training, evaluated by ``evaluator`` in ``workers`` worker processes (0: at once, in this process);
    ``record`` (optional, picklable): ``actor -> dict``, evaluated with the gates wherever they are
    (:meth:`PendingGates.record`). Close it when the training is done (:meth:`close`; also a context manager)."""

    def __init__(self, evaluator: GateEvaluator, gates: Gates, workers: int = 0,
                 record: Callable[[object], dict] | None = None):
        if workers < 0:
            raise ValueError(f"workers must be >= 0, got {workers}")
        self.evaluator, self.gates, self.workers, self.record = evaluator, gates, int(workers), record
        self._pool: ProcessPoolExecutor | None = None
        self._submitted: list[PendingGates] = []    # sent to a worker, oldest first (taken back from the end)
        self._worker_compile_s: dict[int, float] = {}   # worker pid -> its numba compilation time [s] so far

    def __call__(self, actor) -> tuple[dict, list[str]]:
        """The gate quantities of ``actor`` and the gates it misses, now, in this process."""
        quantities = self.evaluator(actor)
        return quantities, self.gates.check(quantities)

    def evaluate(self, actor) -> tuple[dict, list[str], dict | None]:
        """``(quantities, missed, record)`` of ``actor``, now, in this process."""
        return (*self(actor), None if self.record is None else self.record(actor))

    def submit(self, actor) -> PendingGates:
        """Queue the gate evaluation of ``actor`` (a picklable controller, e.g. a
        :class:`~pipeline.sim.controllers.SACNumpyActor`); with no worker it is done before this returns."""
        if self.workers > 0:
            try:
                pending = PendingGates(self, actor, future=self._worker_pool().submit(_evaluate_in_worker, actor))
                self._submitted.append(pending)
                return pending
            except (BrokenProcessPool, OSError, RuntimeError) as exc:   # no worker: this process does it
                self._give_up_workers(exc)
        return PendingGates(self, actor, answer=self.evaluate(actor))

    def collect(self, future: Future, actor) -> tuple[dict, list[str], dict | None]:
        """The answer of ``future`` (the worker's evaluation of ``actor``); evaluated here instead if no worker
        has started it, or if the worker is gone. While the worker is still at it, this process evaluates the
        newest submissions the worker has not started (:meth:`_take_back_newest`)."""
        if future.cancel():
            return self.evaluate(actor)
        while not future.done() and self._take_back_newest():
            pass
        try:
            quantities, record, (pid, compile_s) = future.result()
        except BrokenProcessPool as exc:
            self._give_up_workers(exc)
            return self.evaluate(actor)
        self._worker_compile_s[pid] = max(compile_s, self._worker_compile_s.get(pid, 0.0))
        return quantities, self.gates.check(quantities), record

    def busy(self) -> bool:
        """Whether a worker has an evaluation to do: the newest submission is not finished (one worker takes them
        oldest first, so the newest is the last it finishes). The learner reads this to take the second core
        while the worker waits (:func:`pipeline.control.training._learner_threads`)."""
        return bool(self._submitted) and not self._submitted[-1].finished()

    def worker_compile_s(self) -> float:
        """The workers' numba compilation time [s] as their collected answers reported it (0 without workers, or
        where their kernels came from the on-disk cache): a first run's cost the training's own ``compile_s``
        does not see."""
        return sum(self._worker_compile_s.values())

    def _take_back_newest(self) -> bool:
        """Evaluate here the newest submission that no worker has started (its answer kept in its
        :class:`PendingGates`); False when there is none left to take."""
        while self._submitted:
            pending = self._submitted.pop()
            if pending.take_back():
                return True
        return False

    def close(self) -> None:
        """Stop the worker (pending evaluations are dropped: collect them with :meth:`PendingGates.result`
        first)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "GateQueue":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _worker_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_start_worker, initargs=(self.evaluator, self.record))
        return self._pool

    def _give_up_workers(self, exc: BaseException) -> None:
        warnings.warn(f"checkpoint gates: no worker process ({exc!r}); evaluating them in the training's process",
                      RuntimeWarning, stacklevel=3)
        self.workers = 0
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
