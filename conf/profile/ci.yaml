# @package _global_
# Tiny profile for CI: every stage runs, on a coarse wing model, short chirps and a few hundred gradient updates.
# The numbers it produces mean nothing physically; it only proves that the whole pipeline runs end to end.
# Use it in a scratch copy of the checkout (it must not replace the committed params.yaml):
#     python -m pipeline.config compose +profile=ci && dvc repro          (what .ci/run does)
# or as an experiment: dvc exp run -S +profile=ci
wing:
  structure: {n_elements: 12, n_modes: 8}
  aero:
    spanwise_panels: 14
    chordwise_panels: 4
    reduced_frequencies: [0.0, 0.05, 0.1, 0.2, 0.4, 0.65, 1.0, 1.5, 2.0]
model:
  rfa: {n_lags: 4, gust_n_lags: 4, max_rel_error: 0.08}   # the coarse wing with 4 lags fits with 7.2 % (default: < 2 %)
  stability: {airspeed_step_ms: 5.0}
  frequency_response: {n_points: 200}
gust:
  chirp: {sweep_s: 10.0, duration_s: 11.0}
train:
  sac:
    episodes: 12
    learning_starts: 1000
    buffer_size: 200000
  schedule: {n_envs: 12, train_freq_steps: 8}
  checkpoints: 2
  seeds: {count: 1, count_by_set: {flap4: 2}}   # the seed statistics and the export rule still run (flap4)
  by_set:                                       # flap4's own recipe keeps register and notch, not its budget
    flap4: {sac: {episodes: 12}, checkpoints: 2}
verify:
  chirp: {segment_s: 4.096}
  harmonic: {frequencies_hz: [7.0, 8.6, 10.0, 13.0], duration_s: 6.0, transient_s: 3.0}
  sequential: {segment_s: 3.0, settle_s: 1.0}
  rate_limit: {duration_s: 14.0, controller_on_s: 2.0, controller_off_s: 12.0, injection_s: 7.0, settle_s: 1.0}
  stability: {n_frequencies: 2000}
windtunnel:
  sweep:
    frequencies_hz: [7.0, 8.6, 10.0]
    record_s: 4.0
controllers:
  tunnel: {frequencies_hz: [7.0, 8.6, 10.0]}
baselines:
  static_gain: {max_iter: 40}
  damper: {gain_grid: {min: 1.0e-5, max: 10.0, points: 15}}
  margin_grid: {f_min_hz: 0.01, f_max_hz: 499.0, points: 1000}
