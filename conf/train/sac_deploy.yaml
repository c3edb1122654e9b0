# Candidate recipe for policies fit to deploy (issue 13; select with `train=sac_deploy`). Screened on flap4 at
# sac_fast's learning rates with 12 episodes (docs/training.md, "Findings"): squared CAPS smoothness terms keep
# the loop gain moderate (81 % / 76 % at 8.6 Hz with one / two generators on the verification plant, GM >= 12 dB,
# calm-air flap std 0.1 deg, every 1-cos gust reduced, P3 +1.3 %, PM 36.5/31.6/27.9 deg at 30/40/50 m/s), and the
# exported checkpoint is chosen by the deployment gates. The phase-margin gate is the issue's fallback (30 deg):
# 45 deg together with 65 % was not reached by a trained policy. Not yet confirmed with several seeds at this
# 25-episode budget; the CAPS terms need train.backend: sb3.
defaults:
  - sac_fast
  - _self_
backend: sb3                              # the CAPS terms are in the SB3 learner only
sac:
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
