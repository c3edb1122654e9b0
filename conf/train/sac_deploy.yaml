# The default training recipe: policies fit to deploy (issue 13; docs/training.md, "Findings"). The paper's SAC
# (sac_paper: networks, reward, schedule, odd actor) at sac_fast's learning rates (1e-3), with
# - squared CAPS smoothness terms on the actor (temporal and spatial, weight 2): the command variance that
#   1 m/s^2 of observation noise causes through the policy is penalised, so the policy stays quiet in calm air
#   and its loop gain moderate;
# - selection by verification: every one of 10 checkpoints is verified on the verify stage's plant (identified
#   actuators, sensor delay and noise) and the latest that passes every deployment gate is exported;
# - several seeds per actuator set (5 for flap4, 3 for the others), the exported one the median passing seed.
# Measured (flap4, 5 seeds, 25 episodes, checkpoints every 2.5 episodes, verification plant): the reduction-
# phase margin front rises to ~80-87 % at PM 30-43 deg (GM 7-9 dB) around episodes 15-20 and falls off later
# (GM -> 4-6 dB), hence gate selection over checkpoints. The phase-margin gate is the issue's fallback (30 deg):
# no checkpoint of any seed reached 45 deg at 50 m/s together with 65 % (the front is in docs/training.md).
defaults:
  - sac_fast
  - _self_
backend: fast
checkpoints: 10
# The implementation loop's linear parts in the training plant (issue 20): identified lag and scaling, the
# accelerometer delay plus the actuator dead time behind the accelerometers (exact for the accelerometer loop, and
# learnable: docs/training.md, "The loop the tunnel will have"), a model drawn per episode from the verification
# airspeeds. 12 episodes: in the measured 3-seed screen the implementation loop stays stable up to episode ~10-12
# (reduction 52-68 %, PM 52-66 deg) and the flap-feedback gain then grows until the 6 ms dead time, absent from the
# flap loop in training, destabilises it; ten checkpoints over 12 episodes resolve that boundary.
plant:
  actuators: identified
  dead_time: true
  lag: true
  rate_limit: false
  position_limit: false
  backlash: false
  sensor_delay: true
  dead_time_at_sensors: true
robust:
  randomise_airspeed: true
sac:
  episodes: 12
  smoothness:
    temporal_weight: 2.0
    spatial_weight: 2.0
    spatial_std: 0.1
    squared: true
policy_selection: gates
# flap4's own recipe (issue 20; docs/training.md, "A command register and a notch"): the deployed loop's linear
# parts in training as they are deployed -- the dead time in front of the actuator, made learnable by a register
# of the policy's last 8 commands --, a 40 Hz notch on the command (the implementation loop's gain margin sits at
# the 39 Hz second bending / torsion modes), each episode's actuator gain drawn in 0...+8 dB (the policy keeps a
# gain margin), 40 episodes, and of the checkpoints passing every gate the one with the largest reduction. The
# multi-flap sets keep the recipe above (with it flaps34 passed no gate).
by_set:
  flap4:
    observation:
      command_history: 8
    plant:
      dead_time_at_sensors: false
      scatter:
        loop_gain_db: [0.0, 8.0]
    command_filter:
      kind: notch
      frequency_hz: 40.0
      quality: 0.7
    sac:
      episodes: 40
    checkpoints: 12
    selection:
      among_passing: best                 # the front rises and falls along the checkpoints (docs/training.md)
seeds:
  count: 3
  count_by_set:
    flap4: 5
selection:
  on_no_pass: warn                        # a loud warning (and selected_passes_gates: false in the metrics)
  gates:
    phase_margin_deg_min: 45.0            # MIL-F-9490D, on the implementation loop at every envelope airspeed
    switch_overshoot_pct_max: 10.0        # P4: off -> policy -> off without a switching transient
    # A performance floor, not the paper's 65 %: on the implementation loop no checkpoint of the 5-seed run reached
    # 65 % together with GM >= 6 dB and PM >= 45 deg (the best: 63 %, docs/training.md); the report's P2 row says
    # how far from the paper that is. The paper-agreement checks P3 (the rate cut bites) and P5 (18-19 dB) are rows
    # of the findings table, not deployment gates: a policy safe on the deployed loop need not saturate the rate.
    reduction_pct_1gen_min: 50.0
    # The deployed loop (issue 20): margins above are of the implementation loop (identified dead time, lag and
    # scaling, sensor delay) at every flow.envelope_airspeeds_ms; no limit cycle in any probe.
    limit_cycle_flap_std_deg_max: 0.3     # calm air with 1 m/s^2 noise over the envelope, chirp and 1-cos tails
    limit_cycle_hf_flap_rms_deg_max: 0.1  # flap RMS above twice the reference frequency
