# Root of the Hydra configuration. `conf/` is the single source of truth; `params.yaml` is its composed,
# resolved form (DVC's Hydra composition; regenerate with `python -m pipeline.config compose`).
# The typed schema (pipeline/settings, registered by pipeline.config / by .dvc/config's hydra.plugins_path for DVC)
# comes first: every group below is merged onto it, so unknown keys and wrong types fail at composition.
defaults:
  - gla_pipeline_schema
  - wing: demonstrator
  - flow: windtunnel
  - gust: generators
  - model: default
  - actuators: table1
  - rig: default
  - identify: default
  - train: sac_deploy
  - verify: default
  - windtunnel: default
  - compare: default
  - baselines: default
  - controllers: default
  - report: default
  - _self_

# Used by `python -m pipeline.sweep -m ...` only (the composition into params.yaml leaves `hydra` out): one line
# per job and a summary line at the end of a sweep, and the sweep's MLflow parent runs closed.
hydra:
  callbacks:
    sweep_summary:
      _target_: pipeline.sweep.SweepSummary

seed: 0
paths:
  demonstrator_matrices: data/raw/demonstrator/matrices.mat   # the demonstrator stage's only output
  raw_matrices: ${paths.demonstrator_matrices}   # the matrices the model stages read; your own with model.source=file
  models: data/models
  rig: data/raw/rig
  actuators: data/actuators
  policies: data/policies
  verify: data/verify
  baselines: data/baselines
  campaign: data/raw/windtunnel
  compare: data/compare
  report: data/report
  metrics: metrics
  plots: plots
mlflow:
  tracking_uri: sqlite:///mlflow.db
  experiment: gla-demonstrator
  server_timeout_s: 30.0     # a tracking server (MLFLOW_TRACKING_URI=http://...) that does not answer in this time stops the stage
  on_unreachable: fail       # or local: go on with the project's sqlite:///mlflow.db (a warning names the server)
