# Parameters of the `windtunnel` stage: the virtual wind tunnel that records a synthetic test campaign
# (paper Sec. 4.3-4.4). Replaced by a real campaign file in the same format (docs/windtunnel.md).
# The tunnel runs at flow.airspeed_ms (the design airspeed of the policies; one airspeed source for all stages).
seed: 6
policy_file: actor_numpy.npz      # exported NumPy actor inside <paths.policies>/<set>/
# Test matrix
sweep:                            # Figs. 12 and 13
  controller: flap4
  generators: [1, 2]
  frequencies_hz: [5.0, 6.0, 7.0, 7.5, 8.0, 8.4, 8.6, 8.8, 9.2, 10.0, 11.0, 12.0, 14.0]
  repeats: 2
  resonance_band_hz: [8.4, 8.8]   # three repeats inside this band
  resonance_repeats: 3
  record_s: 6.0
sequential:                       # Fig. 14: policies switched on one after the other in one run
  generators: 2
  frequency_hz: null             # null: the reference frequency (gust.reference_frequency_hz)
  record_s: 30.0
  phases: [[0.0, none], [5.0, flap4], [10.0, flaps34], [15.0, flaps234], [20.0, flaps1234], [25.0, none]]
rate_limit:                       # Fig. 15: Flap-4 rate limit cut at the command interface mid-run
  generators: 1
  frequency_hz: null             # null: the reference frequency (gust.reference_frequency_hz)
  record_s: 40.0
  phases: [[0.0, none], [6.0, flap4], [34.0, none]]
  injection_s: 21.0
  flap: flap4
  rate_limit_degs: 400.0
# Model-form differences of the tunnel from the training model (recorded in the campaign file)
truth:
  structure:
    stiffness_scale: 1.03         # modal stiffness x1.03: frequencies about +1.5 %
    damping_ratio_add: 0.004      # added modal damping ratio
  gust_field:
    tip_ratio: 0.85               # spanwise gust-angle profile s(eta) = 1 - (1 - tip_ratio) eta^profile_exponent
    profile_exponent: 2.0
    frequency_exponent: 0.3       # generator amplitude a(f) = a_ref (f_ref / f)^frequency_exponent
    run_scatter: 0.02             # 1-sigma relative amplitude scatter from run to run
    onset_s: 0.5                  # cosine start-up ramp of the generators
# Data acquisition (1 sigma noise, SI units)
daq:
  sample_rate_hz: 500.0           # must divide the 1 kHz plant rate
  noise:
    force: 0.5                    # N
    moment: 0.4                   # N m
    acceleration: 0.3             # m/s^2 (on top of the controller-side sensor model)
    flap: 0.0009                  # rad (~0.05 deg)
    gust: 0.0003                  # rad
