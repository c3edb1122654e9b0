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
# Labels and keys are templates of pipeline/io/metric_keys.py: {ref} is the reference-frequency tag (8p6hz for
# the demonstrator), {ref_hz} its value; {U} stands for one key per airspeed of flow.airspeeds_ms, {airspeeds_ms}
# lists them; {U_design}/{U_max} are the design and the highest airspeed ({U_design_ms}/{U_max_ms} in m/s).
controller_table:
  section: controllers
  metrics_file: controllers.json
  columns:
    - {label: "kind", keys: [kind]}
    - {label: "family", keys: [family]}
    - {label: "flaps", keys: [actuator_set]}
    - {label: "WRBM reduction {ref_hz} Hz, linear plant", unit: "%", keys: ["wrbm_reduction_pct_{ref}_1gen_linear_plant"]}
    - {label: "WRBM reduction {ref_hz} Hz, nonlinear plant, 1 / 2 generators", unit: "%",
       keys: ["wrbm_reduction_pct_{ref}_1gen", "wrbm_reduction_pct_{ref}_2gen"]}
    - {label: "WRBM reduction {ref_hz} Hz, virtual tunnel, 1 / 2 generators", unit: "%",
       keys: ["tunnel_wrbm_reduction_pct_{ref}_1gen", "tunnel_wrbm_reduction_pct_{ref}_2gen"]}
    - {label: "max chirp attenuation {airspeeds_ms} m/s", unit: "dB", keys: ["chirp_max_attenuation_db_{U}"]}
    - {label: "max chirp amplification {airspeeds_ms} m/s", unit: "dB", keys: ["chirp_max_amplification_db_{U}"]}
    - {label: "1-cos peak WRBM reduction, worst gradient", unit: "%", keys: [one_minus_cos_peak_wrbm_reduction_pct_min]}
    - {label: "RMS flap deflection / rate, chirp {U_design_ms} m/s", unit: "deg, deg/s",
       keys: [chirp_rms_flap_deg, chirp_rms_flap_rate_degs]}
    - {label: "calm-air flap offset, linear / nonlinear", unit: "deg",
       keys: [calm_air_flap_offset_deg_linear, calm_air_flap_offset_deg_nonlinear]}
    - {label: "calm-air flap std, nonlinear (limit cycle)", unit: "deg", keys: [calm_air_flap_std_deg_nonlinear]}
    - {label: "linearised loop stable {airspeeds_ms} m/s", keys: ["closed_loop_stable_{U}"]}
    - {label: "gain margin {airspeeds_ms} m/s", unit: "dB", keys: ["gain_margin_db_{U}"]}
    - {label: "phase margin {airspeeds_ms} m/s", unit: "deg", keys: ["phase_margin_deg_{U}"]}
    - {label: "design effort", unit: "s", referenced_by: design_source}   # a wall time in metrics/timings/
    - {label: "design effort measures", keys: [design_effort]}

# Headline table: the paper's published values (quoted as text) next to this run's metrics
# ("<metrics file>:<dotted key>"). paper_range, where the paper gives one, adds a within/outside column.
# Quantities and metrics are templates as above; the paper's values are at its 8.6 Hz first bending and 30/50 m/s.
headline:
  - quantity: "Reference frequency: first bending of the wing (harmonic-gust test point)"
    paper: "8.6 Hz"
    unit: "Hz"
    sources:
      - {label: "linear model (assemble)", metric: "model.json:reference_frequency_hz"}
  - quantity: "WRBM reduction, harmonic gust {ref_hz} Hz, one generator (Flap 4)"
    paper: "65 %"
    unit: "%"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_reduction_pct_{ref}_1gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_reduction_pct_{ref}_1gen"}
      - {label: "linear training model", metric: "train_flap4.json:wrbm_reduction_pct_{ref}"}
  - quantity: "Sharp-edged gust: peak WRBM reduction (Flap 4)"
    paper: "not tested"
    unit: "%"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:step_gust_wrbm_peak_reduction_pct"}
  - quantity: "WRBM reduction, harmonic gust {ref_hz} Hz, two generators (Flap 4)"
    paper: "51 %"
    unit: "%"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_reduction_pct_{ref}_2gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_reduction_pct_{ref}_2gen"}
  - quantity: "Open-loop peak-to-peak WRBM, {ref_hz} Hz, one generator"
    paper: "165–170 N m"
    paper_range: [165.0, 170.0]
    unit: "N m"
    sources:
      - {label: "linear model (assemble)", metric: "model.json:wrbm_p2p_open_nm_{ref}_1gen"}
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_open_nm_{ref}_1gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_p2p_open_nm_{ref}_1gen"}
  - quantity: "Closed-loop peak-to-peak WRBM, {ref_hz} Hz, one generator"
    paper: "about 60 N m"
    unit: "N m"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_closed_nm_{ref}_1gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_p2p_closed_nm_{ref}_1gen"}
  - quantity: "Open-loop peak-to-peak WRBM, {ref_hz} Hz, two generators"
    paper: "214 N m"
    unit: "N m"
    sources:
      - {label: "linear model (assemble)", metric: "model.json:wrbm_p2p_open_nm_{ref}_2gen"}
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_open_nm_{ref}_2gen"}
  - quantity: "Closed-loop peak-to-peak WRBM, {ref_hz} Hz, two generators"
    paper: "105 N m"
    unit: "N m"
    sources:
      - {label: "virtual wind tunnel", metric: "compare.json:exp_wrbm_p2p_closed_nm_{ref}_2gen"}
      - {label: "nonlinear simulation", metric: "verify.json:wrbm_p2p_closed_nm_{ref}_2gen"}
  - quantity: "Largest chirp WRBM attenuation at {U_design_ms} m/s"
    paper: "18–19 dB"
    paper_range: [18.0, 19.0]
    unit: "dB"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:chirp_max_attenuation_db_{U_design}"}
      - {label: "linear training model", metric: "train_flap4.json:chirp_max_attenuation_db"}
  - quantity: "Largest chirp WRBM amplification at {U_max_ms} m/s"
    paper: "about 7 dB"
    unit: "dB"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:chirp_max_amplification_db_{U_max}"}
  - quantity: "Frequency of that amplification at {U_max_ms} m/s"
    paper: "12–13 Hz"
    paper_range: [12.0, 13.0]
    unit: "Hz"
    sources:
      - {label: "nonlinear simulation", metric: "verify.json:chirp_max_amplification_frequency_hz_{U_max}"}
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

# The findings table (pipeline/report/findings.py): each rule's threshold beside the paper's number. A finding
# agrees within the tolerance; otherwise it differs, better or worse than the paper.
findings:
  p1_min_reduction_db: 1.0             # P1: every 1-cos gust reduced by >= 1 dB, the longest H the least
  p2_paper_reduction_pct: [65.0, 51.0] # P2: 8.6 Hz, one -> two generators: a drop of 14 points
  p2_drop_tolerance_points: 7.0        #     a drop within 14 +- 7 points agrees
  p2_min_reduction_pct: 65.0           #     and one generator reduced by at least this
  p3_rate_reach_fraction: 0.95         # P3: the cut bites (the flap rate reaches 95 % of 400 deg/s) ...
  p3_scatter_factor: 2.0               #     and WRBM rises by more than 2 per-cycle standard deviations
  p4_max_overshoot_pct: 10.0           # P4
  p5_paper_attenuation_db: [18.0, 19.0]  # P5: chirp attenuation at the design airspeed
  p5_attenuation_tolerance_db: 1.0
  p5_paper_spillover_db: 7.0           #     amplification at the highest airspeed (12-13 Hz in the paper)
  p5_spillover_tolerance_db: 2.0
  gain_margin_min_db: 6.0              # deployment: MIL-F-9490D
  phase_margin_min_deg: 45.0
  limit_cycle_flap_std_max_deg: 0.3    # deployment: no limit cycle
  limit_cycle_hf_flap_rms_max_deg: 0.1
