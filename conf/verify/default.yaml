# Parameters of the `verify` stage (issue 5; paper Secs. 2.5, 4.2, 4.4). Gust amplitudes and the reference
# frequency (always added to harmonic.frequencies_hz) come from cfg.gust,
# actuator/sensor nominal values from cfg.actuators, airspeeds from cfg.flow.airspeeds_ms.
nominal_set: flap4                 # the single-actuator policy analysed in scenarios 1-3 and 5-8
actuator_sets: [flap4, flaps34, flaps234, flaps1234]   # policies compared in scenarios 4 and 6
policy_file: actor_numpy.npz           # exported controller inside ${paths.policies}/<set>/
actuator_source: identified        # identified (data/actuators/identified.json) | table1 (cfg.actuators)
identified_file: identified.json   # inside ${paths.actuators}
sensor_noise: true                 # accelerometer noise on (delay is always on in the nonlinear plant)
chirp:
  band_hz: [1.0, 24.0]             # frequencies reported from the chirp (inside its 0.1-25 Hz sweep)
  segment_s: 16.384                # Welch segment of the H1 estimate (resolution 0.06 Hz)
  min_coherence: 0.5               # extremes only where open and closed loop coherence reach this
  high_frequency_factor: 2.0       # P6: the amplification above this times the reference frequency, per set
one_minus_cos:
  start_s: 0.2                     # gust encounter starts here
  duration_s: 3.0                  # record length per gust
harmonic:
  frequencies_hz: [5.0, 6.0, 7.0, 7.5, 8.0, 8.2, 8.4, 8.6, 8.8, 9.0, 9.2, 9.5, 10.0, 11.0, 12.0, 13.0, 14.0]
  duration_s: 12.0
  transient_s: 6.0                 # discarded start-up before the steady peak-to-peak
sequential:
  frequency_hz: null               # null: the reference frequency (gust.reference_frequency_hz)
  generators: 2
  order: [flap4, flaps34, flaps234, flaps1234]   # off -> these in turn -> off
  segment_s: 6.0
  settle_s: 2.0                    # cut after each switch before the segment's steady peak-to-peak
rate_limit:
  frequency_hz: null               # null: the reference frequency (gust.reference_frequency_hz)
  generators: 1
  flap: flap4
  duration_s: 40.0
  controller_on_s: 5.0
  controller_off_s: 35.0
  injection_s: 21.0                # Fig. 15: rate limit cut at t = 21 s
  rate_limit_degs: 400.0
  settle_s: 2.0
stability:
  fd_step_acc_ms2: 1.0e-3          # finite-difference steps of the policy Jacobian
  fd_step_flap_rad: 1.0e-5
  damping_band_hz: [1.0, 60.0]     # oscillatory poles considered for the minimum damping
  frequency_min_hz: 0.05
  n_frequencies: 20000             # log grid up to Nyquist for the margins
  calm_air_s: 6.0                  # closed loop without gust: where does it settle?
limit_cycles:                      # probes of the deployed loop for self-sustained oscillations (issue 20)
  calm_air_s: 20.0                 # calm air with sensor noise at every flow.envelope_airspeeds_ms
  settle_s: 2.0                    # statistics after this
  tail_settle_s: 1.0               # chirp and 1-cos tails: from this long after the gust has passed
  high_pass_factor: 2.0            # "high-frequency" = above this times the reference frequency
