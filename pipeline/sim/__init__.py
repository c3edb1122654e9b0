"""The one closed-loop simulation core: everything that closes a loop around the wing is defined here once.

Training, verification, the virtual wind tunnel and the comparison all import from this package; nothing in it
imports from them (layers: ``io -> model -> sim -> actuators, control, verification, windtunnel -> comparison ->
report``).

Modules
-------
- :mod:`~pipeline.sim.realisation` -- diagonal (modal) realisation of a discrete plant and its gust response.
- :mod:`~pipeline.sim.plant` -- the training plant: flap-command path stepped in modal form.
- :mod:`~pipeline.sim.actuators` -- the flap actuator chain (dead time, scaling, lag, rate and position limit,
  backlash): parameters and the stepped :class:`~pipeline.sim.actuators.ActuatorBank`;
  :mod:`~pipeline.sim.actuator_records` -- the same chain over whole records (compiled);
  :mod:`~pipeline.sim.identified_file` -- the identified-actuator file.
- :mod:`~pipeline.sim.sensors` -- the accelerometer chain after the model's filter: delay, noise, quantisation.
- :mod:`~pipeline.sim.controller` -- the controller protocol and the controller-file writer;
  :mod:`~pipeline.sim.controllers` -- the run-time controllers (SAC actor, static gain, state space) and
  ``load_controller``, which reads a file of any kind.
- :mod:`~pipeline.sim.engine` -- the closed-loop engine (NumPy reference); :mod:`~pipeline.sim.compiled` -- the
  same loop compiled with numba; :mod:`~pipeline.sim.schedule` -- the controller schedule both read.
- :mod:`~pipeline.sim.implementation` -- the implementation-aware plant (model + actuator and sensor chains).
- :mod:`~pipeline.sim.gusts` -- gust inputs (chirp, harmonic, 1-cos).
- :mod:`~pipeline.sim.response`, :mod:`~pipeline.sim.peak_to_peak` -- response metrics (steady per-cycle
  peak-to-peak, reductions, attenuation spectra); :mod:`~pipeline.sim.stability` -- linearised loop, broken-loop
  frequency response and margins.
"""
