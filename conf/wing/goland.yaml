# The Goland wing: the classic uniform rectangular cantilever flutter benchmark (Goland 1945; as tabulated e.g.
# by Patil, Hodges & Cesnik 2001): semi-span 6.096 m, chord 1.8288 m, elastic axis 33 % and centre of gravity
# 43 % of the chord, 35.71 kg/m, mass moment of inertia 8.64 kg m (used here about the elastic axis),
# EI 9.77e6 N m^2, GJ 0.987e6 N m^2, rho = 1.02 kg/m^3.
# Frequencies: the uncoupled clamped-beam values are 49.5 rad/s (first bending, 1.875^2 sqrt(EI / m L^4)) and
# 87.1 rad/s (first torsion, pi/2 sqrt(GJ / I L^2)); the centre of gravity 0.1 c behind the elastic axis couples
# them, which lowers the first mode below 49.5 and raises the second. This beam model (20 elements) gives
# 48.2, 95.7 and 244.1 rad/s for the first three coupled modes (tests/model/test_goland.py).
# Flutter: strip theory gives about 137 m/s at 70 rad/s; three-dimensional aerodynamics (vortex or doublet
# lattice) about 164-166 m/s at 69-70 rad/s (e.g. Murua, Palacios & Graham 2012, UVLM). Ours, with the DLM:
# `python -m pipeline.model.flutter wing=goland flow=goland` (docs/model.md, "Worked example: the Goland wing").
# Flaps and sensors only complete the format.
name: goland
reference_chord_m: 1.8288
balance_point_m: [0.0, 0.0, 0.0]
stations:
  y_m:               [0.0, 6.096]
  leading_edge_x_m:  [0.0, 0.0]
  chord_m:           [1.8288, 1.8288]
  dihedral_deg:      [0.0, 0.0]
  elastic_axis:      [0.33, 0.33]
  centre_of_gravity: [0.43, 0.43]
  EI_out_of_plane_Nm2: [9.77e6, 9.77e6]
  EI_in_plane_Nm2:   [9.77e8, 9.77e8]
  GJ_Nm2:            [0.987e6, 0.987e6]
  EA_N:              [1.0e10, 1.0e10]
  mass_per_length_kgm: [35.71, 35.71]
  inertia_about_ea_kgm: [8.64, 8.64]
non_structural_masses: []
structure:
  n_elements: 20
  n_modes: 6
  modal_damping: 0.0
stability_sweep: {airspeed_min_ms: 50.0, airspeed_max_ms: 200.0, airspeed_step_ms: 1.0}
aero:
  spanwise_panels: 20
  chordwise_panels: 8
  reduced_frequencies: [0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
flaps:
  - {name: flap1, y_start_m: 2.4, y_end_m: 3.3, chord_fraction: 0.25}
  - {name: flap2, y_start_m: 3.3, y_end_m: 4.2, chord_fraction: 0.25}
  - {name: flap3, y_start_m: 4.2, y_end_m: 5.1, chord_fraction: 0.25}
  - {name: flap4, y_start_m: 5.1, y_end_m: 6.0, chord_fraction: 0.25}
sensors:
  - {name: 1a, y_m: 1.2, chord_position: 0.15}
  - {name: 1b, y_m: 1.2, chord_position: 0.70}
  - {name: 2a, y_m: 2.4, chord_position: 0.15}
  - {name: 2b, y_m: 2.4, chord_position: 0.70}
  - {name: 3a, y_m: 3.6, chord_position: 0.15}
  - {name: 3b, y_m: 3.6, chord_position: 0.70}
  - {name: 4a, y_m: 4.8, chord_position: 0.15}
  - {name: 4b, y_m: 4.8, chord_position: 0.70}
  - {name: 5a, y_m: 6.0, chord_position: 0.15}
  - {name: 5b, y_m: 6.0, chord_position: 0.70}
