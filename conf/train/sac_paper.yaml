# SAC gust-load-alleviation training (paper Sec. 3, Eqs. 16-22, Table 2). One policy per actuator set; the
# DVC `train` stage trains every set in `actuator_sets` (foreach), `actuator_set` is the one a plain run trains.
actuator_set: flap4
actuator_sets:
  flap4: [flap4]
  flaps34: [flap3, flap4]
  flaps234: [flap2, flap3, flap4]
  flaps1234: [flap1, flap2, flap3, flap4]
# The training model is the linear ASE model at flow.airspeed_ms (one airspeed source for all stages).

# Observation (Eqs. 16/18): accelerations [m/s^2] and measured active-flap deflections [rad], each divided by a
# fixed scale so that the network sees O(1) inputs.
observation:
  sensors: [acc_4a, acc_4b, acc_5a, acc_5b]
  acceleration_scale_ms2: 10.0
  flap_scale_deg: 10.0
  measured_flaps: true                    # false: accelerometers only (no flap-position feedback)
  command_history: 0                      # the policy's own last N commands observed (a command register)
# Action (Eqs. 17/19): a in [-1, 1]^n_a, delta_cmd = max_deflection_deg * a.
max_deflection_deg: 10.0
# Reward (Eqs. 20-22): R = 1 / (1 + w_s sum acc^2 + w_is sum (int acc dt)^2 + (w_a / n_a) sum delta_deg^2).
reward:
  w_acceleration: 0.1
  w_integrated_acceleration: 0.1
  w_flap_total: 0.1                       # divided by n_a (Eq. 22)
  # Not in the paper: weight of the squared measured flap rate [1/(deg/s)^2], divided by n_a (0 = Eq. 22).
  w_flap_rate_total: 0.0
# Episode: the chirp of cfg.gust.chirp over `gust.chirp.sweep_s`, then no gust until `episode_s`.
episode_s: ${gust.chirp.duration_s}
# Gust-angle amplitude of the training chirp [deg] (null: gust.chirp.amplitude_deg, the one-generator
# amplitude used by verification). The paper does not give it. The reward 1 / (1 + W^T J) saturates when the
# accelerations are large: at the one-generator amplitude (1.14 deg) the resonance drives R to ~0 whatever the
# flap does, so the reward is shaped almost only by the calm parts of the episode and the learned policies fed
# the measured flap back with a gain of ~2.4 (unstable linearisation, flap parked at ~9 deg in calm air; see
# docs/training.md). At 0.2 deg the resonance stays in the sensitive range of the reward; measured for flap4
# with this schedule: flap-feedback gain 0.47, linearised loop stable at 30/40/50 m/s, calm-air offset 2.5 deg,
# and at the one-generator amplitude still 92.9 % WRBM reduction (linear) / 87.1 % (nonlinear plant).
chirp_amplitude_deg: 0.2

# Learner: `fast` (pipeline/control/fast_sac.py: SB3's SAC update as compiled kernels; losses and gradients
# equal to SB3's to <= 2e-7 relative, ~10x faster; several seeds train as one ensemble) or `sb3`
# (stable-baselines3's SAC, the reference). Measured flap4 with `fast`, 5 seeds: median 95.7 % WRBM reduction,
# 32.2 dB; seed 0 96.9 % / 32.3 dB (SB3 seed 0: 97.0 % / 32.5 dB). See docs/training.md.
backend: fast

# SAC hyper-parameters (Table 2). SB3 uses one learning rate for actor and critic (both 1e-4 in the paper).
sac:
  learning_rate: 1.0e-4
  # Temperature (entropy coefficient) learning rate: not in Table 2; MATLAB's SAC agent default (its
  # EntropyWeightOptions.LearnRate). SB3 would otherwise use learning_rate, and with 1e-4 the temperature
  # needs ~3x more updates to fall from 1 to ~0.03, where the entropy bonus stops swamping the reward
  # differences (reward per step ~0.03). null = SB3's behaviour (same rate as actor and critic).
  ent_coef_learning_rate: 3.0e-4
  gamma: 0.9999
  tau: 1.0e-3
  batch_size: 128
  buffer_size: 1000000
  learning_starts: 1000                   # warm-start steps with uniformly random actions
  # Budget in equivalent 55 s episodes (Table 2: 500). What limits learning here is the number of gradient
  # updates (~5 ms each on one core), not the transitions: 50 episodes with the schedule below give 27 500
  # updates, where the measured flap4 policy has converged (docs/training.md).
  episodes: 50
  ent_coef: auto
  n_step_returns: 1                       # critic targets from n-step returns (1 = one-step, as in SAC)
  actor_trunk: [64, 32]                   # Fig. 4: shared observation path
  actor_mean_hidden: [16]                 # Fig. 4: extra layer in the mean branch
  initial_std: null                       # pre-tanh exploration std at the start (null: network initialisation)
  initial_mean_scale: null                # scales the initial output layer of the mean (null: as initialised)
  # Odd-symmetric mean (g(o) - g(-o)) / 2 of the Fig. 4 network g (pipeline/control/policy.py): a(0) = 0, so no
  # flap deflection without a measured disturbance. Not in the paper. Without it the multi-flap policies held
  # their flaps at -6..-9 deg in calm air (static, opposite deflections are invisible to the accelerometers).
  odd_actor: true
  critic: [64, 32]
  n_critics: 2
  # Action-smoothness regularisation of the actor loss (CAPS, pipeline/control/smoothness.py; not in the
  # paper): temporal ||mu(o_t) - mu(o_t+1)|| and spatial ||mu(o) - mu(o + spatial_std n)|| terms on the
  # deterministic action in [-1, 1]; spatial_std in normalised observation units (0.1 = 1 m/s^2). 0 = off.
  smoothness:
    temporal_weight: 0.0
    spatial_weight: 0.0
    spatial_std: 0.1
    spatial_std_flap: null                # the spatial term's perturbation of the measured flaps (null: spatial_std)
    spatial_std_register: null            # ... of the command register (train.observation.command_history)
    squared: false                        # true: squared distances (the spatial term is then the noise-driven
                                          # command variance; the plain norm shrinks the gain to zero, see docs)

# Update schedule (not in the paper, which learned on one copy): n_envs copies are stepped together, and
# every `train_freq_steps` batched steps SB3 runs `gradient_steps` updates: one update per 100 transitions.
# 20 copies x 2.5 episodes each give ~40 complete episodes for the history (Fig. 5) at a low cost per step.
schedule:
  n_envs: 20
  train_freq_steps: 5
  gradient_steps: 1
  stagger_starts: true                    # copies start spread over the episode, so the buffer spans the chirp

# The plant the policy learns on: the actuator and sensor chains of the simulation core (pipeline/sim), the same
# ones verification uses, each effect switchable. `actuators: linear` is the paper's set-up (the ASE model's own
# first-order actuators, ideal sensors); `identified` takes the identify stage's parameters, `table1` cfg.actuators.
plant:
  actuators: linear                       # linear | identified | table1
  dead_time: true                         # effects of the actuator chain (when actuators is not linear)
  lag: true
  rate_limit: true
  position_limit: true
  backlash: true
  sensor_delay: false                     # accelerometer delay actuators.sensor_delay_s
  sensor_noise: false                     # accelerometer noise actuators.sensor_noise_ms2 (1 sigma)
  dead_time_at_sensors: false             # the actuator dead time moved behind the accelerometers (docs/training.md)
  dead_time_at_flap_measurement: false   # with it: the measured flaps delayed by the dead time too
  scatter:                                # domain randomisation: every episode of every copy draws its own
    time_constant: 0.0                    #   tau x U(1 - r, 1 + r), per flap
    rate_limit: 0.0                       #   rate limit x U(1 - r, 1 + r)
    backlash: 0.0                         #   backlash x U(1 - r, 1 + r)
    noise_scale: [1.0, 1.0]               #   noise level x U(lo, hi)
    loop_gain_db: [0.0, 0.0]              #   actuator deflection per command x 10^(U(lo, hi)/20): gain margin
    # Delays in whole samples of the model's dt (1 ms): the chains step in samples and round the nominal delays
    # to them, so a delay scatter adds an integer number of samples drawn from lo..hi (both included); lo may be
    # negative down to minus the nominal delay. Dead time: the same number for every flap of a copy (the
    # loop's latency); needs actuators identified/table1 with dead_time true. Sensor delay: needs sensor_delay.
    dead_time_steps: [0, 0]               #   actuator dead time + U{lo..hi} samples (nominal 6 ms = 6 samples)
    sensor_delay_steps: [0, 0]            #   accelerometer delay + U{lo..hi} samples (nominal 3 ms = 3 samples)

# Robust training options (off by default: the paper trained on the linear model only).
robust:
  randomise_airspeed: false               # each episode on a model drawn from `airspeeds_ms`
  airspeeds_ms: ${flow.airspeeds_ms}

# Gust-mix randomisation (pipeline/control/gust_mix.py; off by default: every episode is the chirp above, from
# rest, the paper's training). Each episode of each copy draws its kind -- a 1-cos gust train, harmonic
# segments or calm air with the probabilities below, else the chirp -- and the kind's values; independently, with
# initial_state.probability, it starts from the state a white-noise gust pre-roll left the wing in. The gusts are
# the simulation core's (pipeline/sim/gusts.py), amplitudes in gust angle [deg] as chirp_amplitude_deg. Both
# backends step the same simulator, so both honour every key. Measured on sac_deploy (flap4, 3 seeds; docs/
# training.md, "Gust mix and delay scatter"): a mix of all kinds leaves the selected policies' PM50 and reduction
# where they were (37.4 vs 38.0 deg, 79.4 vs 78.2 %), so it stays off.
gust_mix:
  chirp_amplitude_scale: [1.0, 1.0]       # chirp episodes: chirp_amplitude_deg x U(lo, hi)
  calm_probability: 0.0                   # calm-air episodes (no gust: the sensor noise alone drives the loop)
  one_minus_cos:
    probability: 0.0
    gradient_m: [0.5, 2.5]                # H ~ U(lo, hi) per gust (gust.one_minus_cos.gradients_m's range)
    amplitude_deg: [0.1, 0.2]             # alpha_hat of Eq. 10 ~ U(lo, hi) per gust (peak 2 alpha_hat)
    interval_s: 2.5                       # one gust every interval_s, centred in its interval (22 per episode)
  harmonic:
    probability: 0.0
    frequency_hz: [4.0, 20.0]             # ~ U(lo, hi) per segment
    amplitude_deg: [0.1, 0.2]             # ~ U(lo, hi) per segment
    segment_s: 5.0                        # a new frequency and amplitude every segment_s (zero phase at its start)
  initial_state:
    probability: 0.0                      # of an episode starting from a random state instead of rest
    gust_std_deg: 0.2                     # 1 sigma of the pre-roll's white-noise gust angle (one sample per step)
    preroll_s: 1.0                        # pre-roll length (flaps at rest): the wing "has just flown through
                                          # turbulence"; the state decays freely once the episode starts

# A fixed filter between the policy's output and the flap command (not in the paper): trained with (the training
# plant steps it before the actuators) and exported with the policy (pipeline/sim/filters.py). A notch at the
# second bending / torsion modes (38.8-42.1 Hz) keeps the flap loops' gain there down, where the implementation
# loop's gain margin is set (docs/training.md).
command_filter:
  kind: none                              # none | notch | lowpass
  frequency_hz: 40.0                      # [Hz] notch centre / low-pass corner
  quality: 0.7                            # notch quality factor: -3 dB bandwidth = frequency_hz / quality
  order: 2                                # low-pass order

# A recipe per actuator set: set -> keys of this group that differ for its training, e.g.
# {flap4: {sac: {episodes: 30}}} (merged onto train for that set's stage and sweep jobs; checked like the rest).
by_set: {}

# Monitoring.
progress_every_s: 20.0                    # a progress line at least this often (no stage silent > 30 s)
moving_average_episodes: 20
mlflow_artifacts: mlartifacts            # artifact location of a newly created MLflow experiment
checkpoints: 10                           # deterministic chirp evaluations during training (Fig. 6)
# Which policy is exported: `final` (the paper: the actor at the end of training) or `last_stable` (the
# latest checkpoint whose linearised closed loop is stable at every airspeed of flow.airspeeds_ms; else the
# latest stable at the training airspeed; else the final one).
# The reward hardly sees a loop that is unstable only at a 270-420 Hz mode (tiny limit cycle), and several
# trained policies were (docs/training.md).
policy_selection: last_stable
# Seeds (pipeline/control/seeds.py): `count` trainings with seeds seed, seed+1, ...; metrics get the median, IQM
# and a 95 % bootstrap interval of each headline number over the seeds (`seeds.<metric>.median/ci_low/ci_high`);
# the exported policy is that of the seed chosen by `export`: `median` = among the seeds passing the gates (all
# when none does) the one with the median `rank_metric` (the lower middle one for an even count), `first` = seed.
seeds:
  count: 1
  count_by_set: {}                        # actuator set -> its count, e.g. {flap4: 5} (sets not listed: count)
  export: median
  rank_metric: null                       # null: the linear training reduction at the reference frequency; with
                                          # gates e.g. selected_wrbm_reduction_pct_8p6hz_1gen (verification plant)
  confidence: 0.95
  resamples: 2000
# Deployment gates for `policy_selection: gates` (pipeline/control/gates.py): every checkpoint is verified on the
# verify stage's plant (verify.actuator_source, sensor noise per verify.sensor_noise) and the latest one that
# passes every gate is exported. Each gate is a limit or null (not gated); margins and the gated amplification
# must hold at every airspeed of `airspeeds_ms` (null: flow.airspeeds_ms).
selection:
  on_no_pass: fail                        # fail: the stage fails naming the gates missed; warn: export the
                                          # checkpoint missing the fewest gates with a loud warning
  among_passing: latest                   # latest passing checkpoint, or best: the largest gated reduction at
                                          # the reference frequency (one generator, verification plant)
  gates:
    airspeeds_ms: null
    gain_margin_db_min: 6.0               # MIL-F-9490D
    phase_margin_deg_min: 45.0
    amplification_db_max: 7.0             # chirp closed/open, coherent and within 20 dB of the open-loop peak
    calm_air_flap_std_deg_max: 0.5        # calm air with 1 m/s^2 sensor noise
    one_minus_cos_attenuation_db_max: 0.0 # every 1-cos gust reduced
    reduction_pct_1gen_min: 65.0          # harmonic gust at the reference frequency, one generator (a policy
                                          # that does nothing passes every other gate)
    rate_limit_increase_pct_min: null
    switch_overshoot_pct_max: null
    attenuation_db_min: null              # P5: largest chirp attenuation of the WRBM at flow.airspeed_ms [dB]
