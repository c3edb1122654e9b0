wing:
  name: demonstrator
  reference_chord_m: 0.35
  balance_point_m:
  - 0.0
  - 0.0
  - 0.0
  stations:
    y_m:
    - 0.0
    - 0.875
    - 1.75
    leading_edge_x_m:
    - 0.0
    - 0.2183
    - 0.4366
    chord_m:
    - 0.45
    - 0.335
    - 0.22
    dihedral_deg:
    - 0.0
    - 0.0
    - 0.0
    elastic_axis:
    - 0.4
    - 0.4
    - 0.4
    centre_of_gravity:
    - 0.43
    - 0.43
    - 0.43
    EI_out_of_plane_Nm2:
    - 8600.0
    - 2420.0
    - 403.0
    EI_in_plane_Nm2:
    - 200000.0
    - 60000.0
    - 10000.0
    GJ_Nm2:
    - 4400.0
    - 1800.0
    - 600.0
    EA_N:
    - 20000000.0
    - 12000000.0
    - 5000000.0
    mass_per_length_kgm:
    - 3.6
    - 2.5
    - 1.5
    inertia_about_ea_kgm:
    - 0.0075
    - 0.0036
    - 0.0012
  non_structural_masses:
  - y_m: 0.825
    chord_position: 0.7
    mass_kg: 0.12
    inertia_kgm2: 0.0
  - y_m: 1.075
    chord_position: 0.7
    mass_kg: 0.12
    inertia_kgm2: 0.0
  - y_m: 1.325
    chord_position: 0.7
    mass_kg: 0.12
    inertia_kgm2: 0.0
  - y_m: 1.575
    chord_position: 0.7
    mass_kg: 0.12
    inertia_kgm2: 0.0
  structure:
    n_elements: 24
    n_modes: 15
    modal_damping: 0.02
  stability_sweep:
    airspeed_min_ms: 10.0
    airspeed_max_ms: 80.0
    airspeed_step_ms: 1.0
  aero:
    spanwise_panels: 28
    chordwise_panels: 8
    reduced_frequencies:
    - 0.0
    - 0.02
    - 0.05
    - 0.1
    - 0.15
    - 0.2
    - 0.3
    - 0.4
    - 0.5
    - 0.65
    - 0.8
    - 1.0
    - 1.25
    - 1.5
    - 2.0
  flaps:
  - name: flap1
    y_start_m: 0.7
    y_end_m: 0.95
    chord_fraction: 0.25
  - name: flap2
    y_start_m: 0.95
    y_end_m: 1.2
    chord_fraction: 0.25
  - name: flap3
    y_start_m: 1.2
    y_end_m: 1.45
    chord_fraction: 0.25
  - name: flap4
    y_start_m: 1.45
    y_end_m: 1.7
    chord_fraction: 0.25
  sensors:
  - name: 1a
    y_m: 0.35
    chord_position: 0.15
  - name: 1b
    y_m: 0.35
    chord_position: 0.7
  - name: 2a
    y_m: 0.7
    chord_position: 0.15
  - name: 2b
    y_m: 0.7
    chord_position: 0.7
  - name: 3a
    y_m: 1.0
    chord_position: 0.15
  - name: 3b
    y_m: 1.0
    chord_position: 0.7
  - name: 4a
    y_m: 1.33
    chord_position: 0.15
  - name: 4b
    y_m: 1.33
    chord_position: 0.7
  - name: 5a
    y_m: 1.58
    chord_position: 0.15
  - name: 5b
    y_m: 1.58
    chord_position: 0.7
flow:
  airspeed_ms: 30.0
  airspeeds_ms:
  - 30.0
  - 40.0
  - 50.0
  envelope_airspeeds_ms:
  - 30.0
  - 35.0
  - 40.0
  - 45.0
  - 50.0
  air_density_kgm3: 1.2
  speed_of_sound_ms: 340.0
  mach: 0.088
gust:
  reference_frequency_hz: null
  reference_frequency_resolution_hz: 0.1
  one_generator_amplitude_deg: 1.138
  two_generator_amplitude_deg: 1.454
  chirp:
    f0_hz: 0.1
    f1_hz: 25.0
    sweep_s: 50.0
    duration_s: 55.0
    amplitude_deg: 1.138
  one_minus_cos:
    amplitude_deg: 1.0
    gradients_m:
    - 0.5
    - 1.0
    - 1.5
    - 2.0
    - 2.5
model:
  source: demonstrator
  demonstrator_runs:
  - matrices
  runs_by_source:
    demonstrator:
    - matrices
    file: []
  rfa:
    n_lags: 8
    lag_poles: null
    gust_groups: 4
    gust_n_lags: 8
    gust_delay_tolerance: 0.03
    max_rel_error: 0.02
  dt_s: 0.001
  actuator_time_constant_s: 0.011
  sensor_filter:
    order: 2
    cutoff_hz: 100.0
  stability:
    airspeed_min_ms: 10.0
    airspeed_max_ms: 80.0
    airspeed_step_ms: 1.0
    damping_tolerance: 0.0001
  frequency_response:
    f_min_hz: 0.5
    f_max_hz: 40.0
    n_points: 800
  sanity:
    mode_hz:
    - 0.01
    - 10000.0
    wrbm_p2p_nm:
    - 0.001
    - 100000000.0
    flap_authority_nm_per_rad:
    - 1.0e-06
    - 1000000000.0
    allow_unstable_design: false
actuators:
  flaps:
  - flap1
  - flap2
  - flap3
  - flap4
  time_constant_s: 0.011
  dead_time_s: 0.006
  position_limit_deg: 16.0
  rate_limit_degs: 700.0
  backlash_deg: 1.0
  sensor_delay_s: 0.003
  sensor_noise_ms2: 1.0
  controller_dt_s: 0.001
rig:
  sample_rate_hz: 10000.0
  seed: 3
  truth_spread:
    time_constant_rel: 0.08
    dead_time_s: 0.0005
    position_limit_deg: 0.5
    rate_limit_rel: 0.05
    backlash_deg: 0.2
    scaling_rel: 0.02
    offset_deg: 0.0
    hall_gain_rel: 0.01
  sensors:
    noise_factor: 1.0
    laser_noise_deg: 0.02
    hall_noise_deg: 0.03
    hall_resolution_deg: 0.044
  frf:
    frequencies_hz:
    - 0.5
    - 1.0
    - 2.0
    - 3.0
    - 5.0
    - 7.0
    - 10.0
    - 14.0
    - 20.0
    - 28.0
    - 40.0
    amplitude_deg: 5.0
    fade_in_min_s: 0.03
    settle_min_s: 0.1
    analysis_min_s: 0.2
    analysis_min_periods: 1
  static:
    range_deg: 20.0
    increment_deg: 2.0
    hold_s: 0.12
  step:
    amplitudes_deg:
    - 1.0
    - 3.0
    - 6.0
    - 10.0
    - 14.0
    preload_deg: 2.0
    ramp_rate_degs: 50.0
    hold_before_s: 0.08
    hold_after_s: 0.2
  cyclic:
    amplitude_deg: 3.0
    frequency_hz: 1.0
    periods: 3
    settle_periods: 1
identify:
  deflection_sensor: laser
  iterations: 2
  static:
    jump_threshold_deg: 0.05
    settled_fraction: 0.4
    saturation_tolerance_deg: 0.1
  step:
    jump_threshold_deg: 0.5
    pre_window_s: 0.02
    settled_fraction: 0.25
    settle_tolerance_deg: 0.05
    ramp_window:
    - 0.1
    - 0.4
    rate_steps_min_amplitude_deg: 9.0
  cyclic:
    central_fraction: 0.5
  acceptance:
    time_constant_s: 0.05
    dead_time_s: 0.001
    position_limit_deg: 0.5
    rate_limit_degs: 0.05
    backlash_deg: 0.2
    scaling: 0.01
    offset_deg: 0.05
  bounds:
    time_constant_s:
    - 0.002
    - 0.1
    dead_time_s:
    - 0.0
    - 0.03
    position_limit_deg:
    - 2.0
    - 45.0
    rate_limit_degs:
    - 50.0
    - 5000.0
    backlash_deg:
    - 0.0
    - 3.0
    scaling:
    - 0.7
    - 1.3
    offset_deg:
    - -2.0
    - 2.0
train:
  actuator_set: flap4
  actuator_sets:
    flap4:
    - flap4
    flaps34:
    - flap3
    - flap4
    flaps234:
    - flap2
    - flap3
    - flap4
    flaps1234:
    - flap1
    - flap2
    - flap3
    - flap4
  observation:
    sensors:
    - acc_4a
    - acc_4b
    - acc_5a
    - acc_5b
    acceleration_scale_ms2: 10.0
    flap_scale_deg: 10.0
    measured_flaps: true
    command_history: 0
  max_deflection_deg: 10.0
  reward:
    w_acceleration: 0.1
    w_integrated_acceleration: 0.1
    w_flap_total: 0.1
    w_flap_rate_total: 0.0
  episode_s: 55.0
  chirp_amplitude_deg: 0.2
  backend: fast
  sac:
    learning_rate: 0.001
    ent_coef_learning_rate: 0.001
    gamma: 0.9999
    tau: 0.001
    batch_size: 128
    buffer_size: 1000000
    learning_starts: 1000
    episodes: 12
    ent_coef: auto
    n_step_returns: 1
    actor_trunk:
    - 64
    - 32
    actor_mean_hidden:
    - 16
    initial_std: null
    initial_mean_scale: null
    odd_actor: true
    critic:
    - 64
    - 32
    n_critics: 2
    smoothness:
      temporal_weight: 2.0
      spatial_weight: 2.0
      spatial_std: 0.1
      spatial_std_flap: null
      spatial_std_register: null
      squared: true
  schedule:
    n_envs: 20
    train_freq_steps: 5
    gradient_steps: 1
    stagger_starts: true
  plant:
    actuators: identified
    dead_time: true
    lag: true
    rate_limit: false
    position_limit: false
    backlash: false
    offset: true
    sensor_delay: true
    sensor_noise: false
    dead_time_at_sensors: true
    dead_time_at_flap_measurement: false
    scatter:
      time_constant: 0.0
      rate_limit: 0.0
      backlash: 0.0
      offset: 0.0
      noise_scale:
      - 1.0
      - 1.0
      loop_gain_db:
      - 0.0
      - 0.0
      dead_time_steps:
      - 0
      - 0
      sensor_delay_steps:
      - 0
      - 0
  robust:
    randomise_airspeed: true
    airspeeds_ms:
    - 30.0
    - 40.0
    - 50.0
  gust_mix:
    chirp_amplitude_scale:
    - 1.0
    - 1.0
    calm_probability: 0.0
    one_minus_cos:
      probability: 0.0
      gradient_m:
      - 0.5
      - 2.5
      amplitude_deg:
      - 0.1
      - 0.2
      interval_s: 2.5
    harmonic:
      probability: 0.0
      frequency_hz:
      - 4.0
      - 20.0
      amplitude_deg:
      - 0.1
      - 0.2
      segment_s: 5.0
    initial_state:
      probability: 0.0
      gust_std_deg: 0.2
      preroll_s: 1.0
  command_filter:
    kind: none
    frequency_hz: 40.0
    quality: 0.7
    order: 2
  by_set:
    flap4:
      observation:
        command_history: 8
      plant:
        dead_time_at_sensors: false
        scatter:
          loop_gain_db:
          - 0.0
          - 8.0
      command_filter:
        kind: notch
        frequency_hz: 40.0
        quality: 0.7
      sac:
        episodes: 40
      checkpoints: 12
      selection:
        among_passing: best
  progress_every_s: 20.0
  moving_average_episodes: 20
  mlflow_artifacts: mlartifacts
  checkpoints: 10
  policy_selection: gates
  seeds:
    count: 3
    count_by_set:
      flap4: 5
    export: median
    rank_metric: null
    confidence: 0.95
    resamples: 2000
  selection:
    on_no_pass: warn
    gates:
      airspeeds_ms: null
      gain_margin_db_min: 6.0
      phase_margin_deg_min: 45.0
      amplification_db_max: 7.0
      calm_air_flap_std_deg_max: 0.5
      one_minus_cos_attenuation_db_max: 0.0
      reduction_pct_1gen_min: 50.0
      rate_limit_increase_pct_min: null
      switch_overshoot_pct_max: 10.0
      attenuation_db_min: null
      limit_cycle_flap_std_deg_max: 0.3
      limit_cycle_hf_flap_rms_deg_max: 0.1
    among_passing: latest
verify:
  nominal_set: flap4
  actuator_sets:
  - flap4
  - flaps34
  - flaps234
  - flaps1234
  policy_file: actor_numpy.npz
  actuator_source: identified
  identified_file: identified.json
  sensor_noise: true
  chirp:
    band_hz:
    - 1.0
    - 24.0
    segment_s: 16.384
    min_coherence: 0.5
    high_frequency_factor: 2.0
  one_minus_cos:
    start_s: 0.2
    duration_s: 3.0
  harmonic:
    frequencies_hz:
    - 5.0
    - 6.0
    - 7.0
    - 7.5
    - 8.0
    - 8.2
    - 8.4
    - 8.6
    - 8.8
    - 9.0
    - 9.2
    - 9.5
    - 10.0
    - 11.0
    - 12.0
    - 13.0
    - 14.0
    duration_s: 12.0
    transient_s: 6.0
  sequential:
    frequency_hz: null
    generators: 2
    order:
    - flap4
    - flaps34
    - flaps234
    - flaps1234
    segment_s: 6.0
    settle_s: 2.0
  rate_limit:
    frequency_hz: null
    generators: 1
    flap: flap4
    duration_s: 40.0
    controller_on_s: 5.0
    controller_off_s: 35.0
    injection_s: 21.0
    rate_limit_degs: 400.0
    settle_s: 2.0
  stability:
    fd_step_acc_ms2: 0.001
    fd_step_flap_rad: 1.0e-05
    damping_band_hz:
    - 1.0
    - 60.0
    frequency_min_hz: 0.05
    n_frequencies: 20000
    calm_air_s: 6.0
  limit_cycles:
    calm_air_s: 20.0
    settle_s: 2.0
    tail_settle_s: 1.0
    high_pass_factor: 2.0
windtunnel:
  seed: 6
  policy_file: actor_numpy.npz
  sweep:
    controller: flap4
    generators:
    - 1
    - 2
    frequencies_hz:
    - 5.0
    - 6.0
    - 7.0
    - 7.5
    - 8.0
    - 8.4
    - 8.6
    - 8.8
    - 9.2
    - 10.0
    - 11.0
    - 12.0
    - 14.0
    repeats: 2
    resonance_band_hz:
    - 8.4
    - 8.8
    resonance_repeats: 3
    record_s: 6.0
  sequential:
    generators: 2
    frequency_hz: null
    record_s: 30.0
    phases:
    - - 0.0
      - none
    - - 5.0
      - flap4
    - - 10.0
      - flaps34
    - - 15.0
      - flaps234
    - - 20.0
      - flaps1234
    - - 25.0
      - none
  rate_limit:
    generators: 1
    frequency_hz: null
    record_s: 40.0
    phases:
    - - 0.0
      - none
    - - 6.0
      - flap4
    - - 34.0
      - none
    injection_s: 21.0
    flap: flap4
    rate_limit_degs: 400.0
  truth:
    structure:
      stiffness_scale: 1.03
      damping_ratio_add: 0.004
    gust_field:
      tip_ratio: 0.85
      profile_exponent: 2.0
      frequency_exponent: 0.3
      run_scatter: 0.02
      onset_s: 0.5
  daq:
    sample_rate_hz: 500.0
    noise:
      force: 0.5
      moment: 0.4
      acceleration: 0.3
      flap: 0.0009
      gust: 0.0003
compare:
  campaign: data/raw/windtunnel/campaign.nc
  policy_file: actor_numpy.npz
  identified_actuators: data/actuators/identified.json
  transient_s: 2.0
  resonance_band_hz:
  - 8.4
  - 8.8
  gust_onset_s: 0.5
  seed: 12
  paper:
    one_generator:
      frequency_hz: 8.6
      open_nm: 167.5
      closed_nm: 60.0
      reduction_pct: 65.0
    two_generators:
      frequency_hz: 8.6
      open_nm: 214.0
      closed_nm: 105.0
      reduction_pct: 51.0
baselines:
  check_airspeeds_ms:
  - 30.0
  - 40.0
  - 50.0
  sensors:
  - acc_4a
  - acc_4b
  - acc_5a
  - acc_5b
  actuator_sets:
    flap4:
    - flap4
    flaps34:
    - flap3
    - flap4
  command_limit_deg: 10.0
  first_mode_band_hz:
  - 4.0
  - 15.0
  analysis_band_hz:
  - 0.1
  - 25.0
  margin_grid:
    f_min_hz: 0.01
    f_max_hz: 499.0
    points: 4000
  objective:
    w_acc: 0.1
    w_int_acc: 0.1
    w_flap_total: 0.1
    integrator_leak_hz: 0.05
  static_gain:
    variants:
      nominal:
        design_airspeeds_ms:
        - 30.0
        - 40.0
        - 50.0
        input_gain_factors:
        - 1.0
      robust:
        design_airspeeds_ms:
        - 30.0
        - 40.0
        - 50.0
        input_gain_factors:
        - 0.5
        - 1.0
        - 2.0
    max_iter: 400
    design_order: 48
  damper:
    actuator_set: flap4
    sensor_weights:
      acc_5a: 0.5
      acc_5b: 0.5
    bandpass_damping: 0.7
    integrator_leak_hz: 0.5
    centre_factors:
    - 0.7
    - 0.8
    - 0.9
    - 1.0
    - 1.1
    - 1.25
    - 1.4
    gain_grid:
      min: 1.0e-05
      max: 10.0
      points: 61
    min_gain_margin_db: 6.0
    min_phase_margin_deg: 45.0
  lqg:
    reduced_order: 24
    command_weight_per_deg2: 1.0
    input_noise_deg: 0.5
    acc_noise_ms2: 1.0
    flap_noise_deg: 0.05
  verification:
    harmonic_frequencies_hz:
    - 8.4
    - 8.6
    - 8.8
controllers:
  sac_sets:
  - flap4
  - flaps34
  - flaps234
  - flaps1234
  policy_file: actor_numpy.npz
  baselines_metrics: baselines.json
  data_dir: data/controllers
  harmonic_frequencies_hz:
  - 8.4
  - 8.6
  - 8.8
  one_minus_cos_plot_gradient_m: 1.5
  tunnel:
    generators:
    - 1
    - 2
    frequencies_hz:
    - 5.0
    - 6.0
    - 7.0
    - 8.0
    - 8.6
    - 9.2
    - 10.0
    - 12.0
    - 14.0
    repeats: 1
    resonance_band_hz:
    - 8.4
    - 8.8
    resonance_repeats: 2
    record_s: 6.0
    transient_s: 2.0
    seed: 6
  mlflow_experiment: gla-demonstrator-controllers
report:
  title: Learning-based gust load alleviation — pipeline report
  output: data/report/report.html
  plot_data_dir: data/report/plot_data
  sections:
  - key: model
    title: Aeroservoelastic model
    paper: Sec. 2, Fig. 1
    plots: model
    metrics:
    - model.json
    required: true
  - key: identify
    title: Actuator identification
    paper: Sec. 2.4, Fig. 2
    plots: identify
    metrics:
    - actuators.json
    required: true
  - key: train
    title: SAC training
    paper: Sec. 3, Figs. 5-6
    plots: train
    metrics:
    - train_*.json
    - timings/policy_latency.json
    required: true
  - key: verify
    title: Nonlinear verification
    paper: Sec. 4, Figs. 8-11, 15
    plots: verify
    metrics:
    - verify.json
    required: true
  - key: compare
    title: Wind-tunnel comparison
    paper: Sec. 4.3, Figs. 12-14
    plots: compare
    metrics:
    - compare.json
    required: true
  - key: baselines
    title: Classical baseline controllers
    paper: Sec. 1 (mu-synthesis reference)
    plots: baselines
    metrics:
    - baselines.json
    required: false
  - key: controllers
    title: 'Every controller side by side: SAC policies and baselines'
    paper: Secs. 4.2-4.4 scenarios; Sec. 1 (mu-synthesis reference)
    plots: controllers
    metrics:
    - controllers.json
    required: false
  controller_table:
    section: controllers
    metrics_file: controllers.json
    columns:
    - label: kind
      unit: ''
      keys:
      - kind
      referenced_by: null
    - label: family
      unit: ''
      keys:
      - family
      referenced_by: null
    - label: flaps
      unit: ''
      keys:
      - actuator_set
      referenced_by: null
    - label: WRBM reduction {ref_hz} Hz, linear plant
      unit: '%'
      keys:
      - wrbm_reduction_pct_{ref}_1gen_linear_plant
      referenced_by: null
    - label: WRBM reduction {ref_hz} Hz, nonlinear plant, 1 / 2 generators
      unit: '%'
      keys:
      - wrbm_reduction_pct_{ref}_1gen
      - wrbm_reduction_pct_{ref}_2gen
      referenced_by: null
    - label: WRBM reduction {ref_hz} Hz, virtual tunnel, 1 / 2 generators
      unit: '%'
      keys:
      - tunnel_wrbm_reduction_pct_{ref}_1gen
      - tunnel_wrbm_reduction_pct_{ref}_2gen
      referenced_by: null
    - label: max chirp attenuation {airspeeds_ms} m/s
      unit: dB
      keys:
      - chirp_max_attenuation_db_{U}
      referenced_by: null
    - label: max chirp amplification {airspeeds_ms} m/s
      unit: dB
      keys:
      - chirp_max_amplification_db_{U}
      referenced_by: null
    - label: 1-cos peak WRBM reduction, worst gradient
      unit: '%'
      keys:
      - one_minus_cos_peak_wrbm_reduction_pct_min
      referenced_by: null
    - label: RMS flap deflection / rate, chirp {U_design_ms} m/s
      unit: deg, deg/s
      keys:
      - chirp_rms_flap_deg
      - chirp_rms_flap_rate_degs
      referenced_by: null
    - label: calm-air flap offset, linear / nonlinear
      unit: deg
      keys:
      - calm_air_flap_offset_deg_linear
      - calm_air_flap_offset_deg_nonlinear
      referenced_by: null
    - label: calm-air flap std, nonlinear (limit cycle)
      unit: deg
      keys:
      - calm_air_flap_std_deg_nonlinear
      referenced_by: null
    - label: linearised loop stable {airspeeds_ms} m/s
      unit: ''
      keys:
      - closed_loop_stable_{U}
      referenced_by: null
    - label: gain margin {airspeeds_ms} m/s
      unit: dB
      keys:
      - gain_margin_db_{U}
      referenced_by: null
    - label: phase margin {airspeeds_ms} m/s
      unit: deg
      keys:
      - phase_margin_deg_{U}
      referenced_by: null
    - label: design effort
      unit: s
      keys: []
      referenced_by: design_source
    - label: design effort measures
      unit: ''
      keys:
      - design_effort
      referenced_by: null
  headline:
  - quantity: 'Reference frequency: first bending of the wing (harmonic-gust test
      point)'
    paper: 8.6 Hz
    paper_range: null
    unit: Hz
    scale: 1.0
    sources:
    - label: linear model (assemble)
      metric: model.json:reference_frequency_hz
  - quantity: WRBM reduction, harmonic gust {ref_hz} Hz, one generator (Flap 4)
    paper: 65 %
    paper_range: null
    unit: '%'
    scale: 1.0
    sources:
    - label: virtual wind tunnel
      metric: compare.json:exp_wrbm_reduction_pct_{ref}_1gen
    - label: nonlinear simulation
      metric: verify.json:wrbm_reduction_pct_{ref}_1gen
    - label: linear training model
      metric: train_flap4.json:wrbm_reduction_pct_{ref}
  - quantity: WRBM reduction, harmonic gust {ref_hz} Hz, two generators (Flap 4)
    paper: 51 %
    paper_range: null
    unit: '%'
    scale: 1.0
    sources:
    - label: virtual wind tunnel
      metric: compare.json:exp_wrbm_reduction_pct_{ref}_2gen
    - label: nonlinear simulation
      metric: verify.json:wrbm_reduction_pct_{ref}_2gen
  - quantity: Open-loop peak-to-peak WRBM, {ref_hz} Hz, one generator
    paper: 165–170 N m
    paper_range:
    - 165.0
    - 170.0
    unit: N m
    scale: 1.0
    sources:
    - label: linear model (assemble)
      metric: model.json:wrbm_p2p_open_nm_{ref}_1gen
    - label: virtual wind tunnel
      metric: compare.json:exp_wrbm_p2p_open_nm_{ref}_1gen
    - label: nonlinear simulation
      metric: verify.json:wrbm_p2p_open_nm_{ref}_1gen
  - quantity: Closed-loop peak-to-peak WRBM, {ref_hz} Hz, one generator
    paper: about 60 N m
    paper_range: null
    unit: N m
    scale: 1.0
    sources:
    - label: virtual wind tunnel
      metric: compare.json:exp_wrbm_p2p_closed_nm_{ref}_1gen
    - label: nonlinear simulation
      metric: verify.json:wrbm_p2p_closed_nm_{ref}_1gen
  - quantity: Open-loop peak-to-peak WRBM, {ref_hz} Hz, two generators
    paper: 214 N m
    paper_range: null
    unit: N m
    scale: 1.0
    sources:
    - label: linear model (assemble)
      metric: model.json:wrbm_p2p_open_nm_{ref}_2gen
    - label: virtual wind tunnel
      metric: compare.json:exp_wrbm_p2p_open_nm_{ref}_2gen
  - quantity: Closed-loop peak-to-peak WRBM, {ref_hz} Hz, two generators
    paper: 105 N m
    paper_range: null
    unit: N m
    scale: 1.0
    sources:
    - label: virtual wind tunnel
      metric: compare.json:exp_wrbm_p2p_closed_nm_{ref}_2gen
    - label: nonlinear simulation
      metric: verify.json:wrbm_p2p_closed_nm_{ref}_2gen
  - quantity: Largest chirp WRBM attenuation at {U_design_ms} m/s
    paper: 18–19 dB
    paper_range:
    - 18.0
    - 19.0
    unit: dB
    scale: 1.0
    sources:
    - label: nonlinear simulation
      metric: verify.json:chirp_max_attenuation_db_{U_design}
    - label: linear training model
      metric: train_flap4.json:chirp_max_attenuation_db
  - quantity: Largest chirp WRBM amplification at {U_max_ms} m/s
    paper: about 7 dB
    paper_range: null
    unit: dB
    scale: 1.0
    sources:
    - label: nonlinear simulation
      metric: verify.json:chirp_max_amplification_db_{U_max}
  - quantity: Frequency of that amplification at {U_max_ms} m/s
    paper: 12–13 Hz
    paper_range:
    - 12.0
    - 13.0
    unit: Hz
    scale: 1.0
    sources:
    - label: nonlinear simulation
      metric: verify.json:chirp_max_amplification_frequency_hz_{U_max}
  - quantity: 'Classical reference: WRBM reduction with two flaps (paper: mu-synthesis;
      here LQG, linear model)'
    paper: 66 %
    paper_range: null
    unit: '%'
    scale: 1.0
    sources:
    - label: LQG, flaps 3+4
      metric: baselines.json:controllers.lqg_flaps34.linear.0.wrbm_reduction_pct_at_reference
  - quantity: Training time of one policy
    paper: < 3 h
    paper_range: null
    unit: h
    scale: 0.0002777777777777778
    sources:
    - label: flap4
      metric: timings/train_flap4.json:train_wall_s
    - label: flaps34
      metric: timings/train_flaps34.json:train_wall_s
    - label: flaps234
      metric: timings/train_flaps234.json:train_wall_s
    - label: flaps1234
      metric: timings/train_flaps1234.json:train_wall_s
  findings:
    p1_min_reduction_db: 1.0
    p2_paper_reduction_pct:
    - 65.0
    - 51.0
    p2_drop_tolerance_points: 7.0
    p2_min_reduction_pct: 65.0
    p3_rate_reach_fraction: 0.95
    p3_scatter_factor: 2.0
    p4_max_overshoot_pct: 10.0
    p5_paper_attenuation_db:
    - 18.0
    - 19.0
    p5_attenuation_tolerance_db: 1.0
    p5_paper_spillover_db: 7.0
    p5_spillover_tolerance_db: 2.0
    gain_margin_min_db: 6.0
    phase_margin_min_deg: 45.0
    limit_cycle_flap_std_max_deg: 0.3
    limit_cycle_hf_flap_rms_max_deg: 0.1
seed: 0
paths:
  demonstrator_matrices: data/raw/demonstrator/matrices.mat
  raw_matrices: data/raw/demonstrator/matrices.mat
  models: data/models
  rig: data/raw/rig
  actuators: data/actuators
  policies: data/policies
  verify: data/verify
  baselines: data/baselines
  campaign: data/raw/windtunnel
  compare: data/compare
  report: data/report
  metrics: metrics
  plots: plots
mlflow:
  tracking_uri: sqlite:///mlflow.db
  experiment: gla-demonstrator
  server_timeout_s: 30.0
  on_unreachable: fail
