# Parameters of the `compare` stage: simulation vs. wind-tunnel experiment (paper Sec. 4.3-4.4).
campaign: ${paths.campaign}/campaign.nc     # a campaign file in the measured-data format (docs/windtunnel.md)
policy_file: actor_numpy.npz                # <paths.policies>/<controller label>/<policy_file>
identified_actuators: ${paths.actuators}/identified.json   # used when present, else conf/actuators (Table 1)
transient_s: 2.0                            # start of each harmonic record discarded before peak-to-peak
resonance_band_hz: [8.4, 8.8]               # "at resonance" for the agreement metrics
gust_onset_s: 0.5                           # start-up ramp of the simulated gust generators
seed: 12                                    # sensor noise of the simulated plant
# Values published in the paper (Sec. 4.3, Figs. 12-13), shown beside ours and labelled as the paper's.
paper:
  one_generator: {frequency_hz: 8.6, open_nm: 167.5, closed_nm: 60.0, reduction_pct: 65.0}
  two_generators: {frequency_hz: 8.6, open_nm: 214.0, closed_nm: 105.0, reduction_pct: 51.0}
