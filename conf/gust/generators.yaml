# Harmonic gusts from the rotating-slotted-cylinder gust generators, as a uniform gust angle alpha_G at the
# wing (paper Eq. 7). The amplitudes are the demonstrator's calibration of the generator output (docs/model.md, calibration):
# they set the open-loop peak-to-peak WRBM at 8.6 Hz. Two generators do not double the gust angle.
# Reference test frequency of the headline metrics and of the metric keys (e.g. wrbm_reduction_pct_8p6hz_1gen):
# null = the first bending frequency of the design model (flow.airspeed_ms) rounded to the resolution below,
# 8.6 Hz for the demonstrator; metrics/model.json records the value used (reference_frequency_hz).
reference_frequency_hz: null
reference_frequency_resolution_hz: 0.1
one_generator_amplitude_deg: 1.138
two_generator_amplitude_deg: 1.454
# Training chirp (paper Sec. 3.4): linear sweep over the first 50 s of a 55 s episode.
chirp:
  f0_hz: 0.1
  f1_hz: 25.0
  sweep_s: 50.0
  duration_s: 55.0
  amplitude_deg: ${gust.one_generator_amplitude_deg}
# Discrete 1-cos gusts (paper Eq. 10)
one_minus_cos:
  amplitude_deg: 1.0
  gradients_m: [0.5, 1.0, 1.5, 2.0, 2.5]
