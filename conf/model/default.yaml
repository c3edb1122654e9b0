# assemble stage: raw matrices -> ASE state-space models (paper Sec. 2)
# Where the raw matrices come from: "demonstrator" (built from conf/wing by the demonstrator stage, written to
# paths.demonstrator_matrices) or "file" (your own, at paths.raw_matrices: docs/formats/raw_matrices.md).
source: demonstrator
# Derived from `source` (do not set): dvc.yaml's demonstrator stage runs once per entry, i.e. not at all for
# source=file, so nothing ever writes to your file.
demonstrator_runs: ${model.runs_by_source.${model.source}}
runs_by_source: {demonstrator: [matrices], file: []}
rfa:
  n_lags: 8                 # Roger lag terms per column (paper: 8 -> 120 modal + 32 flap lag states)
  lag_poles: null           # explicit reduced lag roots beta_l; null = geometric over the k table
  gust_groups: 4            # panel groups along x, each with its own Pade penetration delay (gust states)
  gust_n_lags: 8            # lag terms per gust group (unsteady lift build-up; gust states)
  gust_delay_tolerance: 0.03  # largest error of each Pade delay over the k table (sets its order)
  max_rel_error: 0.02       # largest relative RFA error over the k table; above it assemble stops (demonstrator: 1.8 %)
dt_s: 0.001                 # ZOH discretisation = controller sampling time
actuator_time_constant_s: ${actuators.time_constant_s}   # Eq. 12, until identification provides it
# Analogue anti-aliasing low-pass of every accelerometer channel, in front of the 1 kHz sampler (Butterworth;
# null = none). Removes the aliasing of the 556/605 Hz modes and the acceleration-to-flap loop gain at the
# 270-340 Hz modes that made the multi-flap policies unstable (docs/model.md). Phase lag at 8.6 Hz: ~7 deg.
sensor_filter:
  order: 2
  cutoff_hz: 100.0
# Flutter/divergence sweep (pipeline.model.stability); the airspeeds are the wing's own (conf/wing/*.yaml,
# stability_sweep) -- set them here for a model.source=file wing.
stability:
  airspeed_min_ms: ${wing.stability_sweep.airspeed_min_ms}
  airspeed_max_ms: ${wing.stability_sweep.airspeed_max_ms}
  airspeed_step_ms: ${wing.stability_sweep.airspeed_step_ms}
  damping_tolerance: 1.0e-4   # a root is unstable only when its damping ratio is below -1e-4 (numerical neutral band)
frequency_response:
  f_min_hz: 0.5
  f_max_hz: 40.0
  n_points: 800
# Plausibility of the wing model (pipeline/model/sanity.py): outside these bounds the matrices do not describe a
# wing (a unit or exponent error) and assemble stops naming the file and matrix, before anything is trained on it.
sanity:
  mode_hz: [0.01, 10000.0]        # every wind-off natural frequency (a clamped wing has no 0 Hz mode); demonstrator 8.6-605 Hz
  wrbm_p2p_nm: [1.0e-3, 1.0e8]    # open-loop p2p WRBM, one-generator harmonic gust, design airspeed; demonstrator 167 N m
  flap_authority_nm_per_rad: [1.0e-6, 1.0e9]   # |WRBM / flap command| of every flap at the reference frequency; demonstrator 310-562
  allow_unstable_design: false    # true: accept an unstable plant at flow.airspeed_ms (flutter-suppression studies)
