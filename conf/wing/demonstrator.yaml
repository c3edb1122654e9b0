# The built-in demonstrator: a cantilevered half-wing of a scaled transport wing (aspect ratio about 10,
# semi-span fitting the 2.8 m tunnel height) with four trailing-edge flaps on the outer span; our stand-in for
# the DLR wind-tunnel wing. Calibrated to the targets of docs/model.md (first bending 8.4-8.8 Hz in the gust->WRBM
# response at 30 m/s; see metrics/model.json). Coordinates: x downstream, y spanwise from the wall (root),
# z up; metres, kilograms, seconds. Chord positions are fractions of the local chord from the leading edge.
name: demonstrator
reference_chord_m: 0.35          # c_ref of the reduced frequency k = omega c_ref / (2 U)
balance_point_m: [0.0, 0.0, 0.0] # root-balance reference point of the six root loads

# Planform and beam properties are given at spanwise stations and interpolated linearly between them.
stations:
  y_m:               [0.0,   0.875, 1.75]
  leading_edge_x_m:  [0.0,   0.2183, 0.4366]   # 14 deg leading-edge sweep
  chord_m:           [0.45,  0.335, 0.22]
  dihedral_deg:      [0.0,   0.0,   0.0]       # local dihedral of the panels and the beam
  elastic_axis:      [0.40,  0.40,  0.40]      # chord fraction of the elastic axis (shear centre)
  centre_of_gravity: [0.43,  0.43,  0.43]      # chord fraction of the section centre of gravity
  EI_out_of_plane_Nm2: [8600.0, 2420.0, 403.0] # flapwise bending stiffness
  EI_in_plane_Nm2:   [2.0e5, 6.0e4, 1.0e4]     # chordwise bending stiffness
  GJ_Nm2:            [4400.0, 1800.0, 600.0]   # torsional stiffness
  EA_N:              [2.0e7, 1.2e7, 5.0e6]     # axial stiffness
  mass_per_length_kgm: [3.6, 2.5, 1.5]
  inertia_about_ea_kgm: [0.0075, 0.0036, 0.0012]  # mass moment of inertia about the elastic axis, per length

# Point masses (flap actuators, sensors, tip fitting) attached rigidly to the beam.
non_structural_masses:
  - {y_m: 0.825, chord_position: 0.70, mass_kg: 0.12, inertia_kgm2: 0.0}
  - {y_m: 1.075, chord_position: 0.70, mass_kg: 0.12, inertia_kgm2: 0.0}
  - {y_m: 1.325, chord_position: 0.70, mass_kg: 0.12, inertia_kgm2: 0.0}
  - {y_m: 1.575, chord_position: 0.70, mass_kg: 0.12, inertia_kgm2: 0.0}

structure:
  n_elements: 24                # beam finite elements, root (clamped) to tip
  n_modes: 15
  modal_damping: 0.02           # structural damping ratio zeta of every retained mode

# Airspeeds of this wing's flutter/divergence sweep (model.stability): the tunnel's range and beyond.
stability_sweep: {airspeed_min_ms: 10.0, airspeed_max_ms: 80.0, airspeed_step_ms: 1.0}

aero:
  spanwise_panels: 28
  chordwise_panels: 8
  reduced_frequencies: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.65, 0.8, 1.0, 1.25, 1.5, 2.0]

flaps:
  - {name: flap1, y_start_m: 0.70, y_end_m: 0.95, chord_fraction: 0.25}
  - {name: flap2, y_start_m: 0.95, y_end_m: 1.20, chord_fraction: 0.25}
  - {name: flap3, y_start_m: 1.20, y_end_m: 1.45, chord_fraction: 0.25}
  - {name: flap4, y_start_m: 1.45, y_end_m: 1.70, chord_fraction: 0.25}

# Vertical accelerometers: a = near the leading edge, b = near the trailing edge.
sensors:
  - {name: 1a, y_m: 0.35, chord_position: 0.15}
  - {name: 1b, y_m: 0.35, chord_position: 0.70}
  - {name: 2a, y_m: 0.70, chord_position: 0.15}
  - {name: 2b, y_m: 0.70, chord_position: 0.70}
  - {name: 3a, y_m: 1.00, chord_position: 0.15}
  - {name: 3b, y_m: 1.00, chord_position: 0.70}
  - {name: 4a, y_m: 1.33, chord_position: 0.15}
  - {name: 4b, y_m: 1.33, chord_position: 0.70}
  - {name: 5a, y_m: 1.58, chord_position: 0.15}
  - {name: 5b, y_m: 1.58, chord_position: 0.70}
