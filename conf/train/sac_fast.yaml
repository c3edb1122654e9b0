# (Numbers below measured before the accelerometer filter and the odd actor; not re-measured since.)
# Measured fast variant of sac_paper (select with `train=sac_fast`): learning rates 1e-3 (Table 2: 1e-4) and a
# 25-episode budget (13 750 updates with sac_paper's schedule). On the demonstrator at 30 m/s (models of
# "Gust delays"), flap4: 92.5 % p2p WRBM reduction at 8.6 Hz and 14.5 dB maximum chirp attenuation (at
# 10.9 Hz) after 136 s of training; it holds the flap at -8.8 deg without gust (rest_flap_offset_deg), as the
# default does at about +9 deg (docs/training.md).
defaults:
  - sac_paper
  - _self_
sac:
  learning_rate: 1.0e-3           # Table 2: 1e-4
  ent_coef_learning_rate: 1.0e-3
  episodes: 25                    # Table 2: 500
