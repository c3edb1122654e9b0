# Parameters of the `report` stage (pipeline/report): one self-contained HTML report of the run.
title: Learning-based gust load alleviation — pipeline report
output: ${paths.report}/report.html
plot_data_dir: ${paths.report}/plot_data     # CSV tables for `dvc plots` (training curves, spectra)

# Report sections in order: figures found recursively under plots/<plots>, metrics files matched in metrics/.
# A section whose inputs are all absent is listed as missing; `required: true` makes that an error instead.
sections:
  - {key: model, title: "Aeroservoelastic model", paper: "Sec. 2, Fig. 1", plots: model,
     metrics: [model.json], required: true}
  - {key: identify, title: "Actuator identification", paper: "Sec. 2.4, Fig. 2", plots: identify,
     metrics: [actuators.json], required: true}
  - {key: train, title: "SAC training", paper: "Sec. 3, Figs. 5-6", plots: train,
     metrics: ["train_*.json", timings/policy_latency.json], required: true}
  - {key: verify, title: "Nonlinear verification", paper: "Sec. 4, Figs. 8-11, 15", plots: verify,
     metrics: [verify.json], required: true}
  - {key: compare, title: "Wind-tunnel comparison", paper: "Sec. 4.3, Figs. 12-14", plots: compare,
     metrics: [compare.json], required: true}
  - {key: baselines, title: "Classical baseline controllers", paper: "Sec. 1 (mu-synthesis reference)",
     plots: baselines, metrics: [baselines.json], required: false}
  - {key: controllers, title: "Every controller side by side: SAC policies and baselines",
     paper: "Secs. 4.2-4.4 scenarios; Sec. 1 (mu-synthesis reference)", plots: controllers,
     metrics: [controllers.json], required: false}

# The side-by-side table of one section: a row per controller of metrics/<metrics_file> (its `controllers`, in
# the order of `controller_order`), a column per entry; `keys` of one column are shown joined by " / ".
controller_table:
  section: controllers
  metrics_file: controllers.json
  columns:
    - {label: "kind", keys: [kind]}
    - {label: "family", keys: [family]}
    - {label: "flaps", keys: [actuator_set]}
    - {label: "WRBM reduction 8.6 Hz, linear plant", unit: "%", keys: [wrbm_reduction_pct_8p6hz_1gen_linear_plant]}
    - {label: "WRBM reduction 8.6 Hz, nonlinear plant, 1 / 2 generators", unit: "%",
       keys: [wrbm_reduction_pct_8p6hz_1gen, wrbm_reduction_pct_8p6hz_2gen]}
    - {label: "WRBM reduction 8.6 Hz, virtual tunnel, 1 / 2 generators", unit: "%",
       keys: [tunnel_wrbm_reduction_pct_8p6hz_1gen, tunnel_wrbm_reduction_pct_8p6hz_2gen]}
    - {label: "max chirp attenuation 30 / 40 / 50 m/s", unit: "dB",
       keys: [chirp_max_attenuation_db_30ms, chirp_max_attenuation_db_40ms, chirp_max_attenuation_db_50ms]}
    - {label: "max chirp amplification 30 / 40 / 50 m/s", unit: "dB",
       keys: [chirp_max_amplification_db_30ms, chirp_max_amplification_db_40ms, chirp_max_amplification_db_50ms]}
    - {label: "1-cos peak WRBM reduction, worst gradient", unit: "%", keys: [one_minus_cos_peak_wrbm_reduction_pct_min]}
    - {label: "RMS flap deflection / rate, chirp 30 m/s", unit: "deg, deg/s",
       keys: [chirp_rms_flap_deg, chirp_rms_flap_rate_degs]}
    - {label: "calm-air flap offset, linear / nonlinear", unit: "deg",
       keys: [calm_air_flap_offset_deg_linear, calm_air_flap_offset_deg_nonlinear]}
    - {label: "calm-air flap std, nonlinear (limit cycle)", unit: "deg", keys: [calm_air_flap_std_deg_nonlinear]}
    - {label: "linearised loop stable 30 / 40 / 50 m/s",
       keys: [closed_loop_stable_30ms, closed_loop_stable_40ms, closed_loop_stable_50ms]}
    - {label: "gain margin 30 / 40 / 50 m/s", unit: "dB", keys: [gain_margin_db_30ms, gain_margin_db_40ms, gain_margin_db_50ms]}
    - {label: "phase margin 30 / 40 / 50 m/s", unit: "deg",
       keys: [phase_margin_deg_30ms, phase_margin_deg_40ms, phase_margin_deg_50ms]}
    - {label: "design effort", unit: "s", referenced_by: design_source}   # a wall time in metrics/timings/
    - {label: "design effort measures", keys: [design_effort]}

# Headline table: the paper's published values (quoted as text) next to this run's metrics
# ("<metrics file>:<dotted key>"). paper_range, where the paper gives one, adds a within/outside column.
headline:
  - quantity: "WRBM reduction, harmonic gust 8.6 Hz, one generator (Flap 4)"
    paper: "65 %"
    unit: "%"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_reduction_pct_8p6hz_1gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_reduction_pct_8p6hz_1gen"}
      - {label: "linear training model", metric: "train_flap4.json:wrbm_reduction_pct_8p6hz"}
  - quantity: "WRBM reduction, harmonic gust 8.6 Hz, two generators (Flap 4)"
    paper: "51 %"
    unit: "%"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_reduction_pct_8p6hz_2gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_reduction_pct_8p6hz_2gen"}
  - quantity: "Open-loop peak-to-peak WRBM, 8.6 Hz, one generator"
    paper: "165–170 N m"
    paper_range: [165.0, 170.0]
    unit: "N m"
    sources:
      - {label: "linear model (assemble)", metric: "model.json:wrbm_p2p_nm_1gen_8p6hz"}
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_nm_8p6hz_1gen_open"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_p2p_open_nm_8p6hz_1gen"}
  - quantity: "Closed-loop peak-to-peak WRBM, 8.6 Hz, one generator"
    paper: "about 60 N m"
    unit: "N m"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_nm_8p6hz_1gen_closed"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_p2p_closed_nm_8p6hz_1gen"}
  - quantity: "Open-loop peak-to-peak WRBM, 8.6 Hz, two generators"
    paper: "214 N m"
    unit: "N m"
    sources:
      - {label: "linear model (assemble)", metric: "model.json:wrbm_p2p_nm_2gen_8p6hz"}
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_nm_8p6hz_2gen_open"}
  - quantity: "Closed-loop peak-to-peak WRBM, 8.6 Hz, two generators"
    paper: "105 N m"
    unit: "N m"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_nm_8p6hz_2gen_closed"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_p2p_closed_nm_8p6hz_2gen"}
  - quantity: "Largest chirp WRBM attenuation at 30 m/s"
    paper: "18–19 dB"
    paper_range: [18.0, 19.0]
    unit: "dB"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:chirp_max_attenuation_db_30ms"}
      - {label: "linear training model", metric: "train_flap4.json:chirp_max_attenuation_db"}
  - quantity: "Largest chirp WRBM amplification at 50 m/s"
    paper: "about 7 dB"
    unit: "dB"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:chirp_max_amplification_db_50ms"}
  - quantity: "Frequency of that amplification at 50 m/s"
    paper: "12–13 Hz"
    paper_range: [12.0, 13.0]
    unit: "Hz"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:chirp_max_amplification_frequency_hz_50ms"}
  - quantity: "Classical reference: WRBM reduction with two flaps (paper: mu-synthesis; here LQG, linear model)"
    paper: "66 %"
    unit: "%"
    sources:
      - {label: "LQG, flaps 3+4", metric: "baselines.json:controllers.lqg_flaps34.linear.0.wrbm_reduction_pct_at_reference"}
  - quantity: "Training time of one policy"
    paper: "< 3 h"
    unit: "h"
    scale: 2.777777777777778e-4     # seconds -> hours
    sources:
      - {label: "flap4", metric: "timings/train_flap4.json:train_wall_s"}
      - {label: "flaps34", metric: "timings/train_flaps34.json:train_wall_s"}
      - {label: "flaps234", metric: "timings/train_flaps234.json:train_wall_s"}
      - {label: "flaps1234", metric: "timings/train_flaps1234.json:train_wall_s"}
