stages:
  demonstrator:
    # Runs once per entry of model.demonstrator_runs: once for model.source=demonstrator, not at all for
    # model.source=file (your own matrices at paths.raw_matrices; nothing writes to them).
    foreach: ${model.demonstrator_runs}
    do:
      cmd: python -m pipeline.model.demonstrator
      deps:
        - pipeline/model/demonstrator.py
        - pipeline/model/inputs.py
        - pipeline/model/raw_matrices.py
        - pipeline/model/wing.py
        - pipeline/model/structure.py
        - pipeline/model/aerogrid.py
        - pipeline/model/dlm.py
        - pipeline/model/splines.py
        - pipeline/io/raw_matrices.py
        - pipeline/io/formats.py
      params:
        - wing
        - flow.mach
        - model.source
        - paths.demonstrator_matrices
        - paths.metrics
      outs:
        - ${paths.demonstrator_matrices}
      metrics:
        - metrics/demonstrator.json:
            cache: false
  assemble:
    cmd: python -m pipeline.model.assemble
    deps:
      - ${paths.raw_matrices}
      - pipeline/model/assemble.py
      - pipeline/model/inputs.py
      - pipeline/model/flutter.py
      - pipeline/model/assembly.py
      - pipeline/model/sensors.py
      - pipeline/model/rfa.py
      - pipeline/model/stability.py
      - pipeline/model/responses.py
      - pipeline/model/figures.py
      - pipeline/io/raw_matrices.py
      - pipeline/io/formats.py
      - pipeline/io/ase_model.py
      - pipeline/plotting.py
      - pipeline/io/cf.py
    params:
      - model
      - flow
      - gust
      - paths.raw_matrices
      - paths.demonstrator_matrices
      - paths.models
    outs:
      - data/models
      - plots/model
    metrics:
      - metrics/model.json:
          cache: false
  rig:
    cmd: python -m pipeline.actuators.rig
    deps:
      - pipeline/actuators/rig.py
      - pipeline/actuators/rig_tests.py
      - pipeline/actuators/rig_format.py
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/io/cf.py
    params:
      - actuators
      - rig
      - paths.rig
      - paths.metrics
    outs:
      - data/raw/rig
    metrics:
      - metrics/rig.json:
          cache: false
  identify:
    cmd: python -m pipeline.actuators.identify
    deps:
      - data/raw/rig
      - pipeline/actuators/identify.py
      - pipeline/actuators/identification.py
      - pipeline/actuators/identify_outputs.py
      - pipeline/sim/identified_file.py
      - pipeline/actuators/rig_format.py
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/plotting.py
      - pipeline/io/cf.py
    params:
      - actuators.flaps
      - identify
    outs:
      - data/actuators
      - plots/identify
    metrics:
      - metrics/actuators.json:
          cache: false
  windtunnel:
    cmd: python -m pipeline.windtunnel.virtual
    deps:
      - data/models/ase_30ms.nc
      - ${paths.raw_matrices}
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - pipeline/windtunnel/virtual.py
      - pipeline/windtunnel/truth.py
      - pipeline/windtunnel/campaign.py
      - pipeline/sim/engine.py
      - pipeline/sim/compiled.py
      - pipeline/sim/realisation.py
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/io/cf.py
    params:
      - windtunnel
      - gust
      - actuators
      - paths.metrics
    outs:
      - data/raw/windtunnel
    metrics:
      - metrics/windtunnel.json:
          cache: false
  compare:
    cmd: python -m pipeline.windtunnel.compare
    deps:
      - data/raw/windtunnel
      - data/models/ase_30ms.nc
      - data/actuators
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - pipeline/windtunnel/compare.py
      - pipeline/windtunnel/comparison.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/windtunnel/figures.py
      - pipeline/windtunnel/campaign.py
      - pipeline/windtunnel/virtual.py
      - pipeline/sim/engine.py
      - pipeline/sim/compiled.py
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/plotting.py
      - pipeline/io/cf.py
    params:
      - compare
      - gust
      - actuators
    outs:
      - data/compare
      - plots/compare
    metrics:
      - metrics/compare.json:
          cache: false
  train:
    foreach:
      - flap4
      - flaps34
      - flaps234
      - flaps1234
    do:
      cmd: python -m pipeline.control.train ${item}
      deps:
        - data/actuators
        - data/models/ase_30ms.nc
        - data/models/ase_40ms.nc
        - data/models/ase_50ms.nc
        - pipeline/control/train.py
        - pipeline/control/training.py
        - pipeline/control/fast_sac.py
        - pipeline/control/sac_kernels.py
        - pipeline/control/task.py
        - pipeline/control/simulator.py
        - pipeline/control/env.py
        - pipeline/control/policy.py
        - pipeline/sim
        - pipeline/control/export.py
        - pipeline/control/deploy.py
        - pipeline/control/pyfunc_policy.py
        - pipeline/control/tracking.py
        - pipeline/control/evaluation.py
        - pipeline/plotting.py
        - pipeline/progress.py
      params:
        - seed
        - train
        - gust
        - actuators
        - mlflow
        - flow.airspeeds_ms
        - paths.actuators
        - verify.identified_file
      outs:
        - data/policies/${item}
        - plots/train/${item}
      metrics:
        - metrics/train_${item}.json:
            cache: false
  policy_latency:
    cmd: python -m pipeline.control.latency
    deps:
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - pipeline/control/latency.py
      - pipeline/control/deploy.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
    metrics:
      - metrics/policy_latency.json:
          cache: false
  verify:
    cmd: python -m pipeline.verification.verify
    deps:
      - data/models/ase_30ms.nc
      - data/models/ase_40ms.nc
      - data/models/ase_50ms.nc
      - data/actuators
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - pipeline/verification
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/sim/identified_file.py
      - pipeline/io/ase_model.py
      - pipeline/sim/controller.py
      - pipeline/control/export.py
      - pipeline/sim/gusts.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/plotting.py
      - pipeline/io/cf.py
    params:
      - seed
      - verify
      - gust
      - actuators
      - flow
      - paths
    outs:
      - data/verify
      - plots/verify
    metrics:
      - metrics/verify.json:
          cache: false
  baselines:
    cmd: python -m pipeline.control.baselines
    deps:
      - data/models/ase_30ms.nc
      - data/models/ase_40ms.nc
      - data/models/ase_50ms.nc
      - data/actuators/identified.json
      - pipeline/control/baselines
      - pipeline/sim/controller.py
      - pipeline/control/tracking.py
      - pipeline/io/ase_model.py
      - pipeline/verification
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/io/headline.py
    params:
      - baselines
      - gust
      - verify
      - actuators
      - flow
      - seed
      - paths
      - mlflow
      - train.mlflow_artifacts
    outs:
      - data/baselines
      - plots/baselines
    metrics:
      - metrics/baselines.json:
          cache: false
  controllers:
    cmd: python -m pipeline.comparison
    deps:
      - data/models/ase_30ms.nc
      - data/models/ase_40ms.nc
      - data/models/ase_50ms.nc
      - data/actuators/identified.json
      - ${paths.raw_matrices}
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - metrics/train_flap4.json
      - metrics/train_flaps34.json
      - metrics/train_flaps234.json
      - metrics/train_flaps1234.json
      - data/baselines
      - metrics/baselines.json
      - pipeline/comparison
      - pipeline/sim/controller.py
      - pipeline/control/export.py
      - pipeline/control/tracking.py
      - pipeline/control/baselines
      - pipeline/verification
      - pipeline/windtunnel/virtual.py
      - pipeline/windtunnel/truth.py
      - pipeline/windtunnel/campaign.py
      - pipeline/windtunnel/comparison.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/sim/actuators.py
      - pipeline/sim/sensors.py
      - pipeline/sim/identified_file.py
      - pipeline/io/ase_model.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/io/headline.py
      - pipeline/io/cf.py
    params:
      - controllers
      - baselines
      - verify
      - gust
      - flow
      - actuators
      - windtunnel
      - compare.transient_s
      - seed
      - paths
      - mlflow
      - train.mlflow_artifacts
    outs:
      - data/controllers
      - plots/controllers
    metrics:
      - metrics/controllers.json:
          cache: false
  report:
    cmd: python -m pipeline.report.report
    deps:
      - plots/model
      - plots/identify
      - plots/train/flap4
      - plots/train/flaps34
      - plots/train/flaps234
      - plots/train/flaps1234
      - plots/verify
      - plots/compare
      - plots/baselines
      - plots/controllers
      - metrics/model.json
      - metrics/actuators.json
      - metrics/train_flap4.json
      - metrics/train_flaps34.json
      - metrics/train_flaps234.json
      - metrics/train_flaps1234.json
      - metrics/policy_latency.json
      - metrics/verify.json
      - metrics/compare.json
      - metrics/baselines.json
      - metrics/controllers.json
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - data/verify
      - pipeline/report
    params:
      - report
      - paths
      - train.actuator_sets
    outs:
      - data/report
    metrics:
      - metrics/pipeline.json:
          cache: false

# `dvc plots show` / `dvc plots diff`: tables exported by the report stage from the train and verify outputs.
plots:
  - Training reward per episode (Fig. 5):
      x: episode
      y:
        data/report/plot_data/training_flap4.csv: reward_moving_average
        data/report/plot_data/training_flaps34.csv: reward_moving_average
        data/report/plot_data/training_flaps234.csv: reward_moving_average
        data/report/plot_data/training_flaps1234.csv: reward_moving_average
      x_label: episode
      y_label: reward (moving average)
  - Peak-to-peak WRBM per training episode:
      x: episode
      y:
        data/report/plot_data/training_flap4.csv: wrbm_p2p
        data/report/plot_data/training_flaps34.csv: wrbm_p2p
        data/report/plot_data/training_flaps234.csv: wrbm_p2p
        data/report/plot_data/training_flaps1234.csv: wrbm_p2p
      x_label: episode
      y_label: WRBM peak-to-peak [N m]
  - WRBM attenuation over airspeed (Fig. 10):
      x: frequency_hz
      y:
        data/report/plot_data/attenuation_airspeeds.csv: [attenuation_db_30ms, attenuation_db_40ms, attenuation_db_50ms]
      x_label: frequency [Hz]
      y_label: closed / open WRBM [dB]
  - WRBM attenuation per actuator set (Fig. 11):
      x: frequency_hz
      y:
        data/report/plot_data/attenuation_actuator_sets.csv: [attenuation_db_flap4, attenuation_db_flaps34, attenuation_db_flaps234, attenuation_db_flaps1234]
      x_label: frequency [Hz]
      y_label: closed / open WRBM [dB]
