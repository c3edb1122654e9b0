# Outputs are plain DVC outputs (no `persist`), so DVC's run-cache works: an experiment that changes only a
# downstream parameter restores the upstream stages from the cache instead of running them. DVC deletes a stage's
# outputs before it runs; when the stage fails, its runner puts back what dvc.lock records, from DVC's cache
# (pipeline/io/stage.py: restore_previous_outputs). Wall times (metrics/timings/<stage>.json) are not DVC outputs
# at all: the runner writes them beside the metrics (git-tracked), the report reads them (docs/stage_contracts.md).
stages:
  demonstrator:
    # Runs once per entry of model.demonstrator_runs: once for model.source=demonstrator, not at all for
    # model.source=file (your own matrices at paths.raw_matrices; nothing writes to them).
    foreach: ${model.demonstrator_runs}
    do:
      cmd: python -m pipeline.model.demonstrator
      deps:
        - pipeline/__init__.py
        - pipeline/config.py
        - pipeline/io/__init__.py
        - pipeline/io/atomic.py
        - pipeline/io/cf.py
        - pipeline/io/errors.py
        - pipeline/io/formats.py
        - pipeline/io/headline.py
        - pipeline/io/metric_keys.py
        - pipeline/io/provenance.py
        - pipeline/io/raw_matrices.py
        - pipeline/io/stage.py
        - pipeline/model/__init__.py
        - pipeline/model/aerogrid.py
        - pipeline/model/demonstrator.py
        - pipeline/model/dlm.py
        - pipeline/model/inputs.py
        - pipeline/model/raw_matrices.py
        - pipeline/model/rfa.py
        - pipeline/model/splines.py
        - pipeline/model/structure.py
        - pipeline/model/wing.py
        - pipeline/numerics.py
        - pipeline/progress.py
        - pipeline/settings/__init__.py
        - pipeline/settings/actuators.py
        - pipeline/settings/chain.py
        - pipeline/settings/comparison.py
        - pipeline/settings/fields.py
        - pipeline/settings/flow.py
        - pipeline/settings/model.py
        - pipeline/settings/report.py
        - pipeline/settings/root.py
        - pipeline/settings/train.py
        - pipeline/settings/verify.py
        - pipeline/settings/windtunnel.py
        - pipeline/settings/wing.py
      params:
        - wing
        - flow.mach
        - model.source
        - paths.demonstrator_matrices
        - paths.metrics
      outs:
        - ${paths.demonstrator_matrices}
        - metrics/summaries/demonstrator.json
      metrics:
        - metrics/demonstrator.json:
            cache: false
  assemble:
    cmd: python -m pipeline.model.assemble
    deps:
      - ${paths.raw_matrices}
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/formats.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/provenance.py
      - pipeline/io/raw_matrices.py
      - pipeline/io/response_cache.py
      - pipeline/io/stage.py
      - pipeline/model/__init__.py
      - pipeline/model/aerogrid.py
      - pipeline/model/assemble.py
      - pipeline/model/assembly.py
      - pipeline/model/dlm.py
      - pipeline/model/figures.py
      - pipeline/model/flutter.py
      - pipeline/model/inputs.py
      - pipeline/model/raw_matrices.py
      - pipeline/model/responses.py
      - pipeline/model/rfa.py
      - pipeline/model/sanity.py
      - pipeline/model/sensors.py
      - pipeline/model/splines.py
      - pipeline/model/stability.py
      - pipeline/model/structure.py
      - pipeline/model/wing.py
      - pipeline/numerics.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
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
      - metrics/summaries/model.json
    metrics:
      - metrics/model.json:
          cache: false
  rig:
    cmd: python -m pipeline.actuators.rig
    deps:
      - pipeline/__init__.py
      - pipeline/actuators/__init__.py
      - pipeline/actuators/rig.py
      - pipeline/actuators/rig_format.py
      - pipeline/actuators/rig_tests.py
      - pipeline/config.py
      - pipeline/io/__init__.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/formats.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/netcdf.py
      - pipeline/io/provenance.py
      - pipeline/io/samples.py
      - pipeline/io/stage.py
      - pipeline/numerics.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuator_records.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
    params:
      - actuators
      - rig
      - paths.rig
      - paths.metrics
    outs:
      - data/raw/rig
      - metrics/summaries/rig.json
    metrics:
      - metrics/rig.json:
          cache: false
  identify:
    cmd: python -m pipeline.actuators.identify
    deps:
      - data/raw/rig
      - pipeline/__init__.py
      - pipeline/actuators/__init__.py
      - pipeline/actuators/identification.py
      - pipeline/actuators/identify.py
      - pipeline/actuators/identify_outputs.py
      - pipeline/actuators/rig_format.py
      - pipeline/actuators/rig_tests.py
      - pipeline/config.py
      - pipeline/io/__init__.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/formats.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/netcdf.py
      - pipeline/io/provenance.py
      - pipeline/io/samples.py
      - pipeline/io/stage.py
      - pipeline/numerics.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuator_records.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/identified_file.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
    params:
      - actuators.flaps
      - identify
    outs:
      - data/actuators
      - plots/identify
      - metrics/summaries/actuators.json       # the full summary; metrics/actuators.json: its headline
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
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/formats.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/netcdf.py
      - pipeline/io/provenance.py
      - pipeline/io/response_cache.py
      - pipeline/io/samples.py
      - pipeline/io/stage.py
      - pipeline/model/__init__.py
      - pipeline/model/responses.py
      - pipeline/model/sensors.py
      - pipeline/numerics.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
      - pipeline/sim/engine.py
      - pipeline/sim/filters.py
      - pipeline/sim/identified_file.py
      - pipeline/sim/implementation.py
      - pipeline/sim/implementation_loop.py
      - pipeline/sim/realisation.py
      - pipeline/sim/scatter.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
      - pipeline/sim/stability.py
      - pipeline/windtunnel/__init__.py
      - pipeline/windtunnel/campaign.py
      - pipeline/windtunnel/truth.py
      - pipeline/windtunnel/virtual.py
    params:
      - windtunnel
      - gust
      - actuators
      - flow.airspeed_ms
      - paths.metrics
    outs:
      - data/raw/windtunnel
      - metrics/summaries/windtunnel.json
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
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/formats.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/netcdf.py
      - pipeline/io/provenance.py
      - pipeline/io/response_cache.py
      - pipeline/io/samples.py
      - pipeline/io/stage.py
      - pipeline/model/__init__.py
      - pipeline/model/responses.py
      - pipeline/model/sensors.py
      - pipeline/numerics.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
      - pipeline/sim/engine.py
      - pipeline/sim/filters.py
      - pipeline/sim/identified_file.py
      - pipeline/sim/implementation.py
      - pipeline/sim/implementation_loop.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/sim/realisation.py
      - pipeline/sim/scatter.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
      - pipeline/sim/stability.py
      - pipeline/windtunnel/__init__.py
      - pipeline/windtunnel/campaign.py
      - pipeline/windtunnel/compare.py
      - pipeline/windtunnel/comparison.py
      - pipeline/windtunnel/figures.py
      - pipeline/windtunnel/truth.py
      - pipeline/windtunnel/virtual.py
    params:
      - compare
      - gust
      - actuators
      - flow.airspeed_ms
    outs:
      - data/compare
      - plots/compare
      - metrics/summaries/compare.json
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
        - data/models/ase_35ms.nc
        - data/models/ase_45ms.nc
        - data/models/ase_50ms.nc
        - pipeline/__init__.py
        - pipeline/config.py
        - pipeline/control/__init__.py
        - pipeline/control/chirp_check.py
        - pipeline/control/deploy.py
        - pipeline/control/env.py
        - pipeline/control/evaluation.py
        - pipeline/control/export.py
        - pipeline/control/fast_sac.py
        - pipeline/control/gate_queue.py
        - pipeline/control/gates.py
        - pipeline/control/gust_mix.py
        - pipeline/control/policy.py
        - pipeline/control/pyfunc_policy.py
        - pipeline/control/registry.py
        - pipeline/control/sac_kernels.py
        - pipeline/control/seeds.py
        - pipeline/control/simulator.py
        - pipeline/control/smoothness.py
        - pipeline/control/task.py
        - pipeline/control/tracking.py
        - pipeline/control/train.py
        - pipeline/control/training.py
        - pipeline/control/training_plots.py
        - pipeline/io/__init__.py
        - pipeline/io/ase_model.py
        - pipeline/io/atomic.py
        - pipeline/io/cf.py
        - pipeline/io/errors.py
        - pipeline/io/headline.py
        - pipeline/io/metric_keys.py
        - pipeline/io/provenance.py
        - pipeline/io/response_cache.py
        - pipeline/io/stage.py
        - pipeline/model/__init__.py
        - pipeline/model/responses.py
        - pipeline/numerics.py
        - pipeline/plotting.py
        - pipeline/progress.py
        - pipeline/settings/__init__.py
        - pipeline/settings/actuators.py
        - pipeline/settings/chain.py
        - pipeline/settings/comparison.py
        - pipeline/settings/fields.py
        - pipeline/settings/flow.py
        - pipeline/settings/model.py
        - pipeline/settings/report.py
        - pipeline/settings/root.py
        - pipeline/settings/train.py
        - pipeline/settings/verify.py
        - pipeline/settings/windtunnel.py
        - pipeline/settings/wing.py
        - pipeline/sim/__init__.py
        - pipeline/sim/actuators.py
        - pipeline/sim/compiled.py
        - pipeline/sim/controller.py
        - pipeline/sim/controllers.py
        - pipeline/sim/engine.py
        - pipeline/sim/filters.py
        - pipeline/sim/gusts.py
        - pipeline/sim/identified_file.py
        - pipeline/sim/implementation.py
        - pipeline/sim/implementation_loop.py
        - pipeline/sim/peak_to_peak.py
        - pipeline/sim/plant.py
        - pipeline/sim/realisation.py
        - pipeline/sim/response.py
        - pipeline/sim/scatter.py
        - pipeline/sim/schedule.py
        - pipeline/sim/sensors.py
        - pipeline/sim/stability.py
        - pipeline/verification/__init__.py
        - pipeline/verification/scenarios.py
      params:
        - seed
        - train
        - gust
        - actuators
        - mlflow
        - flow.airspeed_ms
        - flow.airspeeds_ms
        - paths.actuators
        - verify                              # train.policy_selection: gates verifies every checkpoint
      outs:
        - data/policies/${item}
        - plots/train/${item}
        - metrics/summaries/train_${item}.json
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
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/control/__init__.py
      - pipeline/control/deploy.py
      - pipeline/control/latency.py
      - pipeline/control/pyfunc_policy.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/provenance.py
      - pipeline/io/response_cache.py
      - pipeline/io/stage.py
      - pipeline/numerics.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
      - pipeline/sim/filters.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
      - pipeline/sim/stability.py
    params:
      - train.actuator_sets
      - paths.policies
      - paths.metrics
  verify:
    cmd: python -m pipeline.verification.verify
    deps:
      - data/models/ase_30ms.nc
      - data/models/ase_40ms.nc
      - data/models/ase_35ms.nc
      - data/models/ase_45ms.nc
      - data/models/ase_50ms.nc
      - data/actuators
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/provenance.py
      - pipeline/io/response_cache.py
      - pipeline/io/stage.py
      - pipeline/model/__init__.py
      - pipeline/model/responses.py
      - pipeline/numerics.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
      - pipeline/sim/engine.py
      - pipeline/sim/filters.py
      - pipeline/sim/gusts.py
      - pipeline/sim/identified_file.py
      - pipeline/sim/implementation.py
      - pipeline/sim/implementation_loop.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/sim/realisation.py
      - pipeline/sim/response.py
      - pipeline/sim/scatter.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
      - pipeline/sim/stability.py
      - pipeline/verification/__init__.py
      - pipeline/verification/figures.py
      - pipeline/verification/scenarios.py
      - pipeline/verification/verify.py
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
      - metrics/summaries/verify.json
    metrics:
      - metrics/verify.json:
          cache: false
  baselines:
    cmd: python -m pipeline.baselines
    deps:
      - data/models/ase_30ms.nc
      - data/models/ase_40ms.nc
      - data/models/ase_50ms.nc
      - data/actuators/identified.json
      - pipeline/__init__.py
      - pipeline/baselines/__init__.py
      - pipeline/baselines/__main__.py
      - pipeline/baselines/comparison.py
      - pipeline/baselines/damper.py
      - pipeline/baselines/design.py
      - pipeline/baselines/evaluation.py
      - pipeline/baselines/figures.py
      - pipeline/baselines/lqg.py
      - pipeline/baselines/objective.py
      - pipeline/baselines/reduction.py
      - pipeline/baselines/static_gain.py
      - pipeline/config.py
      - pipeline/control/__init__.py
      - pipeline/control/tracking.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/provenance.py
      - pipeline/io/response_cache.py
      - pipeline/io/stage.py
      - pipeline/model/__init__.py
      - pipeline/model/responses.py
      - pipeline/numerics.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
      - pipeline/sim/engine.py
      - pipeline/sim/filters.py
      - pipeline/sim/gusts.py
      - pipeline/sim/identified_file.py
      - pipeline/sim/implementation.py
      - pipeline/sim/implementation_loop.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/sim/realisation.py
      - pipeline/sim/response.py
      - pipeline/sim/scatter.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
      - pipeline/sim/stability.py
      - pipeline/verification/__init__.py
      - pipeline/verification/scenarios.py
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
      - ${paths.baselines}
      - plots/baselines
      - metrics/summaries/baselines.json
    metrics:
      - metrics/baselines.json:
          cache: false
  controllers:
    cmd: python -m pipeline.comparison
    deps:
      - data/models/ase_30ms.nc
      - data/models/ase_40ms.nc
      - data/models/ase_35ms.nc
      - data/models/ase_45ms.nc
      - data/models/ase_50ms.nc
      - data/actuators/identified.json
      - ${paths.raw_matrices}
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - ${paths.baselines}
      - metrics/summaries/baselines.json
      - pipeline/__init__.py
      - pipeline/baselines/__init__.py
      - pipeline/baselines/comparison.py
      - pipeline/baselines/damper.py
      - pipeline/baselines/design.py
      - pipeline/baselines/evaluation.py
      - pipeline/baselines/figures.py
      - pipeline/baselines/lqg.py
      - pipeline/baselines/objective.py
      - pipeline/baselines/reduction.py
      - pipeline/baselines/static_gain.py
      - pipeline/comparison/__init__.py
      - pipeline/comparison/__main__.py
      - pipeline/comparison/figures.py
      - pipeline/comparison/front.py
      - pipeline/comparison/linear.py
      - pipeline/comparison/registry.py
      - pipeline/comparison/simulations.py
      - pipeline/comparison/stage.py
      - pipeline/comparison/table.py
      - pipeline/comparison/tunnel.py
      - pipeline/config.py
      - pipeline/control/__init__.py
      - pipeline/control/tracking.py
      - pipeline/io/__init__.py
      - pipeline/io/ase_model.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/formats.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/netcdf.py
      - pipeline/io/provenance.py
      - pipeline/io/response_cache.py
      - pipeline/io/samples.py
      - pipeline/io/stage.py
      - pipeline/model/__init__.py
      - pipeline/model/responses.py
      - pipeline/model/sensors.py
      - pipeline/numerics.py
      - pipeline/plotting.py
      - pipeline/progress.py
      - pipeline/report/__init__.py
      - pipeline/report/inputs.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
      - pipeline/sim/__init__.py
      - pipeline/sim/actuators.py
      - pipeline/sim/compiled.py
      - pipeline/sim/controller.py
      - pipeline/sim/controllers.py
      - pipeline/sim/engine.py
      - pipeline/sim/filters.py
      - pipeline/sim/gusts.py
      - pipeline/sim/identified_file.py
      - pipeline/sim/implementation.py
      - pipeline/sim/implementation_loop.py
      - pipeline/sim/peak_to_peak.py
      - pipeline/sim/realisation.py
      - pipeline/sim/response.py
      - pipeline/sim/scatter.py
      - pipeline/sim/schedule.py
      - pipeline/sim/sensors.py
      - pipeline/sim/stability.py
      - pipeline/verification/__init__.py
      - pipeline/verification/figures.py
      - pipeline/verification/scenarios.py
      - pipeline/verification/verify.py
      - pipeline/windtunnel/__init__.py
      - pipeline/windtunnel/campaign.py
      - pipeline/windtunnel/comparison.py
      - pipeline/windtunnel/truth.py
      - pipeline/windtunnel/virtual.py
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
      - metrics/summaries/controllers.json
    metrics:
      - metrics/controllers.json:
          cache: false
  report:
    cmd: python -m pipeline.report.report
    deps:
      - conf                                # the profile named at the top of the report (config.profile_of)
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
      - metrics/verify.json
      - metrics/compare.json
      - metrics/baselines.json
      - metrics/controllers.json
      - metrics/summaries/model.json
      - metrics/summaries/actuators.json
      - metrics/summaries/train_flap4.json
      - metrics/summaries/train_flaps34.json
      - metrics/summaries/train_flaps234.json
      - metrics/summaries/train_flaps1234.json
      - metrics/summaries/verify.json
      - metrics/summaries/compare.json
      - metrics/summaries/baselines.json
      - metrics/summaries/controllers.json
      - metrics/timings/assemble.json
      - metrics/timings/rig.json
      - metrics/timings/identify.json
      - metrics/timings/windtunnel.json
      - metrics/timings/compare.json
      - metrics/timings/train_flap4.json
      - metrics/timings/train_flaps34.json
      - metrics/timings/train_flaps234.json
      - metrics/timings/train_flaps1234.json
      - metrics/timings/policy_latency.json
      - metrics/timings/verify.json
      - metrics/timings/baselines.json
      - metrics/timings/controllers.json   # (not the demonstrator's: with model.source=file it does not run)
      - data/policies/flap4
      - data/policies/flaps34
      - data/policies/flaps234
      - data/policies/flaps1234
      - data/verify
      - pipeline/__init__.py
      - pipeline/config.py
      - pipeline/control/__init__.py
      - pipeline/control/seeds.py
      - pipeline/io/__init__.py
      - pipeline/io/atomic.py
      - pipeline/io/cf.py
      - pipeline/io/errors.py
      - pipeline/io/headline.py
      - pipeline/io/metric_keys.py
      - pipeline/io/provenance.py
      - pipeline/io/stage.py
      - pipeline/numerics.py
      - pipeline/progress.py
      - pipeline/report/__init__.py
      - pipeline/report/captions.py
      - pipeline/report/controller_table.py
      - pipeline/report/findings.py
      - pipeline/report/headline.py
      - pipeline/report/html.py
      - pipeline/report/inputs.py
      - pipeline/report/plot_data.py
      - pipeline/report/provenance.py
      - pipeline/report/report.py
      - pipeline/report/timings.py
      - pipeline/settings/__init__.py
      - pipeline/settings/actuators.py
      - pipeline/settings/chain.py
      - pipeline/settings/comparison.py
      - pipeline/settings/fields.py
      - pipeline/settings/flow.py
      - pipeline/settings/model.py
      - pipeline/settings/report.py
      - pipeline/settings/root.py
      - pipeline/settings/train.py
      - pipeline/settings/verify.py
      - pipeline/settings/windtunnel.py
      - pipeline/settings/wing.py
    params:
      - report
      - paths
      - train.actuator_sets
      - flow.airspeed_ms
      - flow.airspeeds_ms
    outs:
      - data/report
      - metrics/summaries/pipeline.json
    metrics:
      - metrics/pipeline.json:
          cache: false

# `dvc plots show` / `dvc plots diff`: tables exported by the report stage from the train and verify outputs, and
# the controllers stage's tidy per-airspeed table (one line per controller: template .dvc/plots/per_controller.json).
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
  - WRBM reduction at the reference frequency over airspeed, linearised loop:
      template: per_controller
      x: airspeed_ms
      y:
        data/controllers/per_airspeed.csv: linear_wrbm_reduction_pct_at_reference
      x_label: airspeed [m/s]
      y_label: WRBM reduction at the reference frequency [%]
  - Largest WRBM attenuation over the chirp per airspeed (the peaks of Fig. 10):
      template: per_controller
      x: airspeed_ms
      y:
        data/controllers/per_airspeed.csv: chirp_max_attenuation_db
      x_label: airspeed [m/s]
      y_label: largest attenuation, open / closed WRBM [dB]
  - Largest WRBM amplification over the chirp per airspeed (spillover):
      template: per_controller
      x: airspeed_ms
      y:
        data/controllers/per_airspeed.csv: chirp_max_amplification_db
      x_label: airspeed [m/s]
      y_label: largest amplification, closed / open WRBM [dB]
  - Gain margin over airspeed (worst channel, plant input):
      template: per_controller
      x: airspeed_ms
      y:
        data/controllers/per_airspeed.csv: gain_margin_db
      x_label: airspeed [m/s]
      y_label: gain margin [dB]
  - Phase margin over airspeed (worst channel, plant input):
      template: per_controller
      x: airspeed_ms
      y:
        data/controllers/per_airspeed.csv: phase_margin_deg
      x_label: airspeed [m/s]
      y_label: phase margin [deg]
