# Parameters of the `identify` stage (actuator identification from rig data, paper Section 2.5).
deflection_sensor: laser         # which measured deflection the fits use: laser | hall
iterations: 2                    # FRF <-> cyclic-test alternation (the FRF fit needs b, the backlash fit needs tau)
static:
  jump_threshold_deg: 0.05       # a command change larger than this within one sample starts a new level
  settled_fraction: 0.4          # trailing fraction of each level that is averaged
  saturation_tolerance_deg: 0.1  # a level this far below the linear fit is on a position limit
step:
  jump_threshold_deg: 0.5        # command jumps larger than this within one sample are steps
  pre_window_s: 0.02             # averaged before each step for the initial level
  settled_fraction: 0.25         # trailing fraction of each hold that must be settled
  settle_tolerance_deg: 0.05     # largest drift allowed over that settled part
  ramp_window: [0.1, 0.4]        # fraction of the step height fitted by the ramp line
  rate_steps_min_amplitude_deg: 9.0  # steps at least this large are rate-limited: rate and dead time from them
cyclic:
  central_fraction: 0.5          # analyse the central part of the loop, where the play is taken up
# acceptance (error bounds in metrics/actuators.json for synthetic data, issue 3) and bounds ([min, max] of a real
# flap actuator: outside, the rig data are bad) default per element to its row of pipeline/settings/chain.py:CHAIN
# (acceptance, bounds); a key here, e.g. `acceptance: {backlash_deg: 0.3}`, overrides one.
