# Model-based baseline controllers on the SAC policies' plant and interface (issue 8). The observations,
# authority and reward weights are the training task's (cfg.train), so the baselines optimise the same
# objective the SAC agent is rewarded for.
# Design model: the training model at flow.airspeed_ms.
check_airspeeds_ms: ${flow.airspeeds_ms}       # closed-loop stability and robustness checks
sensors: ${train.observation.sensors}
actuator_sets: {flap4: [flap4], flaps34: [flap3, flap4]}
command_limit_deg: ${train.max_deflection_deg}
first_mode_band_hz: [4.0, 15.0]                # where the first bending peak of gust -> WRBM is searched
analysis_band_hz: ["${gust.chirp.f0_hz}", "${gust.chirp.f1_hz}"]
margin_grid: {f_min_hz: 0.01, f_max_hz: 499.0, points: 4000}   # log grid for margins (up to Nyquist)

objective:                                     # the reward (paper Eqs. 20-22) as an H2 norm
  w_acc: ${train.reward.w_acceleration}
  w_int_acc: ${train.reward.w_integrated_acceleration}
  w_flap_total: ${train.reward.w_flap_total}   # divided by the number of active flaps
  integrator_leak_hz: 0.05                     # slow leak standing in for the per-episode reset of the integral

static_gain:
  # Variants differ in the models optimised together (stabilised simultaneously): airspeeds, and multipliers
  # on the flap-command channel
  # (0.5 and 2 demand stability for a +/-6 dB gain error at the plant input).
  variants:
    nominal: {design_airspeeds_ms: "${flow.airspeeds_ms}", input_gain_factors: [1.0]}
    robust: {design_airspeeds_ms: "${flow.airspeeds_ms}", input_gain_factors: [0.5, 1.0, 2.0]}
  max_iter: 400
  design_order: 48       # balanced-residualised states the gains are optimised on (checked on the full model)

damper:
  actuator_set: flap4
  sensor_weights: {acc_5a: 0.5, acc_5b: 0.5}   # blend of the tip accelerometers (bending, torsion cancels)
  bandpass_damping: 0.7
  integrator_leak_hz: 0.5
  centre_factors: [0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.4]   # band-pass centre / first bending frequency
  gain_grid: {min: 1.0e-5, max: 10.0, points: 61}       # |k| [rad/(m/s)], log-spaced, both signs tried
  min_gain_margin_db: 6.0
  min_phase_margin_deg: 45.0

lqg:
  reduced_order: 24                            # balanced residualisation of [gust, commands] -> observations
  command_weight_per_deg2: 1.0                 # R on the command [1/deg^2]; 1e-3 gave 92 % at 8.6 Hz but 3 dB GM and instability at 50 m/s, 1.0 keeps GM >= 7.7 dB at 30-50 m/s
  input_noise_deg: 0.5                         # fictitious plant-input noise for the Kalman filter (robustness)
  acc_noise_ms2: ${actuators.sensor_noise_ms2}
  flap_noise_deg: 0.05                         # Hall-sensor noise

verification:                                  # nonlinear verification scenarios (pipeline.verification.scenarios)
  # harmonic gusts, one and two generators (3 points so that the 8.6 Hz value is interpolated as in `verify`);
  # plus the chirp at every airspeed and the rate-limit injection of cfg.verify
  harmonic_frequencies_hz: [8.4, 8.6, 8.8]
