# Side-by-side comparison of every controller (stage `controllers`, issue 8): the SAC policies and the model-based
# baselines through the same scenarios, with the same seeds, on the same plants (verification plant, virtual tunnel).
# Scenario settings not listed here are the verify stage's (cfg.verify, cfg.gust) and the tunnel's (cfg.windtunnel).
sac_sets: ${verify.actuator_sets}          # policies <paths.policies>/<set>/<policy_file>
policy_file: ${verify.policy_file}
baselines_metrics: baselines.json          # in <paths.metrics>/summaries: names, family, controller file of each baseline
data_dir: data/controllers                 # table.nc (the comparison table), curves.nc (the data of the overlays)
harmonic_frequencies_hz: ${baselines.verification.harmonic_frequencies_hz}   # 8.6 Hz interpolated from these
one_minus_cos_plot_gradient_m: 1.5         # gradient H [m] of the 1-cos time-history overlay (in gust.one_minus_cos)
tunnel:                                    # virtual wind tunnel (truth plant of cfg.windtunnel), harmonic sweeps
  generators: [1, 2]
  frequencies_hz: [5.0, 6.0, 7.0, 8.0, 8.6, 9.2, 10.0, 12.0, 14.0]
  repeats: 1
  resonance_band_hz: ${windtunnel.sweep.resonance_band_hz}
  resonance_repeats: 2                     # repeats inside the resonance band
  record_s: ${windtunnel.sweep.record_s}
  transient_s: ${compare.transient_s}      # cut before the steady peak-to-peak (the campaign's processing)
  seed: ${windtunnel.seed}
mlflow_experiment: ${mlflow.experiment}-controllers   # one run per controller, all in this experiment
