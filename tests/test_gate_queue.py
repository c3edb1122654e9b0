"""The checkpoint gates on a worker process (pipeline/control/gate_queue.py) give the in-process numbers, bit for
bit, whether the worker or the training's process evaluates a checkpoint; a training with the worker keeps the
checkpoints, their key order and the selection of one without."""

from __future__ import annotations

import os

import numpy as np

from pipeline.config import scenario_settings, training_settings
from pipeline.control.gate_queue import GateQueue
from pipeline.control.gates import GateEvaluator, Gates
from pipeline.control.training import train_policies
from pipeline.model.toy import toy_ase_model
from pipeline.sim.actuators import ActuatorParams
from pipeline.sim.implementation import ImplementationPlant

from test_closed_loop import StaticGain
from test_compiled_loop import sac_actor
from test_policy_gates import _stage_config
from test_verification_stage import ACC, DAMPER, small_config


def _bits(quantities: dict) -> list[bytes]:
    return [np.float64(quantities[k]).tobytes() for k in sorted(quantities)]


def _evaluator_setup():
    """(config, a function making a fresh toy GateEvaluator on three airspeeds, the gates)."""
    cfg = small_config()
    models = {u: toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)}
    plant = ImplementationPlant(actuators=ActuatorParams.from_config(cfg.actuators),
                                sensor_delay_s=cfg.actuators.sensor_delay_s,
                                sensor_noise_ms2=cfg.actuators.sensor_noise_ms2, seed=3)
    gates = Gates(gain_margin_db_min=6.0, airspeeds_ms=(30.0, 40.0, 50.0))
    return cfg, lambda: GateEvaluator(models, plant, set_name="flap4", **scenario_settings(cfg)), gates


def test_worker_and_training_process_give_the_same_bits():
    """Four controllers through a queue with one worker: the first ones by the worker, the last one taken back
    and evaluated here (its result is asked for first, before the worker reaches it) -- every one equals the
    in-process evaluation bit for bit, and the gates missed are the same."""
    _, new_evaluator, gates = _evaluator_setup()
    controllers = [StaticGain(np.array(DAMPER), observation_names=ACC, command_names=("flap4_cmd",)),
                   sac_actor(ACC + ("flap4",), ("flap4_cmd",), seed=4),
                   sac_actor(ACC + ("flap4",), ("flap4_cmd",), seed=5),
                   sac_actor(ACC + ("flap4",), ("flap4_cmd",), seed=6)]
    local = GateQueue(new_evaluator(), gates)
    expected = [local(c) for c in controllers]
    with GateQueue(new_evaluator(), gates,
                   workers=1) as queue:
        futures = [queue.submit(c) for c in controllers]
        last = futures[-1].result()               # not started by the worker yet: evaluated here
        results = [f.result() for f in futures[:-1]] + [last]
        # the worker's answers say who it was (one worker, not this process) and its numba compilation so far
        assert list(queue._worker_compile_s) != [os.getpid()] and len(queue._worker_compile_s) == 1
    for (quantities, missed), (want, want_missed) in zip(results, expected):
        assert list(quantities) == list(want) and _bits(quantities) == _bits(want)
        assert missed == want_missed


def test_the_training_process_takes_back_the_newest_while_the_worker_has_the_oldest():
    """Asked for the oldest answer, which the worker has (the pool hands it out at once), the training's
    process does not sit and wait: it evaluates the newest submission the worker has not started -- that one is
    done before anybody asks for it -- and every answer is still the in-process one, bit for bit."""
    _, new_evaluator, gates = _evaluator_setup()
    controllers = [sac_actor(ACC + ("flap4",), ("flap4_cmd",), seed=s) for s in (4, 5, 6, 7)]
    local = GateQueue(new_evaluator(), gates)
    expected = [local(c) for c in controllers]
    with GateQueue(new_evaluator(), gates,
                   workers=1) as queue:
        pending = [queue.submit(c) for c in controllers]
        assert not any(p.done() for p in pending) and queue.busy()
        first = pending[0].result()                  # the worker's (it starts in seconds, spawned)
        assert pending[-1].done()                    # taken back and evaluated here meanwhile
        results = [first] + [p.result() for p in pending[1:]]
        assert not queue.busy()                      # every answer is in: the learner may take the core
    for (quantities, missed), (want, want_missed) in zip(results, expected):
        assert list(quantities) == list(want) and _bits(quantities) == _bits(want)
        assert missed == want_missed


CHIRP_RECORD = ("checkpoint_wrbm_p2p", "checkpoint_acc_5a_p2p", "checkpoint_spectral_radius",
                "checkpoint_spectral_radius_max", "time", "wrbm", "acc_5a")
"""The checkpoint record's first keys (ChirpCheck's), in the order the training history has always had them."""


def test_a_training_with_the_worker_keeps_every_checkpoint_and_the_selection(tmp_path):
    """Two seeds of the fast ensemble, three checkpoints each, gates on: with one gate worker (which also
    computes the chirp record) the checkpoint records (keys in the same order, chirp record and gate quantities
    bit for bit, gates missed), the curves logged (key, step, value) and the selection equal those of the
    in-process gates."""
    cfg = _stage_config(tmp_path, ["train.backend=fast", "train.checkpoints=3", "train.selection.on_no_pass=warn"])
    models = [toy_ase_model(airspeed=u) for u in (30.0, 40.0, 50.0)]
    logged = {w: [[], []] for w in (0, 1)}

    def logger(w, k):
        return lambda values, step: logged[w][k].extend((key, step, np.float64(v).tobytes())
                                                         for key, v in values.items())

    runs = {w: train_policies(training_settings(cfg), models[:1], "flap4", [0, 1], check_models=models,
                              log_metrics=[logger(w, 0), logger(w, 1)], stream=open("/dev/null", "w"),
                              report_no_pass=False, gate_workers=w) for w in (0, 1)}
    for plain, queued in zip(runs[0], runs[1]):
        assert len(plain.checkpoints) == len(queued.checkpoints) == 3
        for a, b in zip(plain.checkpoints, queued.checkpoints):
            assert list(a) == list(b)
            assert tuple(a)[:len(CHIRP_RECORD) + 1] == CHIRP_RECORD + ("actor_state",)
            assert all(np.asarray(a[k]).tobytes() == np.asarray(b[k]).tobytes() for k in CHIRP_RECORD)
            assert _bits(a["gates"]) == _bits(b["gates"]) and a["gates_missed"] == b["gates_missed"]
    for k in (0, 1):
        assert sorted(logged[0][k]) == sorted(logged[1][k])
        assert {"checkpoint_spectral_radius", "checkpoint_gates_missed"} <= {key for key, _, _ in logged[1][k]}
        assert list(plain.selection) == list(queued.selection)
        assert [repr(v) for v in plain.selection.values()] == [repr(v) for v in queued.selection.values()]


class _Queue:
    """A stand-in for a GateQueue's worker state."""

    def __init__(self, workers: int, busy: bool):
        self.workers, self._busy = workers, busy

    def busy(self) -> bool:
        return self._busy


def test_the_learner_takes_the_cores_the_gate_workers_leave(monkeypatch):
    """On 2 cores with one gate worker the fast learner updates in one thread (a second one only waits beside
    the worker) while the worker has work and in the caller's threads while it waits, with none in two but never
    more than the caller allows (a sweep job's one); the threads are given back after the training."""
    import numba

    from pipeline.control import training

    before = numba.get_num_threads()
    monkeypatch.setattr(training.os, "cpu_count", lambda: 2)
    with training._learner_threads(1) as threads:
        assert numba.get_num_threads() == 1 == threads.beside and threads.alone == before
        assert threads.for_queue(_Queue(1, busy=True))() == 1
        assert threads.for_queue(_Queue(1, busy=False))() == before
        assert threads.for_queue(_Queue(0, busy=False))() == threads.for_queue(None)() == 1
    with training._learner_threads(0):
        assert numba.get_num_threads() == min(2, before)
    with training._learner_threads(3):
        assert numba.get_num_threads() == 1
    assert numba.get_num_threads() == before
    numba.set_num_threads(1)          # as a sweep job does
    try:
        with training._learner_threads(0):
            assert numba.get_num_threads() == 1
        with training._learner_threads(1) as threads:
            assert threads.for_queue(_Queue(1, busy=False))() == 1
    finally:
        numba.set_num_threads(before)
