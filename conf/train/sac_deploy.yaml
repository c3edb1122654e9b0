# Candidate recipe for policies fit to deploy (issue 13; select with `train=sac_deploy`). Measured on flap4 at
# sac_fast's learning rates with 12 episodes, 3 seeds (docs/training.md, "Findings"): squared CAPS smoothness terms
# keep the loop gain moderate -- median 81 % / 76 % at 8.6 Hz with one / two generators on the verification plant,
# GM >= 10.6 dB, PM 42.9/37.4/33.4 deg at 30/40/50 m/s, calm-air flap std <= 0.1 deg, every 1-cos gust reduced,
# P3 +1.3 % -- and the exported checkpoint is chosen by the deployment gates. The phase-margin gate is the issue's
# fallback (30 deg): 45 deg together with 65 % was not reached by a trained policy (2 of 3 seeds pass at 30 deg).
# The budget is the measured one (12 episodes, 6 checkpoints); the CAPS terms need train.backend: sb3.
defaults:
  - sac_fast
  - _self_
backend: sb3                              # the CAPS terms are in the SB3 learner only
checkpoints: 6
sac:
  episodes: 12
  smoothness:
    temporal_weight: 2.0
    spatial_weight: 2.0
    spatial_std: 0.1
    squared: true
policy_selection: gates
selection:
  on_no_pass: warn
  gates:
    phase_margin_deg_min: 30.0
